// SfM stage 7: which images the final model registers. An image counts as
// registered when it is in the model and keeps at least
// SfmOptions::min_observations_per_image observations within the last
// round's threshold; SfM as a whole fails below min_registered_fraction.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"
#include "sfm/bundle_adjustment.h"

namespace evortho {

// registered[i] = active[i] and image i has >= min_observations of
// `observations`.
std::vector<char> DecideRegistration(int min_observations,
                                     const std::vector<BaObservation>& observations,
                                     const std::vector<char>& active);

// How many images are registered; the names of the others, in scene order.
int CountRegistered(const Scene& scene, const std::vector<char>& registered,
                    std::vector<std::string>* unregistered_names);

// At least two images and at least min_fraction of num_images.
bool EnoughRegistered(int num_registered, int num_images, double min_fraction);

}  // namespace evortho
