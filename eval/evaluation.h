// Evaluation of an orthomosaic against a reference raster: registration
// (eval/registration.h), the seeds' metrics (eval/metrics.h), coverage and
// the geometric error as local shifts measured by phase correlation
// (Kuglin & Hines 1975; Hanning window, Gaussian-weighted cross-power
// spectrum, log-parabola sub-pixel peak) on a grid of textured patches. A mosaic that cannot be
// registered is a result (status "registration_failed" with the reason), not an exception.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "eval/metrics.h"
#include "eval/registration.h"

namespace evortho {

struct LocalShiftOptions {
  // Side of the square patches compared (reference px; power of two is fastest).
  int patch_px = 64;
  // Distance between patch origins (reference px).
  int step_px = 64;
  // Patches whose reference gray standard deviation is below this are
  // untextured and skipped (8-bit gray levels).
  double min_texture_std = 6.0;
  // Phase-correlation peaks below this response (1 = perfect match) are
  // unreliable and skipped.
  double min_response = 0.1;
  // Standard deviation of the Gaussian weight on the cross-power spectrum
  // (cycles/px); suppresses noise-dominated high frequencies.
  double spectral_sigma = 0.15;
  // At most this many patches are measured (the most textured ones).
  int max_patches = 400;

  bool Check(std::string* error) const;
};

// One measured patch: its centre in the reference grid (px, continuous
// coordinates with (0, 0) the top-left corner of the top-left pixel, as in a
// GDAL geotransform) and the displacement of the mosaic content there (px).
struct PatchShift {
  cv::Point2d centre_px;
  cv::Point2d shift_px;
};

struct LocalShiftStats {
  int patches_candidate = 0;  // patches fully valid in both images
  int patches_textured = 0;   // of which textured enough
  int patches_used = 0;       // of which with a reliable correlation peak
  // Magnitude of the shift of the mosaic relative to the reference (ref px).
  double median_px = 0;
  double p90_px = 0;
  // Mean shift vector (ref px, +x right, +y down).
  double mean_dx_px = 0;
  double mean_dy_px = 0;
  // The same in metres through the reference georeferencing (if any):
  // mean vector as east/north.
  bool metric = false;
  double median_m = 0;
  double p90_m = 0;
  double mean_east_m = 0;
  double mean_north_m = 0;
  // Every used patch (for the similarity fit).
  std::vector<PatchShift> samples;
};

struct SimilarityFitOptions {
  // Samples whose residual exceeds max(this x 1.4826 x the median residual,
  // min_reject_px) are rejected and the fit repeated (robust sigmas).
  double reject_sigmas = 3.0;
  // Floor of the rejection threshold (reference px).
  double min_reject_px = 0.5;
  // Rejection rounds.
  int rounds = 3;
  // Decimation factors measured first, coarse to fine, each level on the
  // mosaic warped by the similarity so far, then full resolution: local
  // shifts only see a quarter patch (16 px), a scale error of 10 % is tens
  // of pixels at the edges. A level with fewer than min_level_points usable
  // patches is skipped (coarse levels use patches overlapping by half).
  // Empty = full resolution only.
  std::vector<int> coarse_factors = {16, 4};
  int min_level_points = 6;

  bool Check(std::string* error) const;
};

// The 2-D similarity that maps the reference onto the mosaic, fitted by
// least squares (Umeyama 1991) to the local-shift samples:
//   p_mosaic = c + t + scale * R(rotation) * (p_ref - c),
// p in map coordinates (east, north; m) when the reference has a projected
// CRS, else in reference pixels with +y up; c = the centroid of the samples
// used. A mosaic at the right scale has scale 1 (0 ppm); one 11.5 % too
// small has scale 0.885. Nothing is fitted before it: these are absolute.
struct GlobalSimilarity {
  bool fitted = false;  // >= 3 samples not all on one line
  bool metric = false;  // map metres (else reference px, +y up)
  int points_used = 0;
  int points_rejected = 0;
  double scale = 1;
  double scale_ppm = 0;     // (scale - 1) * 1e6
  double rotation_deg = 0;  // counter-clockwise (east towards north)
  // Displacement of the mosaic at the centroid c (m east/north; px when not
  // metric, +x right, +y up).
  double translation_east_m = 0, translation_north_m = 0;
  double centroid_east_m = 0, centroid_north_m = 0;
  // Residual distances of the samples used after the fit (m; px when not metric).
  double residual_rms_m = 0, residual_median_m = 0;
  // The same in reference pixels.
  double residual_rms_px = 0, residual_median_px = 0;
  // Median shift magnitude before any fit (m; px when not metric): the
  // median over the full-resolution patches of their whole displacement
  // (coarse warp + measured shift). Without coarse levels it is the local
  // shift field's median; with them it also sees the displacements beyond a
  // quarter patch that the plain shift field discards or aliases.
  double absolute_median_shift_m = 0;
  // The fitted map: p_mosaic = A p_ref + b as [a11 a12 b1; a21 a22 b2].
  std::array<double, 6> mosaic_from_reference{1, 0, 0, 0, 1, 0};
  std::vector<int> levels;  // decimation factors used (last: 1)
};

// Local shifts split by the reference DSM: a DSM gain shows on roofs (relief
// displacement r * h / H under the plane model), which are few among the
// most textured patches of a mostly flat site.
struct HeightShiftStats {
  bool measured = false;
  double ground_m = 0;        // median height of the reference DSM over the valid area (m)
  double threshold_m = 0;     // a patch is elevated when its median height exceeds ground + this
  int patches_no_height = 0;  // textured patches without DSM data
  LocalShiftStats elevated;   // patches on elevated ground (roofs)
  LocalShiftStats rest;       // all other textured patches
};

struct EvalOptions {
  RegistrationOptions registration;
  // Use the registration method given (false = choose: geo when both are
  // georeferenced, same-grid for equal-size plain images, else auto).
  bool method_given = false;
  SsimOptions ssim;
  LocalShiftOptions shifts;
  SimilarityFitOptions similarity;
  // Write "reference | registered | difference" here (PNG); empty = none.
  std::string diff_path;
  // Longest side of each panel of the diff figure (px).
  int diff_panel_max_px = 1000;
  // Keep the registered mosaic (reference grid) in the summary, for figures.
  bool keep_registered = false;
  // Reference DSM (any CRS; empty = none): local shifts are also reported
  // separately for patches on elevated ground and the rest. Needs a
  // georeferenced reference.
  std::string dsm_ref_path;
  // Height above the DSM's median (m) from which a patch counts as elevated.
  double elevated_threshold_m = 1.0;

