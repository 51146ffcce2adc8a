// The CLI's rendering of logs and progress: a progress bar with ETA on a
// terminal, plain lines otherwise, JSON lines with --log-format json.
// Also installs the SIGINT handler that turns Ctrl-C into a clean cancel.
#pragma once

#include "tools/commands.h"

namespace evortho::tools {
void InstallTerminalSink(const GlobalOptions& options);
}
