#include "core/scene.h"

namespace evortho {

Image* Scene::FindImage(int image_id) {
  for (auto& im : images)
    if (im.image_id == image_id) return &im;
  return nullptr;
}

const Image* Scene::FindImage(int image_id) const {
  for (const auto& im : images)
    if (im.image_id == image_id) return &im;
  return nullptr;
}

int Scene::NumPosed() const {
  int n = 0;
  for (const auto& im : images) n += im.HasPose() ? 1 : 0;
  return n;
}

}  // namespace evortho
