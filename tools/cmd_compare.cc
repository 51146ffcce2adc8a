#include "tools/commands.h"

namespace evortho::tools {

Command AddCompareCommand(CLI::App& parent) {
  return NotImplementedCommand(parent, "compare", "build and compare RGB, event and fused mosaics", "7");
}

}  // namespace evortho::tools