  bool Check(std::string* error) const;
};

struct EvalSummary {
  std::string status;  // "ok" or "registration_failed"
  std::string reason;  // why it failed
  std::string mosaic_path;
  std::string reference_path;
  RegistrationMethod method = RegistrationMethod::kGeo;
  Registration registration;  // maps cleared after use
  ImageMetrics metrics;
  LocalShiftStats shifts;
  GlobalSimilarity similarity;        // reference -> mosaic, from shifts.samples
  HeightShiftStats shifts_by_height;  // with dsm_ref_path
  double reference_gsd_m = 0;         // 0: reference not georeferenced
  int mosaic_decimation = 1;          // mosaic averaged this much before warping
  // How the samples were put on the metrics' 8-bit scale ("8-bit" or the
  // 16-bit mapping, docs/evaluation.md "Bit depth"); empty for in-memory
  // rasters.
  std::string value_scale;
  // With keep_registered: the mosaic in the reference grid and its validity,
  // and the reference as compared (same channels).
  cv::Mat registered, registered_valid, reference, reference_valid;
  double seconds = 0;

  bool ok() const { return status == "ok"; }
};

// Measures local shifts between the reference and the registered mosaic,
// both in the reference grid (8-bit, same channels) with validity masks.
// `reference_gt` (may be null) converts to metres.
LocalShiftStats MeasureLocalShifts(const LocalShiftOptions& options, const cv::Mat& reference,
                                   const cv::Mat& reference_valid, const cv::Mat& registered,
                                   const cv::Mat& registered_valid,
                                   const GeoTransform* reference_gt);

// Fits the reference -> mosaic similarity to `shifts.samples` (robustly,
// see SimilarityFitOptions); `reference_gt` (metric, may be null) gives map
// coordinates. Not fitted (fitted = false) with < 3 usable samples.
GlobalSimilarity FitGlobalSimilarity(const SimilarityFitOptions& options,
                                     const LocalShiftStats& shifts,
                                     const GeoTransform* reference_gt);

// Measures the reference -> mosaic similarity coarse to fine
// (options.coarse_factors, then full resolution): each level measures local
// shifts between the reference and the mosaic warped by the similarity so
// far, fits the remaining similarity and composes it. Inputs as for
// MeasureLocalShifts; `full_resolution` are the shifts measured there
// (gives absolute_median_shift_m).
GlobalSimilarity MeasureGlobalSimilarity(const SimilarityFitOptions& options,
                                         const LocalShiftOptions& shift_options,
                                         const cv::Mat& reference, const cv::Mat& reference_valid,
                                         const cv::Mat& registered, const cv::Mat& registered_valid,
                                         const GeoTransform* reference_gt,
                                         const LocalShiftStats& full_resolution);

// The same measurement split by `heights` (CV_64F on the reference grid, NaN =
// no data): textured patches whose median height exceeds the median of all
// valid heights by more than `threshold_m` are "elevated", the others "rest";
// each class is measured on its own most textured options.max_patches.
// The overall LocalShiftStats of MeasureLocalShifts are not changed by this.
HeightShiftStats MeasureLocalShiftsByHeight(const LocalShiftOptions& options,
                                            const cv::Mat& reference,
                                            const cv::Mat& reference_valid,
                                            const cv::Mat& registered,
                                            const cv::Mat& registered_valid, const cv::Mat& heights,
                                            double threshold_m, const GeoTransform* reference_gt);

// Evaluates in-memory rasters (the mosaic already read at the resolution
// wanted). `mosaic_info`/`reference_info` are needed only for map-unit points.
EvalSummary Evaluate(const EvalOptions& options, const EvalRaster& mosaic,
                     const EvalRaster& reference, const RasterInfo* mosaic_info = nullptr,
                     const RasterInfo* reference_info = nullptr);

// Reads both files (for geo registration only the part of the mosaic over
// the reference, area-averaged to about the reference pixel size) and
// evaluates. Unreadable files throw evortho::Error.
EvalSummary EvaluateFiles(const EvalOptions& options, const std::string& mosaic_path,
                          const std::string& reference_path);

// Machine-readable summary (NaN/inf become null).
nlohmann::json EvalSummaryToJson(const EvalSummary& summary);
// Human-readable table.
std::string EvalSummaryText(const EvalSummary& summary);

// The most textured square of side `size_px` in an 8-bit image (gray
// gradient energy over valid pixels, coarse search), e.g. for detail crops.
cv::Rect MostTexturedRegion(const cv::Mat& image, const cv::Mat& valid, int size_px);

}  // namespace evortho
