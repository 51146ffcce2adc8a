#include "tools/commands.h"

namespace evortho::tools {

Command AddEvalCommand(CLI::App& parent) {
  return NotImplementedCommand(parent, "eval", "evaluate a mosaic against a reference", "7");
}

}  // namespace evortho::tools
