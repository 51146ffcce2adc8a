#include "tools/commands.h"

namespace evortho::tools {

Command AddBuildCommand(CLI::App& parent) {
  return NotImplementedCommand(parent, "build", "build an orthomosaic from a frames folder", "2");
}

}  // namespace evortho::tools
