// Compiled by the test Layers.UpwardIncludeDoesNotCompile with only the sfm
// layer's include root: sfm/ may not see ortho/, so this must not compile.
#include "ortho/orthomosaic.h"

int EvorthoUpwardIncludeProbe() { return 0; }
