// The control of Layers.UpwardIncludeDoesNotCompile: the same sfm-layer
// target including what its layer may see compiles.
#include "io/frames_folder.h"
#include "sfm/features.h"

int EvorthoPermittedIncludeProbe() { return 0; }
