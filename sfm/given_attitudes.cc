#include "sfm/given_attitudes.h"

#include <algorithm>
#include <cmath>
#include <complex>

#include <nlohmann/json.hpp>

#include "core/attitude.h"
#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"

namespace evortho {
namespace {

constexpr const char* kStage = "attitude";
constexpr double kDeg = 180.0 / M_PI;

double WrapDeg(double a) { return std::remainder(a, 360.0); }

// Median of angles (deg) about their circular mean: robust to a minority
// far off, and not fooled by the wrap at +-180.
double CircularMedianDeg(const std::vector<double>& angles_deg) {
  if (angles_deg.empty()) return 0;
  std::complex<double> sum(0, 0);
  for (double a : angles_deg) sum += std::polar(1.0, a / kDeg);
  const double ref = std::abs(sum) > 1e-9 ? std::arg(sum) * kDeg : angles_deg.front();
  std::vector<double> rel;
  for (double a : angles_deg) rel.push_back(WrapDeg(a - ref));
  return WrapDeg(ref + Median(rel, 0));
}

}  // namespace

bool GivenAttitudeOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "given attitudes: " + m;
    return false;
  };
  if (!(max_heading_difference_deg > 0 && max_heading_difference_deg <= 180))
    return fail("max_heading_difference_deg must be in (0, 180]");
  if (!(max_tilt_from_nadir_deg > 0 && max_tilt_from_nadir_deg <= 180))
    return fail("max_tilt_from_nadir_deg must be in (0, 180]");
  return true;
}

std::string GivenAttitudeOutcomeName(GivenAttitudeOutcome outcome) {
  switch (outcome) {
    case GivenAttitudeOutcome::kAgrees:
      return "agrees";
    case GivenAttitudeOutcome::kHeadingContradicted:
      return "heading contradicted";
    case GivenAttitudeOutcome::kTiltContradicted:
      return "tilt contradicted";
  }
  return "agrees";
}

double ImageHeadingDeg(const Eigen::Matrix3d& world_from_cam) {
  const Eigen::Vector3d v = world_from_cam.col(2) - world_from_cam.col(1);
  return std::atan2(v.x(), v.y()) * kDeg;
}

std::string GivenAttitudeSummary::BriefReport() const {
  Str s;
  s << num_given << " given attitudes checked against the images: " << num_agree << " agree, "
    << num_heading_contradicted << " with a heading more than the limit off, "
    << num_tilt_contradicted << " looking far from nadir; given minus image heading "
    << median_heading_difference_deg << " deg median"
    << (absolute_heading ? "" : " (taken as the block's heading: no GNSS)") << ", per image "
    << median_abs_difference_deg << " deg median, " << max_abs_difference_deg << " deg max";
  return s;
}

std::string GivenAttitudeSummary::ToJson() const {
  nlohmann::json j;
  j["num_given"] = num_given;
  j["num_agree"] = num_agree;
  j["num_heading_contradicted"] = num_heading_contradicted;
  j["num_tilt_contradicted"] = num_tilt_contradicted;
  j["absolute_heading"] = absolute_heading;
  j["median_heading_difference_deg"] = median_heading_difference_deg;
  j["median_abs_difference_deg"] = median_abs_difference_deg;
  j["max_abs_difference_deg"] = max_abs_difference_deg;
  nlohmann::json list = nlohmann::json::array();
  for (const auto& c : contradicted)
    list.push_back({{"image", c.name},
                    {"outcome", GivenAttitudeOutcomeName(c.outcome)},
                    {"heading_difference_deg", c.heading_difference_deg},
                    {"tilt_from_nadir_deg", c.tilt_from_nadir_deg}});
  j["contradicted"] = list;
  return j.dump();
}

