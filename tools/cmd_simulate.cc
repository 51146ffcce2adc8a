#include "tools/commands.h"

namespace evortho::tools {

Command AddSimulateCommand(CLI::App& parent) {
  return NotImplementedCommand(parent, "simulate", "simulate a synchronised event + RGB flight", "3");
}

}  // namespace evortho::tools
