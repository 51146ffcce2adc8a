// DSM-from-points benchmark: grids the sparse points of an SfM model
// (COLMAP text points3D.txt in the site's ENU frame, as `evortho build`
// writes it to <work>/sparse) with the given DsmOptions and compares the
// result with a reference DSM (e.g. the simulator's truth/dsm.tif): height
// RMSE, bias and the fraction within a tolerance, on ground and on elevated
// (roof) cells separately. The site frame comes from the frames folder
// exactly as the build derives it (frames folder + direct georeferencing).
//
//   dsm_bench --frames PREP/rgb --sparse W/sparse --truth SEQ/truth/dsm.tif
//       [--cell 0] [--quantile 0.5] [--fill pushpull|lowest|nearest] [--median 0]
//       [--smooth 1] [--write dsm.tif]
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "io/frames_folder.h"
#include "ortho/dsm.h"
#include "sfm/direct_georeferencing.h"

using namespace evortho;

int main(int argc, char** argv) {
  CLI::App app("grid the sparse points into a DSM and compare it with a reference DSM");
  std::string frames, sparse, truth, write_path;
  DsmOptions o;
  std::string fill = "pushpull";
  double threshold_m = 1.0, tolerance_m = 0.5;
  app.add_option("--frames", frames, "frames folder the model was built from")->required();
  app.add_option("--sparse", sparse, "folder with points3D.txt (site ENU)")->required();
  app.add_option("--truth", truth, "reference DSM GeoTIFF")->required();
  app.add_option("--cell", o.cell_m, "cell (m), 0 = auto");
  app.add_option("--spacings", o.auto_cell_spacings, "auto cell = this x mean point spacing");
  app.add_option("--quantile", o.cell_quantile, "per-cell height quantile");
  app.add_option("--fill", fill, "pushpull, lowest or nearest");
  app.add_option("--support", o.min_support, "min supporting neighbours (0 = off)");
  app.add_option("--outlier", o.outlier_threshold_m, "outlier threshold (m)");
  app.add_option("--median", o.median_filter_cells, "median filter window (0, 3, 5)");
  app.add_option("--smooth", o.smoothing_cells, "Gaussian sigma (cells)");
  app.add_option("--threshold", threshold_m, "elevated above the reference median by (m)");
  app.add_option("--tolerance", tolerance_m, "within-tolerance (m)");
  app.add_option("--write", write_path, "write the DSM (GeoTIFF)");
  CLI11_PARSE(app, argc, argv);
  o.fill = fill == "lowest"    ? DsmFill::kLowest
           : fill == "nearest" ? DsmFill::kNearest
                               : DsmFill::kPushPull;
  try {
    Scene scene = LoadFramesFolder(frames, FramesFolderOptions());
    DirectGeoreference(DirectGeorefOptions(), &scene);
    std::ifstream in(sparse + "/points3D.txt");
    if (!in) throw Error("cannot read", sparse + "/points3D.txt");
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ls(line);
      long id;
      Point3D p;
      if (ls >> id >> p.xyz.x() >> p.xyz.y() >> p.xyz.z()) scene.points.push_back(p);
    }
    DsmSummary ds;
    const HeightGrid dsm = BuildDsmFromPoints(o, scene, &ds);
    const Eigen::Vector2d lo(dsm.x0, dsm.y0 - dsm.heights.rows * dsm.cell_m);
    const Eigen::Vector2d hi(dsm.x0 + dsm.heights.cols * dsm.cell_m, dsm.y0);
    const HeightGrid ref = LoadDsm(truth, scene.site, lo, hi, 0);
    {
      // The points themselves against the reference: on roofs / on the ground.
      int64_t n_roof = 0, n_ground = 0, roof_ok = 0, ground_ok = 0;
      const double ground = ref.HeightAt(ref.x0 + ref.cell_m * ref.heights.cols / 2,
                                         ref.y0 - ref.cell_m * ref.heights.rows / 2);
      for (const auto& p : scene.points) {
        const Eigen::Vector3d u = scene.site.UtmFromEnu(p.xyz);
        const double h = ref.HeightAt(u.x(), u.y());
        if (!(h == h)) continue;
        const bool roof = h > ground + threshold_m;
        (roof ? n_roof : n_ground) += 1;
        (roof ? roof_ok : ground_ok) += std::abs(u.z() - h) <= tolerance_m;
      }
      std::printf("points: %lld over roofs (%lld within tolerance), %lld over ground (%lld)\n",
                  static_cast<long long>(n_roof), static_cast<long long>(roof_ok),
                  static_cast<long long>(n_ground), static_cast<long long>(ground_ok));
    }
    const DsmErrorStats st = CompareDsm(dsm, ref, threshold_m, tolerance_m);
    std::printf(
        "cell %.3f m (%dx%d), %d points, ground %.2f m: ground %lld cells rmse %.3f m bias "
        "%+.3f m within %.1f %% | elevated %lld cells rmse %.3f m bias %+.3f m within %.1f %%\n",
        ds.cell_m, ds.cols, ds.rows, ds.num_points, st.ground_m,
        static_cast<long long>(st.ground_cells), st.rmse_ground_m, st.bias_ground_m,
        100 * st.within_ground, static_cast<long long>(st.elevated_cells), st.rmse_elevated_m,
        st.bias_elevated_m, 100 * st.within_elevated);
    if (!write_path.empty()) WriteDsm(write_path, dsm, scene.site.utm().Epsg());
  } catch (const Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
