#include "pipeline/compare.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "io/csv.h"
#include "io/frames_folder.h"
#include "io/image_io.h"

namespace evortho {

namespace fs = std::filesystem;

bool CompareOptions::Check(std::string* error) const {
  if (!build.Check(error)) return false;
  if (!eval.Check(error)) return false;
  if (detail_px < 16) {
    if (error) *error = "compare: detail_px must be >= 16";
    return false;
  }
  if (figure_panel_px < 64) {
    if (error) *error = "compare: figure_panel_px must be >= 64";
    return false;
  }
  if (detail.width < 0 || detail.height < 0) {
    if (error) *error = "compare: detail must have a positive size";
    return false;
  }
  return true;
}

namespace {

bool IsFramesFolder(const fs::path& dir) {
  if (!fs::is_directory(dir)) return false;
  if (fs::exists(dir / "frames.csv")) return true;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && IsImageFileName(e.path().filename().string())) return true;
  return false;
}

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return v > 0 ? "inf" : "n/a";
  std::ostringstream o;
  o << std::fixed << std::setprecision(digits) << v;
  return o.str();
}

cv::Mat ToBgr(const cv::Mat& m) {
  if (m.channels() == 3) return m;
  cv::Mat out;
  cv::cvtColor(m, out, cv::COLOR_GRAY2BGR);
  return out;
}

// One column of the figure: the mosaic at the figure scale with the detail
// box, and the detail crop below; failures as a gray placeholder.
struct Column {
  std::string title, subtitle;
  cv::Mat overview, detail;
};

cv::Mat AssembleFigure(const std::vector<Column>& cols) {
  const int gap = 10, title_h = 44;
  int width = gap, over_h = 0, det_h = 0;
  for (const auto& c : cols) {
    width += c.overview.cols + gap;
    over_h = std::max(over_h, c.overview.rows);
    det_h = std::max(det_h, c.detail.rows);
  }
  cv::Mat fig(title_h + over_h + gap + det_h + gap, width, CV_8UC3, cv::Scalar::all(255));
  int x = gap;
  for (const auto& c : cols) {
    cv::putText(fig, c.title, {x, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar::all(0), 1,
                cv::LINE_AA);
    cv::putText(fig, c.subtitle, {x, 36}, cv::FONT_HERSHEY_SIMPLEX, 0.42, cv::Scalar::all(60), 1,
                cv::LINE_AA);
    c.overview.copyTo(fig(cv::Rect(x, title_h, c.overview.cols, c.overview.rows)));
    c.detail.copyTo(fig(cv::Rect(x, title_h + over_h + gap, c.detail.cols, c.detail.rows)));
    x += c.overview.cols + gap;
  }
  return fig;
}

// Median shift before any fit: the similarity's (which also sees shifts
// beyond a quarter patch) when fitted, else the local shift field's (m when
// metric, else px).
double AbsoluteMedianShift(const EvalSummary& e) {
  if (e.similarity.fitted) return e.similarity.absolute_median_shift_m;
  return e.shifts.metric ? e.shifts.median_m : e.shifts.median_px;
}

// "0.98500 (-15000)": the reference -> mosaic scale and its ppm.
std::string ScaleCell(const GlobalSimilarity& g) {
  if (!g.fitted) return "-";
  return Fixed(g.scale, 5) + " (" + Fixed(g.scale_ppm, 0) + ")";
}

}  // namespace

std::vector<std::string> ListFramesFolders(const std::string& prep_dir) {
  if (!fs::is_directory(prep_dir)) throw Error("not a folder", prep_dir);
  std::vector<std::string> fused;
  std::vector<std::string> out;
  for (const char* name : {"rgb", "events"})
    if (IsFramesFolder(fs::path(prep_dir) / name)) out.push_back(name);
  for (const auto& e : fs::directory_iterator(prep_dir)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("fused_", 0) == 0 && IsFramesFolder(e.path())) fused.push_back(name);
  }
  std::sort(fused.begin(), fused.end());
  out.insert(out.end(), fused.begin(), fused.end());
  return out;
}

std::string TypeLabel(const std::string& folder) {
  if (folder == "rgb") return "RGB";
  if (folder == "events") return "Events";
  if (folder.rfind("fused_", 0) == 0) return "Fused " + folder.substr(6);
  return folder;
}

