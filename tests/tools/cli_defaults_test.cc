// The CLI's defaults are the library's: every default `evortho build --help`
// and `evortho prepare --help` show equals the value in a default-constructed
// BuildOptions / PrepareOptions (tools/option_binder.h binds the options to
// the structs' fields, so a changed library default changes the CLI), and
// no option shows a default this table does not know.
#include <gtest/gtest.h>

#include <map>
#include <regex>
#include <sstream>

#include "pipeline/build.h"
#include "pipeline/prepare.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {
using testing::CliPath;
using testing::RunCommand;

// CLI11 shows numbers as a stream prints them.
template <typename T>
std::string Text(const T& v) {
  std::ostringstream ss;
  ss << v;
  return ss.str();
}

// Option name -> the default --help shows after '=' ("" = none shown).
std::map<std::string, std::string> HelpDefaults(const std::string& command, std::string* help) {
  EXPECT_EQ(RunCommand(CliPath() + " " + command + " --help", help), 0) << *help;
  std::map<std::string, std::string> out;
  // "  --name TYPE:check=default   description": the option column is
  // words separated by single spaces, the description follows two or more.
  const std::regex option(R"(^  (?:-\w,)?(--[\w-]+)((?: \S+)*))");
  std::istringstream lines(*help);
  std::string line;
  while (std::getline(lines, line)) {
    std::smatch m;
    if (!std::regex_search(line, m, option)) continue;
    const std::string type = m[2];
    const size_t eq = type.rfind('=');
    out[m[1]] = eq == std::string::npos ? "" : type.substr(eq + 1);
  }
  return out;
}

void ExpectDefaults(const std::string& command, const std::map<std::string, std::string>& expected,
                    std::string* help) {
  const std::map<std::string, std::string> shown = HelpDefaults(command, help);
  for (const auto& [name, value] : expected) {
    ASSERT_TRUE(shown.count(name)) << command << " has no option " << name << "\n" << *help;
    EXPECT_EQ(shown.at(name), value) << command << " " << name;
  }
  for (const auto& [name, value] : shown) {
    if (!value.empty()) {
      EXPECT_TRUE(expected.count(name)) << command << " " << name << " shows default '" << value
                                        << "': add it to this test with its library field";
    }
  }
}

TEST(CliDefaults, BuildShowsTheBuildOptionsDefaults) {
  const BuildOptions o;
  const std::map<std::string, std::string> expected = {
      {"--resolution", o.ortho.resolution_m > 0 ? Text(o.ortho.resolution_m) : "auto"},
      {"--mode", o.mode == BuildMode::kSfm ? "sfm" : "direct"},
      {"--min-agl", Text(o.selection.min_agl_m)},
      {"--tile-size", Text(o.ortho.tile_size)},
      {"--features", FeatureTypeName(o.sfm.features.type)},
      {"--gnss-bias-knots", Text(o.sfm.bundle.gnss_bias_knot_s)},
      {"--gnss-sigma", Text(o.sfm.bundle.gnss_sigma_m)},
      {"--surface", o.ortho.surface == SurfaceKind::kDsm ? "dsm" : "plane"},
      {"--blend", BlendModeName(o.ortho.blend.mode)},
      {"--seams", SeamModeName(o.ortho.seams.mode)},
      {"--max-gsd-ratio", Text(o.ortho.view_gsd.max_gsd_ratio)},
      {"--gsd-weight", Text(o.ortho.view_gsd.gsd_weight)},
      {"--exposure", o.ortho.exposure.enabled ? ExposureModeName(o.ortho.exposure.mode) : "none"},
      {"--interpolation",
       o.ortho.interpolation == OrthoInterpolation::kBicubic ? "bicubic" : "bilinear"},
      // Shown without a default: unset in the library too.
      {"--ground-alt", ""},
      {"--flight-height", ""},
  };
  EXPECT_FALSE(o.direct.ground_alt_m.has_value());
  EXPECT_FALSE(o.flight_height_m.has_value());
  std::string help;
  ExpectDefaults("build", expected, &help);
  // The sigma defaults are in the help text of --ground-sigma.
  EXPECT_NE(help.find("sigma of --ground-alt (default " + Text(o.ground_alt_sigma_m) +
                      " m) or --flight-height (default " + Text(o.flight_height_sigma_m) + " m)"),
            std::string::npos)
      << help;
}

TEST(CliDefaults, PrepareShowsThePrepareOptionsDefaults) {
  const PrepareOptions o;
  std::string fusion;
  for (const std::string& m : o.fusion_methods) fusion += (fusion.empty() ? "" : ",") + m;
  const std::map<std::string, std::string> expected = {
      {"--bayer", o.recording.bayer},
      {"--method", o.reconstruction.method},
      {"--window", Text(o.reconstruction.window_s * 1e3)},
      {"--history", Text(o.reconstruction.history_s * 1e3)},
      {"--contrast", Text(o.reconstruction.contrast_threshold)},
      {"--cutoff-hz", Text(o.reconstruction.cutoff_hz)},
      {"--cutoff-events", Text(o.reconstruction.cutoff_events)},
      {"--voxel-bins", Text(o.reconstruction.voxel_bins)},
      {"--onnx-state-channels", Text(o.reconstruction.onnx_state_channels)},
      {"--max-rate", Text(o.rotation.max_rate_rad_s)},
      {"--rate-guard", Text(o.rotation.guard_s)},
      {"--rotation-window", Text(o.rotation.averaging_window_s)},
      {"--gyro-smoothing", Text(o.gyro_smoothing_s)},
      {"--min-agl", Text(o.altitude.min_agl_m)},
      {"--range-latency", Text(o.altitude.range_latency_s)},
      {"--spacing", Text(o.downsample.spacing_m)},
      {"--fusion", fusion.empty() ? "none" : fusion},
      {"--max-frames", Text(o.max_frames)},
  };
  std::string help;
  ExpectDefaults("prepare", expected, &help);
}

}  // namespace
}  // namespace evortho
