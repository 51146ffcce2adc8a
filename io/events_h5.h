// Event recordings in the M3ED HDF5 layout (Chaney et al., "M3ED: Multi-Robot,
// Multi-Sensor, Multi-Environment Event Dataset", CVPRW 2023):
//   /prophesee/left/x           uint16  [N]
//   /prophesee/left/y           uint16  [N]
//   /prophesee/left/t           int64   [N]  microseconds, sorted
//   /prophesee/left/p           int8    [N]  0 = OFF, 1 = ON
//   /prophesee/left/ms_map_idx  uint64  [K]  entry k = index of the first
//                                            event with t >= k * 1000 us
//                                            (N when there is none)
//   attributes width, height (int32) on /prophesee/left
// evortho extension (optional): external triggers (sync pulses) in
//   /prophesee/left/ext_trigger/{t int64 us, p int8 edge, id int16 channel}.
// The writer streams chunked + gzip (or LZF) datasets; the reader streams time
// windows through ms_map_idx with hyperslab reads, never the whole file, and
// decodes gzip, LZF (filter 32000, built in: see io/hdf5_lzf.h) and
// uncompressed data.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "io/event_reader.h"

namespace evortho {

struct EventsH5WriterOptions {
  // Group holding the event datasets.
  std::string group = "/prophesee/left";
  // Events per HDF5 chunk (also the write buffer size), >= 1.
  int chunk_events = 1 << 16;
  // Chunk compression. kLzf is what M3ED writes (h5py compression="lzf",
  // HDF5 filter 32000, registered in-process by io/hdf5_lzf.h): about 3x
  // faster to decode than gzip for somewhat larger files.
  enum class Compression { kNone, kGzip, kLzf };
  Compression compression = Compression::kGzip;
  // gzip (deflate) level 0-9 for kGzip; 0 = no compression filter.
  int gzip_level = 1;
  // Byte-shuffle filter before gzip or LZF (much better ratios on x, y, t).
  // M3ED's own files use LZF without shuffle.
  bool shuffle = true;

  bool Check(std::string* error) const;
};

// Streaming writer: append time-sorted events in chunks of any size, then
// Close(). Writes to a temporary name, renamed into place by Close(); if the
// writer is destroyed without Close() the temporary file is removed.
// Throws evortho::Error (naming the file) on unsorted/negative times, events
// outside the geometry, or HDF5 failures.
class EventsH5Writer {
 public:
  EventsH5Writer(const std::string& path, EventGeometry geometry,
                 const EventsH5WriterOptions& options = {});
  ~EventsH5Writer();
  EventsH5Writer(const EventsH5Writer&) = delete;
  EventsH5Writer& operator=(const EventsH5Writer&) = delete;

  void Append(const Event* events, size_t n);
  void Append(const std::vector<Event>& events) { Append(events.data(), events.size()); }
  // Triggers are kept in memory and written by Close() (they are few).
  void AddTriggers(const std::vector<Trigger>& triggers);

  void Close();
  int64_t num_events() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes `events` (sorted by t) in one go.
void WriteEventsH5(const std::string& path, const std::vector<Event>& events,
                   EventGeometry geometry, const EventsH5WriterOptions& options = {},
                   const std::vector<Trigger>& triggers = {});

// True when the file starts with the HDF5 signature.
bool IsHdf5File(const std::string& path);

// Opens an M3ED-layout file. `group` is where x, y, t, p, ms_map_idx live.
// Throws evortho::Error naming the file and dataset for missing datasets,
// wrong dtypes, unequal lengths, unavailable filters (any but gzip, shuffle and
// LZF, e.g. Zstandard 32015: the message names the filter) or a
// non-monotonic ms_map_idx.
std::unique_ptr<EventReader> OpenEventsH5(const std::string& path,
                                          const std::string& group = "/prophesee/left");

}  // namespace evortho
