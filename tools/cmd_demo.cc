#include "tools/commands.h"

namespace evortho::tools {

Command AddDemoCommand(CLI::App& parent) {
  return NotImplementedCommand(parent, "demo", "simulate, prepare and compare a small flight", "7");
}

}  // namespace evortho::tools