std::string CompareTableMarkdown(const CompareSummary& s) {
  // Best value per column among the successful rows.
  double best[4] = {-1e300, -1e300, -1e300, -1e300};
  for (const auto& r : s.rows) {
    if (!r.ok) continue;
    const auto& m = r.eval.metrics;
    const double v[4] = {m.psnr_color_db, m.psnr_gray_db, m.ssim, m.nonzero_pixels * 1e-6};
    for (int k = 0; k < 4; ++k)
      if (!std::isnan(v[k])) best[k] = std::max(best[k], v[k]);
  }
  std::ostringstream o;
  o << "| Sequence | Type | PSNR Color [dB] | PSNR Gray [dB] | SSIM | Non-zero pixels [M] "
       "| Build [s] | Frames registered | Absolute median shift (patches matched) "
       "| Scale (ppm) |\n"
    << "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : s.rows) {
    o << "| " << s.sequence << " | " << r.type << " | ";
    if (!r.ok) {
      o << "failed | failed | failed | failed | " << Fixed(r.build_seconds, 1) << " | "
        << r.frames_registered << "/" << r.frames << " | - | - |\n";
      continue;
    }
    const auto& m = r.eval.metrics;
    const double v[4] = {m.psnr_color_db, m.psnr_gray_db, m.ssim, m.nonzero_pixels * 1e-6};
    const int digits[4] = {2, 2, 3, 3};
    for (int k = 0; k < 4; ++k) {
      const std::string cell = Fixed(v[k], digits[k]);
      const bool is_best = v[k] == best[k];
      o << (is_best ? "**" + cell + "**" : cell) << " | ";
    }
    const auto& sh = r.eval.shifts;
    std::string shift = "-";
    if (sh.patches_used > 0)
      shift = (sh.metric ? Fixed(AbsoluteMedianShift(r.eval) * 100, 1) + " cm"
                         : Fixed(AbsoluteMedianShift(r.eval), 2) + " px") +
              " (" + std::to_string(sh.patches_used) + "/" + std::to_string(sh.patches_textured) +
              " patches)";
    o << Fixed(r.build_seconds, 1) << " | " << r.frames_registered << "/" << r.frames << " | "
      << shift << " | " << ScaleCell(r.eval.similarity) << " |\n";
  }
  bool any_failed = false;
  for (const auto& r : s.rows) any_failed = any_failed || !r.ok;
  if (any_failed) {
    o << "\nFailures:\n";
    for (const auto& r : s.rows)
      if (!r.ok) o << "- " << r.type << ": " << r.failure << "\n";
  }
  return o.str();
}

