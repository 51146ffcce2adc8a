#include "sfm/decide_registration.h"

namespace evortho {

std::vector<char> DecideRegistration(int min_observations,
                                     const std::vector<BaObservation>& observations,
                                     const std::vector<char>& active) {
  const int n = static_cast<int>(active.size());
  std::vector<int> per_image(n, 0);
  for (const auto& o : observations) ++per_image[o.image_idx];
  std::vector<char> registered(n, 0);
  for (int i = 0; i < n; ++i) registered[i] = active[i] && per_image[i] >= min_observations;
  return registered;
}

int CountRegistered(const Scene& scene, const std::vector<char>& registered,
                    std::vector<std::string>* unregistered_names) {
  int num_registered = 0;
  unregistered_names->clear();
  for (size_t i = 0; i < registered.size(); ++i) {
    num_registered += registered[i];
    if (!registered[i]) unregistered_names->push_back(scene.images[i].name);
  }
  return num_registered;
}

bool EnoughRegistered(int num_registered, int n, double min_fraction) {
  return !(num_registered < 2 || num_registered < min_fraction * n);
}

}  // namespace evortho
