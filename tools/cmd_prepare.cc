#include "tools/commands.h"

namespace evortho::tools {

Command AddPrepareCommand(CLI::App& parent) {
  return NotImplementedCommand(parent, "prepare", "turn a sensor sequence into frames folders", "6");
}

}  // namespace evortho::tools