namespace {

// Builds one frames folder of PREP and evaluates its mosaic against the
// reference; a failed build or evaluation is a row with its reason.
CompareRow BuildAndEvaluate(const CompareOptions& options, const std::string& prep_dir,
                            const std::string& reference_path, const std::string& out_dir,
                            const std::string& folder) {
  CompareRow row;
  row.folder = folder;
  row.type = TypeLabel(folder);
  row.mosaic_path = (fs::path(out_dir) / (folder + ".tif")).string();
  const std::string dir = (fs::path(prep_dir) / folder).string();
  LogInfo("compare", Str() << "building " << row.type << " from " << dir);
  Timer build_timer;
  try {
    if (!fs::is_directory(dir)) throw Error("frames folder not found", dir);
    BuildOptions bo = options.build;
    if (!bo.work_dir.empty()) bo.work_dir = (fs::path(bo.work_dir) / folder).string();
    const BuildSummary b = BuildMosaic(bo, dir, row.mosaic_path);
    row.built = true;
    row.frames = b.input.images_loaded;
    // SfM: frames registered by SfM; direct mode: frames with a pose.
    row.frames_registered = b.images_registered > 0 || b.mode_used == "sfm" ? b.images_registered
                                                                            : b.direct.images_posed;
    row.frames_used = b.ortho.num_frames_used;
  } catch (const Cancelled&) {
    throw;
  } catch (const Error& e) {
    row.failure = std::string("build failed: ") + e.what();
  }
  row.build_seconds = build_timer.ElapsedSeconds();
  if (row.built) {
    EvalOptions eo = options.eval;
    eo.keep_registered = true;
    eo.diff_path = (fs::path(out_dir) / ("diff_" + folder + ".png")).string();
    try {
      row.eval = EvaluateFiles(eo, row.mosaic_path, reference_path);
      row.ok = row.eval.ok();
      if (!row.ok) row.failure = row.eval.status + ": " + row.eval.reason;
      WriteTextFileAtomic((fs::path(out_dir) / ("eval_" + folder + ".json")).string(),
                          EvalSummaryToJson(row.eval).dump(2) + "\n");
    } catch (const Cancelled&) {
      throw;
    } catch (const Error& e) {
      row.failure = std::string("evaluation failed: ") + e.what();
    }
  }
  LogInfo("compare", Str() << row.type << ": "
                           << (row.ok ? Str() << "PSNR " << Fixed(row.eval.metrics.psnr_color_db, 2)
                                              << " dB, SSIM " << Fixed(row.eval.metrics.ssim, 3)
                                      : Str() << "failed (" << row.failure << ")")
                                  .str()
                           << ", build " << Fixed(row.build_seconds, 1) << " s");
  return row;
}

// compare.md, compare.csv and the rows of compare.json (returned; the
// figure and the time are added to it).
nlohmann::json WriteTables(const std::string& reference_path, const std::string& out_dir,
                           CompareSummary* summary) {
  CompareSummary& s = *summary;
  s.table_markdown = CompareTableMarkdown(s);
  s.markdown_path = (fs::path(out_dir) / "compare.md").string();
  s.csv_path = (fs::path(out_dir) / "compare.csv").string();
  s.json_path = (fs::path(out_dir) / "compare.json").string();
  s.figure_path = (fs::path(out_dir) / "compare.png").string();
  WriteTextFileAtomic(s.markdown_path, "# evortho compare: " + s.sequence +
                                           "\n\nReference: " + reference_path + "\n\n" +
                                           s.table_markdown + "\nFigure: compare.png\n");
  std::vector<std::vector<std::string>> csv_rows;
  nlohmann::json j;
  j["sequence"] = s.sequence;
  j["reference"] = reference_path;
  j["rows"] = nlohmann::json::array();
  for (const auto& r : s.rows) {
    const auto& m = r.eval.metrics;
    auto num = [&](double v, int d) { return r.ok ? Fixed(v, d) : std::string("failed"); };
    const GlobalSimilarity& g = r.eval.similarity;
    const bool metric = r.ok && r.eval.shifts.metric;
    auto sim = [&](double v, int d) { return r.ok && g.fitted ? Fixed(v, d) : std::string(""); };
    csv_rows.push_back(
        {s.sequence, r.type, num(m.psnr_color_db, 4), num(m.psnr_gray_db, 4), num(m.ssim, 5),
         num(m.nonzero_pixels * 1e-6, 6), Fixed(r.build_seconds, 2),
         std::to_string(r.frames_registered), std::to_string(r.frames),
         metric && r.eval.shifts.patches_used > 0 ? Fixed(AbsoluteMedianShift(r.eval), 4)
                                                  : std::string(""),
         sim(g.scale, 6), sim(g.scale_ppm, 0), sim(g.rotation_deg, 4),
         metric ? sim(g.translation_east_m, 4) : "", metric ? sim(g.translation_north_m, 4) : "",
         metric ? sim(g.residual_rms_m, 4) : "", r.ok ? "ok" : r.failure});
    nlohmann::json jr = {{"folder", r.folder},
                         {"type", r.type},
                         {"status", r.ok ? "ok" : "failed"},
                         {"mosaic", r.built ? r.mosaic_path : ""},
                         {"build_seconds", r.build_seconds},
                         {"frames", r.frames},
                         {"frames_registered", r.frames_registered},
                         {"frames_used", r.frames_used}};
    if (!r.ok) jr["failure"] = r.failure;
    if (r.ok && g.fitted) {
      jr["scale"] = g.scale;
      jr["scale_ppm"] = g.scale_ppm;
      jr["rotation_deg"] = g.rotation_deg;
    }
    if (metric && r.eval.shifts.patches_used > 0)
      jr["absolute_median_shift_m"] = AbsoluteMedianShift(r.eval);
    if (r.built && !r.eval.status.empty()) jr["eval"] = EvalSummaryToJson(r.eval);
    j["rows"].push_back(jr);
  }
  WriteCsvAtomic(
      s.csv_path,
      {"Sequence", "Type", "PSNR Color [dB]", "PSNR Gray [dB]", "SSIM", "Non-zero pixels [M]",
       "Build [s]", "Frames registered", "Frames", "Absolute median shift [m]", "Scale",
       "Scale [ppm]", "Rotation [deg]", "Translation east [m]", "Translation north [m]",
       "Residual after similarity RMS [m]", "Status"},
      csv_rows);
  return j;
}

// compare.png: the reference and every mosaic in the reference grid at one
// scale, with a detail crop (options.detail or the most textured area).
void WriteFigure(const CompareOptions& options, const std::string& reference_path,
                 CompareSummary* summary) {
  CompareSummary& s = *summary;
  const EvalRaster ref = ReadEvalRaster(reference_path);
  cv::Mat covered = cv::Mat::zeros(ref.image.size(), CV_8U);
  for (const auto& r : s.rows)
    if (r.ok && r.eval.registered_valid.size() == ref.image.size())
      covered |= r.eval.registered_valid;
  covered &= ref.valid;
  if (options.detail.area() > 0) {
    s.detail = options.detail & cv::Rect(0, 0, ref.image.cols, ref.image.rows);
    if (s.detail.area() <= 0)
      throw Error("detail rectangle is outside the reference", reference_path, "--detail");
  } else {
    s.detail = MostTexturedRegion(ref.image, cv::countNonZero(covered) > 0 ? covered : ref.valid,
                                  options.detail_px);
  }
  const double scale =
      std::min(1.0, double(options.figure_panel_px) / std::max(ref.image.cols, ref.image.rows));
  const cv::Size panel(std::max(1, int(ref.image.cols * scale)),
                       std::max(1, int(ref.image.rows * scale)));
  const int detail_w = panel.width;
  const int detail_h =
      std::max(1, int(std::lround(detail_w * double(s.detail.height) / s.detail.width)));
  auto make_column = [&](const cv::Mat& img, const cv::Mat& valid, const std::string& title,
                         const std::string& subtitle) {
    Column c;
    c.title = title;
    c.subtitle = subtitle;
    cv::Mat bgr = ToBgr(img).clone();
    bgr.setTo(cv::Scalar(235, 235, 235), valid == 0);
    cv::resize(bgr, c.overview, panel, 0, 0, cv::INTER_AREA);
    const cv::Rect box(int(s.detail.x * scale), int(s.detail.y * scale),
                       std::max(2, int(s.detail.width * scale)),
                       std::max(2, int(s.detail.height * scale)));
    cv::rectangle(c.overview, box, cv::Scalar(0, 0, 255), 2);
    cv::resize(bgr(s.detail), c.detail, {detail_w, detail_h}, 0, 0,
               s.detail.width < detail_w ? cv::INTER_NEAREST : cv::INTER_AREA);
    return c;
  };
  std::vector<Column> cols;
  cols.push_back(make_column(ref.image, ref.valid, "Reference", s.sequence));
  for (const auto& r : s.rows) {
    if (r.ok && r.eval.registered.size() == ref.image.size()) {
      cols.push_back(make_column(
          r.eval.registered, r.eval.registered_valid, r.type,
          Str() << "PSNR " << Fixed(r.eval.metrics.psnr_color_db, 2) << " dB  SSIM "
                << Fixed(r.eval.metrics.ssim, 3)
                << (r.eval.similarity.fitted ? "  scale " + Fixed(r.eval.similarity.scale, 4)
                                             : std::string())));
    } else {
      Column c;
      c.title = r.type;
      c.subtitle = "failed";
      c.overview = cv::Mat(panel, CV_8UC3, cv::Scalar::all(200));
      c.detail = cv::Mat(detail_h, detail_w, CV_8UC3, cv::Scalar::all(200));
      cv::putText(c.overview, "failed", {10, panel.height / 2}, cv::FONT_HERSHEY_SIMPLEX, 0.8,
                  cv::Scalar(0, 0, 160), 2, cv::LINE_AA);
      cols.push_back(c);
    }
  }
  WriteImageAtomic(s.figure_path, AssembleFigure(cols));
}

}  // namespace

