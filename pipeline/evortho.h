// evortho public API: one header for library users.
//
//   #include <evortho/evortho.h>
//   evortho::BuildOptions options;                // defaults: SfM, 1 cm/px
//   evortho::BuildSummary s = evortho::BuildMosaic(options, "frames/", "mosaic.tif");
//
// Errors are thrown as evortho::Error (message + file + field). Progress,
// logs and cancellation go through evortho::ProgressSink: the process-wide
// one (SetSink), or per call through an evortho::CallContext given as the
// first argument (own sink, cancel flag and thread count; two builds on two
// threads then keep their logs and cancellation apart):
//
//   evortho::CallContext context;
//   context.sink = my_sink;  context.cancel = my_flag;  context.num_threads = 4;
//   evortho::BuildMosaic(context, options, "frames/", "mosaic.tif");
//
// Other functions run under a context with evortho::ScopedCallContext. No
// Ceres, FLANN, HDF5 or GDAL types appear in these headers.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/attitude.h"
#include "core/call_context.h"
#include "core/camera.h"
#include "core/error.h"
#include "core/geodesy.h"
#include "core/logging.h"
#include "core/scene.h"
#include "eval/evaluation.h"
#include "pipeline/build.h"
#include "pipeline/prepare.h"

namespace evortho {

// Version of the library ("0.1.0").
const char* Version();

// One in-memory frame with its position (library use without a folder).
struct Frame {
  cv::Mat image;                     // 8/16-bit, gray or BGR
  std::string name;                  // used in logs and reports
  double t_s = 0;                    // time on the GNSS clock (orders the frames)
  Geodetic gnss;                     // WGS84 degrees, metres
  std::optional<Attitude> attitude;  // yaw/pitch/roll (docs/formats.md)
  double h_acc_m = std::numeric_limits<double>::quiet_NaN();  // 1-sigma
  double v_acc_m = std::numeric_limits<double>::quiet_NaN();
};

// Builds a mosaic from frames in memory taken by one camera. Throws
// evortho::Error for an invalid camera, an empty list, mismatching image
// sizes or invalid positions.
BuildSummary BuildMosaicFromFrames(const BuildOptions& options, const Camera& camera,
                                   const std::vector<Frame>& frames,
                                   const std::string& output_path);

// The entry points under a per-call context (core/call_context.h): the call
// logs to context.sink (null: the calling thread's sink), is cancelled by
// context.cancel or the sink, and runs context.num_threads OpenMP threads.
BuildSummary BuildMosaic(const CallContext& context, const BuildOptions& options,
                         const std::string& frames_dir, const std::string& output_path);
BuildSummary BuildMosaicFromScene(const CallContext& context, const BuildOptions& options,
                                  Scene scene, const std::string& output_path,
                                  Scene* final_scene = nullptr);
BuildSummary BuildMosaicFromFrames(const CallContext& context, const BuildOptions& options,
                                   const Camera& camera, const std::vector<Frame>& frames,
                                   const std::string& output_path);
PrepareSummary Prepare(const CallContext& context, const PrepareOptions& options,
                       Recording& recording, const std::string& out_dir);
PrepareSummary Prepare(const CallContext& context, const PrepareOptions& options,
                       const std::string& recording_path, const std::string& out_dir);

}  // namespace evortho
