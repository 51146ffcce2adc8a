// Where the matches go (issue 22): for every candidate pair of SfM's pair
// selection, the matches left after each step of matching and verification,
// once with the pipeline's FLANN settings and once with exact nearest
// neighbours (cv::BFMatcher on the same descriptors), so that what the
// approximate search loses is visible. Features come from the same cache
// as sfm_bench / build (WORK/features), so a second run only matches.
//
//   matching_diagnostic FRAMES_DIR WORK_DIR [--csv FILE] [--checks N]
//       [--checks-per-1000 X] [--trees N] [--ratio R] [--max-features N]
//       [--features-per-mp X] [--threads N] [--no-brute-force] [--no-guided]
//
// CSV (default WORK/matching_diagnostic.csv), one row per pair and matcher:
//   image_a,image_b,matcher,num_a,num_b,ratio_ab,ratio_ba,mutual,
//   h_inliers,f_inliers,model,threshold_px,inliers,verified
// `mutual` is the putative set handed to verification; `model` is H, F or
// none (the kept model; H wins ties); `inliers` are those of the kept model,
// 0 when the pair failed (fewer than min_inliers, or below min_inlier_ratio
// of the putatives). `--checks` sets the FLANN floor, `--checks-per-1000`
// the scaling (MatchingOptions; 0 = fixed checks). Prints a summary per
// matcher: verified pairs, inliers (median over verified pairs, and total),
// and the pairs one verifies that the other does not. Then, unless
// --no-guided, the pairs FLANN did not verify are matched as SfM's stage 3b
// does (sfm/guided_matching.h: bands predicted by the direct poses, the
// descriptor limit from FLANN's verified pairs), rows with matcher
// "guided" (pairs predicted to overlap less than the minimum are left out).
#include <omp.h>
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/logging.h"
#include "io/frames_folder.h"
#include "sfm/direct_georeferencing.h"
#include "sfm/features.h"
#include "sfm/guided_matching.h"
#include "sfm/matching.h"
#include "sfm/pair_selection.h"
#include "sfm/reconstruction.h"