// Steps: every frames folder built and evaluated -> tables -> figure.
CompareSummary Compare(const CompareOptions& options, const std::string& prep_dir,
                       const std::string& reference_path, const std::string& out_dir) {
  std::string why;
  if (!options.Check(&why)) throw Error("bad compare options: " + why);
  if (!fs::is_directory(prep_dir)) throw Error("prepare output folder not found", prep_dir);
  if (!fs::exists(reference_path)) throw Error("reference not found", reference_path);
  Timer timer;
  fs::create_directories(out_dir);

  CompareSummary s;
  s.sequence = options.sequence_name;
  if (s.sequence.empty()) {
    fs::path p = fs::absolute(prep_dir).lexically_normal();
    if (p.filename().empty()) p = p.parent_path();
    s.sequence = p.filename().string();
    if (s.sequence == "prep" && p.has_parent_path())
      s.sequence = p.parent_path().filename().string();
  }
  std::vector<std::string> folders = options.types;
  if (folders.empty()) folders = ListFramesFolders(prep_dir);
  if (folders.empty())
    throw Error("no frames folders (rgb, events, fused_*) in the prepare output", prep_dir);

  ProgressCounter progress("compare", int64_t(folders.size()));
  for (const auto& folder : folders) {
    ThrowIfCancelled();
    s.rows.push_back(BuildAndEvaluate(options, prep_dir, reference_path, out_dir, folder));
    progress.Step();
  }
  progress.Finish();

  // Tables.
  nlohmann::json j = WriteTables(reference_path, out_dir, &s);

  // Figure: reference + every mosaic in the reference grid at one scale.
  WriteFigure(options, reference_path, &s);
  j["detail"] = {s.detail.x, s.detail.y, s.detail.width, s.detail.height};
  j["figure"] = s.figure_path;
  s.seconds = timer.ElapsedSeconds();
  j["seconds"] = s.seconds;
  WriteTextFileAtomic(s.json_path, j.dump(2) + "\n");
  LogInfo("compare", Str() << s.rows.size() << " types compared in " << Fixed(s.seconds, 1)
                           << " s; table " << s.markdown_path);
  return s;
}

}  // namespace evortho
