// The CLI's rendering of logs and progress: a progress bar with ETA on a
// terminal, plain lines otherwise, JSON lines with --log-format json.
// Also installs the SIGINT, SIGTERM and SIGHUP handlers that turn a signal
// into a clean cancel (long loops poll it and throw evortho::Cancelled).
#pragma once

#include <string>

#include "tools/commands.h"

namespace evortho::tools {
void InstallTerminalSink(const GlobalOptions& options);

// The signal that cancelled the run (SIGINT, SIGTERM, SIGHUP), 0 if none.
int CancelSignal();
// The stage that last logged or reported progress (what was cancelled).
std::string LastStage();
}  // namespace evortho::tools
