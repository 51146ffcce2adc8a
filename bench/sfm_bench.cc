// Runs evortho's SfM on a frames folder and prints timing, memory and the
// quality figures (used by bench/sfm_vs_colmap.sh and docs/sfm.md).
//   sfm_bench FRAMES_DIR WORK_DIR [--features sift|orb|akaze] [--gnss FILE]
//             [--gnss-sigma M] [--no-direct] [--threads N] [--guided 0|1]
//             [--leftover-passes N] [--rematch-registered 0|1]
//             [--max-features N] [--features-per-mp X]
// (--guided: stage 3b, guided matching by the direct poses; the other two:
// stage 6e, issue 22.)
#include <sys/resource.h>
#include <cstdio>
#include <cstring>
#include <string>

#include "core/error.h"
#include "core/logging.h"
#include "io/frames_folder.h"
#include "sfm/direct_georeferencing.h"
#include "sfm/reconstruction.h"

int main(int argc, char** argv) {
  using namespace evortho;
  if (argc < 3) {
    std::fprintf(stderr,
                 "usage: %s FRAMES_DIR WORK_DIR [--features T] [--gnss FILE] "
                 "[--gnss-sigma M]\n",
                 argv[0]);
    return 2;
  }
  try {
    SfmOptions options;
    options.work_dir = argv[2];
    FramesFolderOptions ff;
    bool direct = true;
    for (int a = 3; a < argc; ++a) {
      const std::string k = argv[a];
      if (k == "--no-direct") {
        direct = false;
        continue;
      }
      if (a + 1 >= argc) throw Error("missing value for " + k);
      const std::string v = argv[++a];
      if (k == "--features")
        options.features.type = FeatureTypeFromName(v);
      else if (k == "--gnss")
        ff.gnss_path = v;
      else if (k == "--gnss-sigma")
        options.bundle.gnss_sigma_m = options.init.gnss_sigma_m = std::stod(v);
      else if (k == "--ransac")
        options.matching.ransac_method = std::stoi(v);
      else if (k == "--checks")
        options.matching.min_checks = std::stoi(v);
      else if (k == "--checks-per-1000")
        options.matching.checks_per_1000_descriptors = std::stod(v);
      else if (k == "--refine-rotations")
        options.refine_rotations = v == "1";
      else if (k == "--max-features")
        options.features.max_features = std::stoi(v);
      else if (k == "--features-per-mp")
        options.features.features_per_megapixel = std::stod(v);
      else if (k == "--guided")
        options.guided_prior_matching = v == "1";
      else if (k == "--leftover-passes")
        options.leftovers.max_passes = std::stoi(v);
      else if (k == "--rematch-registered")
        options.leftovers.rematch_registered_pairs = v == "1";
      else if (k == "--threads")
        options.features.num_threads = options.matching.num_threads = options.guided.num_threads =
            options.bundle.solver_threads = std::stoi(v);
      else
        throw Error("unknown option " + k);
    }
    Timer total;
    Scene scene = LoadFramesFolder(argv[1], ff);
    if (direct) DirectGeoreference(DirectGeorefOptions(), &scene);
    Timer sfm_timer;
    const SfmSummary s = RunSfm(options, &scene);
    std::printf("%s\n", s.BriefReport().c_str());
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    std::printf("cpu_seconds %.2f\n", ru.ru_utime.tv_sec + ru.ru_stime.tv_sec +
                                          1e-6 * (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec));
    std::printf(
        "sfm_seconds %.2f total_seconds %.2f peak_rss_mb %.1f registered %d/%d rmse_px %.3f\n",
        sfm_timer.ElapsedSeconds(), total.ElapsedSeconds(), PeakRssBytes() / 1048576.0,
        s.num_registered, s.num_images, s.rmse_px);
    std::printf(
        "verified_pairs %d prior_guided_recovered %d/%d rematched_recovered %d/%d "
        "registered_by_pnp %d points %d observations %d\n",
        s.matching.num_verified, s.prior_guided.num_recovered, s.prior_guided.num_tried,
        s.leftovers.num_pairs_recovered, s.leftovers.num_pairs_rematched,
        s.leftovers.num_registered_by_pnp, s.num_points, s.num_observations);
    for (const auto& u : s.unregistered_images)
      std::printf("unregistered %s: %s (%s), overlap %.2f\n", u.name.c_str(),
                  UnregisteredReasonName(u.reason).c_str(), u.detail.c_str(),
                  u.overlap_with_registered);
    return s.success ? 0 : 1;
  } catch (const Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
