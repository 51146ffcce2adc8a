// SfM stage 7: images looking far away from where the others of their
// camera look reproject well on a few false matches (weak night frames
// folded into small blocks that look 45-95 deg sideways at 0.65 px RMSE)
// but are not registered. The reference is the component-wise median of the
// optical axes of the camera's registered images (robust while most are
// right); cameras with fewer than 5 registered images are not checked.
#pragma once

#include <vector>

#include "core/scene.h"
#include "sfm/registration_report.h"

namespace evortho {

// Unregisters every registered image whose optical axis is more than
// max_axis_deviation_deg from its camera's median axis (reason
// kAxisOutlier in `log`, a warning each). Returns how many.
int RejectAxisOutliers(double max_axis_deviation_deg, const Scene& work,
                       std::vector<char>* registered, RegistrationLog* log);

}  // namespace evortho
