#include "tools/commands.h"

namespace evortho::tools {

Command AddInspectCommand(CLI::App& parent) {
  return NotImplementedCommand(parent, "inspect", "describe an event recording", "6");
}

}  // namespace evortho::tools
