// Output bookkeeping of `evortho prepare` (pipeline/prepare.h): folders a run
// creates are removed again when it fails or is cancelled (no empty or
// partial rgb/, events/ folders), and invalid events are reported.
#pragma once

#include <string>
#include <vector>

#include "io/event_reader.h"

namespace evortho {

// Creates output folders and remembers which ones did not exist before;
// unless Keep() is called, the destructor removes those (with what the
// failed run wrote into them).
class CreatedFolders {
 public:
  CreatedFolders() = default;
  CreatedFolders(const CreatedFolders&) = delete;
  CreatedFolders& operator=(const CreatedFolders&) = delete;
  ~CreatedFolders();
  // Creates `dir` and its missing parents; throws evortho::Error naming it.
  void Create(const std::string& dir);
  void Keep() { keep_ = true; }

 private:
  std::vector<std::string> created_;  // outermost first
  bool keep_ = false;
};

// Invalid events the reader dropped, and events inside the file's sensor
// but outside the calibrated event camera (`calibrated`; counted per frame
// window read, so overlapping windows count an event more than once): a
// warning naming the recording, or (strict) an evortho::Error.
void ReportEventDefects(const EventDefects& defects, const EventGeometry& geometry,
                        int64_t outside_calibration, const EventGeometry& calibrated, bool strict,
                        const std::string& source);

}  // namespace evortho
