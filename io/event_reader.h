// Common streaming interface over event recordings (HDF5 M3ED layout,
// Prophesee EVT3 / EVT2 raw, Prophesee DAT), so that every format feeds the
// same stages. Implementations live in io/event_*.cc.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace evortho {

// One change-detection event. Polarity p: 0 = OFF (darker), 1 = ON.
struct Event {
  int64_t t_us = 0;
  uint16_t x = 0;
  uint16_t y = 0;
  int8_t p = 0;
};

// External trigger (sync pulse) recorded by the event camera.
struct Trigger {
  int64_t t_us = 0;
  int8_t value = 0;  // edge: 0 falling, 1 rising
  int16_t id = 0;    // trigger channel
};

struct EventGeometry {
  int width = 0;
  int height = 0;
};

struct EventStreamInfo {
  std::string format;  // "hdf5-m3ed", "evt3", "evt2", "dat"
  EventGeometry geometry;
  int64_t num_events = -1;  // -1 when unknown without a full scan
  int64_t t_first_us = 0;
  int64_t t_last_us = 0;
};

// Events a reader dropped as invalid: counted and reported (the caller
// warns, or refuses under --strict), never silently used.
struct EventDefects {
  int64_t outside_sensor = 0;  // x >= width or y >= height
  int64_t bad_polarity = 0;    // p other than 0 or 1
  int64_t Total() const { return outside_sensor + bad_polarity; }
  // "12 events outside the 640x480 sensor, 3 with polarity not 0/1".
  std::string Describe(const EventGeometry& geometry) const;
};

class EventReader {
 public:
  virtual ~EventReader() = default;

  // Invalid events dropped so far by ReadWindow (each counted once when the
  // windows are read in increasing order).
  virtual EventDefects Defects() const { return {}; }

  virtual EventStreamInfo Info() = 0;

  // Appends the events with t0_us <= t < t1_us, in time order, to *events.
  // Windows may be requested in increasing order of t0_us (streaming);
  // implementations may support random access (HDF5 through ms_map_idx).
  virtual void ReadWindow(int64_t t0_us, int64_t t1_us, std::vector<Event>* events) = 0;

  // All trigger events of the recording (sync pulses), in time order.
  virtual std::vector<Trigger> Triggers() = 0;
};

// Opens any supported recording by content (header/magic), not extension.
// Throws evortho::Error naming the file for missing/corrupt/unsupported input.
// A sequence folder is accepted too: SEQ/events.h5, else SEQ/events.raw,
// else SEQ/events.dat.
std::unique_ptr<EventReader> OpenEventReader(const std::string& path);

// The recording file OpenEventReader would open for `path` (a file or a
// sequence folder). Throws evortho::Error when there is none.
std::string ResolveEventRecording(const std::string& path);

}  // namespace evortho