GivenAttitudeSummary ApplyGivenAttitudes(const GivenAttitudeOptions& options,
                                         const std::vector<char>& placed, bool absolute_heading,
                                         double ground_up_m, Scene* scene) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  const int n = static_cast<int>(scene->images.size());
  EVORTHO_CHECK(static_cast<int>(placed.size()) == n);
  GivenAttitudeSummary summary;
  summary.absolute_heading = absolute_heading;
  summary.trusted.assign(n, 0);
  if (!options.use) return summary;

  // Given and layout headings of the placed images with an attitude.
  std::vector<int> members;
  std::vector<double> raw_difference;  // given - layout
  std::vector<GivenAttitudeCheck> checks;
  for (int i = 0; i < n; ++i) {
    const Image& im = scene->images[i];
    if (!placed[i] || !im.attitude) continue;
    const Eigen::Matrix3d given = WorldFromCamRotation(*im.attitude);
    const Eigen::Matrix3d layout = im.cam_from_world.rotation.conjugate().toRotationMatrix();
    GivenAttitudeCheck c;
    c.image_idx = i;
    c.name = im.name;
    c.tilt_from_nadir_deg = std::acos(std::clamp(-given.col(2).z(), -1.0, 1.0)) * kDeg;
    c.heading_difference_deg = WrapDeg(ImageHeadingDeg(given) - ImageHeadingDeg(layout));
    if (c.tilt_from_nadir_deg > options.max_tilt_from_nadir_deg)
      c.outcome = GivenAttitudeOutcome::kTiltContradicted;
    else
      raw_difference.push_back(c.heading_difference_deg);
    checks.push_back(c);
  }
  summary.num_given = static_cast<int>(checks.size());
  if (checks.empty()) return summary;
  summary.median_heading_difference_deg = CircularMedianDeg(raw_difference);
  // Without GNSS the layout's heading is a gauge: the given headings set it.
  const double block_turn_deg = absolute_heading ? 0.0 : summary.median_heading_difference_deg;

  std::vector<double> abs_difference;
  for (GivenAttitudeCheck& c : checks) {
    Image& im = scene->images[c.image_idx];
    if (c.outcome == GivenAttitudeOutcome::kTiltContradicted) {
      ++summary.num_tilt_contradicted;
      summary.contradicted.push_back(c);
      LogWarning(kStage, Str() << im.name << ": given attitude (yaw " << im.attitude->yaw_deg
                               << ", pitch " << im.attitude->pitch_deg << ", roll "
                               << im.attitude->roll_deg << " deg) looks " << c.tilt_from_nadir_deg
                               << " deg from nadir, the images place it as a nadir view: not used");
      continue;
    }
    c.heading_difference_deg = WrapDeg(c.heading_difference_deg - block_turn_deg);
    abs_difference.push_back(std::abs(c.heading_difference_deg));
    const bool agrees = std::abs(c.heading_difference_deg) <= options.max_heading_difference_deg;
    c.outcome = agrees ? GivenAttitudeOutcome::kAgrees : GivenAttitudeOutcome::kHeadingContradicted;
    // Turn the given attitude about the vertical onto the images' heading
    // (a rotation by +theta about up lowers a heading by theta).
    const Eigen::Matrix3d given = WorldFromCamRotation(*im.attitude);
    const double theta_deg = options.keep_given_heading ? 0.0 : c.heading_difference_deg;
    const Eigen::Matrix3d world_from_cam =
        Eigen::AngleAxisd(theta_deg / kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix() * given;
    // Keep the principal ray's ground point (the layout's t_i).
    Eigen::Vector3d centre = CenterInWorld(im.cam_from_world);
    const Eigen::Vector3d axis_before =
        im.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d axis_after = world_from_cam.col(2);
    const double h = centre.z() - ground_up_m;
    if (h > 0 && axis_before.z() < -0.5 && axis_after.z() < -0.5) {
      const Eigen::Vector3d ground_point = centre + axis_before * (h / -axis_before.z());
      centre = ground_point - axis_after * (h / -axis_after.z());
    }
    const Eigen::Quaterniond q(world_from_cam.transpose());
    im.cam_from_world = Rigid3d(q.normalized(), -(q.normalized() * centre));
    if (agrees) {
      ++summary.num_agree;
      summary.trusted[c.image_idx] = 1;
    } else {
      ++summary.num_heading_contradicted;
      summary.contradicted.push_back(c);
      LogWarning(
          kStage,
          Str() << im.name << ": given heading (yaw " << im.attitude->yaw_deg << " deg) is "
                << c.heading_difference_deg << " deg off the images' heading (limit "
                << options.max_heading_difference_deg << " deg): "
                << (options.keep_given_heading ? "kept as given" : "the images' heading is used"));
    }
  }
  summary.median_abs_difference_deg = Median(abs_difference, 0);
  summary.max_abs_difference_deg =
      abs_difference.empty() ? 0 : *std::max_element(abs_difference.begin(), abs_difference.end());
  if (absolute_heading &&
      std::abs(summary.median_heading_difference_deg) > options.max_heading_difference_deg)
    LogWarning(kStage,
               Str() << "the given headings are " << summary.median_heading_difference_deg
                     << " deg off the images' on median (compass or magnetic declination?)");
  LogInfo(kStage, summary.BriefReport());
  return summary;
}

}  // namespace evortho
