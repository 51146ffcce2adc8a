#include "io/event_reader.h"

#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "io/event_raw.h"
#include "io/events_h5.h"

namespace evortho {

std::string EventDefects::Describe(const EventGeometry& geometry) const {
  std::string s;
  if (outside_sensor > 0)
    s += std::to_string(outside_sensor) + " events outside the " + std::to_string(geometry.width) +
         "x" + std::to_string(geometry.height) + " sensor";
  if (bad_polarity > 0)
    s += (s.empty() ? "" : ", ") + std::to_string(bad_polarity) +
         " events with a polarity other than 0/1";
  return s;
}

std::string ResolveEventRecording(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    for (const char* name : {"events.h5", "events.raw", "events.dat"}) {
      const fs::path p = fs::path(path) / name;
      if (fs::is_regular_file(p, ec)) return p.string();
    }
    throw Error("sequence folder has no events.h5, events.raw or events.dat", path);
  }
  if (!fs::exists(path, ec)) throw Error("file not found", path);
  return path;
}

std::unique_ptr<EventReader> OpenEventReader(const std::string& path_in) {
  const std::string path = ResolveEventRecording(path_in);
  if (IsHdf5File(path)) return OpenEventsH5(path);
  if (LooksLikeRawEventFile(path)) return OpenRawEventFile(path);
  throw Error(
      "unsupported event file format (expected HDF5 M3ED, Prophesee RAW "
      "EVT 3.0/2.0 or DAT)",
      path);
}

}  // namespace evortho
