#include "tools/commands.h"

namespace evortho::tools {

Command AddSyncCommand(CLI::App& parent) {
  return NotImplementedCommand(parent, "sync", "align sensor clocks from sync pulses", "6");
}

}  // namespace evortho::tools