namespace {

using namespace evortho;

struct PairResult {
  MatchStageCounts counts;
  TwoViewGeometry geometry;
  double match_cpu_s = 0, verify_cpu_s = 0;
};

const char* ModelName(TwoViewModel m) {
  switch (m) {
    case TwoViewModel::kHomography:
      return "H";
    case TwoViewModel::kFundamental:
      return "F";
    default:
      return "none";
  }
}

int Median(std::vector<int> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(
        stderr,
        "usage: %s FRAMES_DIR WORK_DIR [--csv FILE] [--checks N] [--trees N] "
        "[--checks-per-1000 X] [--ratio R] [--max-features N] [--features-per-mp X] [--threads N] "
        "[--no-brute-force] [--no-guided]\n",
        argv[0]);
    return 2;
  }
  try {
    SfmOptions sfm;  // the pipeline's defaults
    const std::string work = argv[2];
    std::string csv_path = work + "/matching_diagnostic.csv";
    bool brute_force = true;
    bool guided = true;
    int threads = 0;
    for (int a = 3; a < argc; ++a) {
      const std::string k = argv[a];
      if (k == "--no-brute-force") {
        brute_force = false;
        continue;
      }
      if (k == "--no-guided") {
        guided = false;
        continue;
      }
      if (a + 1 >= argc) throw Error("missing value for " + k);
      const std::string v = argv[++a];
      if (k == "--csv")
        csv_path = v;
      else if (k == "--checks")
        sfm.matching.min_checks = std::stoi(v);
      else if (k == "--checks-per-1000")
        sfm.matching.checks_per_1000_descriptors = std::stod(v);
      else if (k == "--trees")
        sfm.matching.kd_trees = std::stoi(v);
      else if (k == "--ratio")
        sfm.matching.ratio = std::stod(v);
      else if (k == "--max-features")
        sfm.features.max_features = std::stoi(v);
      else if (k == "--features-per-mp")
        sfm.features.features_per_megapixel = std::stod(v);
      else if (k == "--threads")
        threads = std::stoi(v);
      else
        throw Error("unknown option " + k);
    }
    if (threads > 0) sfm.features.num_threads = threads;
    const int nthreads = threads > 0 ? threads : omp_get_max_threads();

    Scene scene = LoadFramesFolder(argv[1], FramesFolderOptions());
    if (guided) DirectGeoreference(DirectGeorefOptions(), &scene);
    std::vector<ImageFeatures> features;
    const FeatureSummary fs = ExtractFeatures(sfm.features, scene, work + "/features", &features);
    PairSelectionSummary ps;
    const auto pairs = SelectPairs(sfm.pairs, scene, &ps);
    std::printf("%zu images, median %d keypoints, %zu candidate pairs\n", scene.images.size(),
                fs.median_keypoints, pairs.size());

    std::vector<MatchingOptions> matchers = {sfm.matching};
    std::vector<std::string> names = {"flann"};
    if (brute_force) {
      MatchingOptions bf = sfm.matching;
      bf.brute_force = true;
      matchers.push_back(bf);
      names.push_back("bf");
    }
    std::vector<std::vector<PairResult>> results(matchers.size(),
                                                 std::vector<PairResult>(pairs.size()));
    for (size_t m = 0; m < matchers.size(); ++m) {
      std::string err;
      if (!matchers[m].Check(&err)) throw Error(err);
        // One pair at a time per thread; each builds its own two indexes
        // (the pipeline builds one per image and shares it: same search).
#pragma omp parallel for schedule(dynamic) num_threads(nthreads)
      for (int k = 0; k < static_cast<int>(pairs.size()); ++k) {
        const int a = pairs[k].first, b = pairs[k].second;
        PairResult& r = results[m][k];
        const double t0 = ThreadCpuSeconds();
        const auto putative = MatchDescriptors(matchers[m], features[a], features[b], &r.counts);
        const double t1 = ThreadCpuSeconds();
        r.geometry = VerifyMatches(matchers[m], features[a], features[b], putative);
        r.geometry.image_a = a;
        r.geometry.image_b = b;
        r.match_cpu_s = t1 - t0;
        r.verify_cpu_s = ThreadCpuSeconds() - t1;
      }
    }

    // Stage 3b on the pairs FLANN lost.
    std::vector<PairResult> guided_results(pairs.size());
    std::vector<char> guided_tried(pairs.size(), 0);
    int guided_no_overlap = 0;
    double guided_limit = 0;
    if (guided && scene.ground_up_m) {
      GuidedMatchingOptions go = sfm.guided;
      std::vector<TwoViewGeometry> verified;
      for (const auto& r : results[0])
        if (r.geometry.verified()) verified.push_back(r.geometry);
      go.max_descriptor_distance = guided_limit =
          JunkDescriptorDistance(features, verified, go.junk_distance_quantile);
      std::vector<PairPrediction> predictions(pairs.size());
      for (size_t k = 0; k < pairs.size(); ++k) {
        if (results[0][k].geometry.verified()) continue;
        PairPrediction& p = predictions[k];
        if (!PriorPrediction(go, scene, pairs[k].first, pairs[k].second, *scene.ground_up_m, &p))
          continue;
        if (std::max(PredictedOverlap(p), PredictedOverlap(p.Swapped())) <
            go.min_overlap_fraction) {
          ++guided_no_overlap;
          continue;
        }
        guided_tried[k] = 1;
      }
#pragma omp parallel for schedule(dynamic) num_threads(nthreads)
      for (int k = 0; k < static_cast<int>(pairs.size()); ++k) {
        if (!guided_tried[k]) continue;
        PairResult& r = guided_results[k];
        GuidedMatchCounts gc;
        const double t0 = ThreadCpuSeconds();
        r.geometry = MatchGuided(go, sfm.matching, features[pairs[k].first],
                                 features[pairs[k].second], predictions[k], &gc);
        r.counts = gc.final_counts;
        r.match_cpu_s = ThreadCpuSeconds() - t0;
      }
    }

    std::ofstream csv(csv_path);
    if (!csv) throw Error("cannot write", csv_path);
    csv << "image_a,image_b,matcher,num_a,num_b,ratio_ab,ratio_ba,mutual,h_inliers,"
           "f_inliers,model,threshold_px,inliers,verified\n";
    for (size_t k = 0; k < pairs.size(); ++k)
      for (size_t m = 0; m < matchers.size(); ++m) {
        const PairResult& r = results[m][k];
        const TwoViewGeometry& g = r.geometry;
        csv << scene.images[pairs[k].first].name << "," << scene.images[pairs[k].second].name << ","
            << names[m] << "," << r.counts.num_a << "," << r.counts.num_b << ","
            << r.counts.ratio_ab << "," << r.counts.ratio_ba << "," << r.counts.mutual << ","
            << g.num_homography_inliers << "," << g.num_fundamental_inliers << ","
            << ModelName(g.model) << "," << matchers[m].ransac_threshold_px << ","
            << g.inliers.size() << "," << (g.verified() ? 1 : 0) << "\n";
      }
    for (size_t k = 0; k < pairs.size(); ++k) {
      if (!guided_tried[k]) continue;
      const PairResult& r = guided_results[k];
      const TwoViewGeometry& g = r.geometry;
      csv << scene.images[pairs[k].first].name << "," << scene.images[pairs[k].second].name
          << ",guided," << r.counts.num_a << "," << r.counts.num_b << "," << r.counts.ratio_ab
          << "," << r.counts.ratio_ba << "," << r.counts.mutual << "," << g.num_homography_inliers
          << "," << g.num_fundamental_inliers << "," << ModelName(g.model) << ","
          << sfm.matching.ransac_threshold_px << "," << g.inliers.size() << ","
          << (g.verified() ? 1 : 0) << "\n";
    }

    for (size_t m = 0; m < matchers.size(); ++m) {
      std::vector<int> inl, mutual, ratio;
      int64_t total = 0, homography = 0;
      double match_cpu = 0, verify_cpu = 0;
      for (const auto& r : results[m]) {
        match_cpu += r.match_cpu_s;
        verify_cpu += r.verify_cpu_s;
        ratio.push_back(r.counts.ratio_ab);
        mutual.push_back(r.counts.mutual);
        if (!r.geometry.verified()) continue;
        inl.push_back(static_cast<int>(r.geometry.inliers.size()));
        total += r.geometry.inliers.size();
        homography += r.geometry.model == TwoViewModel::kHomography;
      }
      std::printf(
          "%-6s verified %zu / %zu pairs (%lld H), inliers median %d total %lld; "
          "median per pair: ratio a->b %d, mutual %d; CPU matching %.1f s, "
          "verification %.1f s\n",
          names[m].c_str(), inl.size(), pairs.size(), static_cast<long long>(homography),
          Median(inl), static_cast<long long>(total), Median(ratio), Median(mutual), match_cpu,
          verify_cpu);
    }
    if (matchers.size() == 2) {
      int only_bf = 0, only_flann = 0;
      std::vector<int> permille;  // FLANN inliers / BF inliers on pairs both verify
      for (size_t k = 0; k < pairs.size(); ++k) {
        const auto& f = results[0][k].geometry;
        const auto& b = results[1][k].geometry;
        only_bf += b.verified() && !f.verified();
        only_flann += f.verified() && !b.verified();
        if (f.verified() && b.verified())
          permille.push_back(static_cast<int>(1000.0 * f.inliers.size() / b.inliers.size()));
      }
      std::printf(
          "pairs verified by bf only %d, by flann only %d; flann/bf inliers on "
          "pairs both verify: median %.3f\n",
          only_bf, only_flann, Median(permille) / 1000.0);
    }
    if (guided) {
      int tried = 0, recovered = 0;
      int64_t total = 0;
      double cpu = 0;
      std::vector<int> inl;
      for (size_t k = 0; k < pairs.size(); ++k) {
        if (!guided_tried[k]) continue;
        ++tried;
        cpu += guided_results[k].match_cpu_s;
        if (!guided_results[k].geometry.verified()) continue;
        ++recovered;
        total += guided_results[k].geometry.inliers.size();
        inl.push_back(static_cast<int>(guided_results[k].geometry.inliers.size()));
      }
      std::printf(
          "guided (direct poses) on the pairs flann lost: %d tried, %d below the predicted "
          "overlap, "
          "%d verified, inliers median %d total %lld, descriptor limit %.3f, CPU %.1f s\n",
          tried, guided_no_overlap, recovered, Median(inl), static_cast<long long>(total),
          guided_limit, cpu);
    }
    std::printf("csv %s\n", csv_path.c_str());
    return 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
