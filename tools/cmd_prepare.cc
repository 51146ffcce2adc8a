// evortho prepare REC -o PREP: recording (bag, M3ED file, sequence) -> frames folders
// (pipeline/prepare.h).
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"
#include "io/output_paths.h"
#include "pipeline/prepare.h"
#include "tools/commands.h"
#include "tools/option_binder.h"
#include "tools/option_checks.h"

namespace evortho::tools {
namespace {

// PREP must not be the recording, lie inside it, or write a folder that
// holds it (a sequence folder has its own rgb/); checked before any work.
template <typename Args>
void CheckPrepareOutput(const Args& a, const PrepareOptions& o) {
  OutputPathOptions po;
  po.input_files = {o.recording.calib_path, o.recording.gnss_path};
  if (std::filesystem::is_directory(a.seq))
    po.input_folders.push_back(a.seq);
  else
    po.input_files.push_back(a.seq);
  po.allow_inside_input_folder = a.force;
  std::vector<std::string> written = {"rgb", "events", "prepare.json"};
  for (const std::string& m : o.fusion_methods) written.push_back("fused_" + m);
  CheckOutputFolder(a.out, "-o", po, written);
  if (!std::filesystem::is_directory(a.out)) return;
  written.push_back(".");
  for (const std::string& sub : written) {
    const std::string p = a.out + "/" + sub;
    if (std::filesystem::is_directory(p))
      for (const std::string& removed : RemoveStaleTemporaries(p))
        LogWarning("prepare", "removed " + removed + ", a temporary file left by a killed run");
  }
}

}  // namespace

Command AddPrepareCommand(CLI::App& parent) {
  // The library's options, bound below (tools/option_binder.h: their
  // defaults are the library's), and what only the CLI has.
  struct Args {
    std::string seq, out;
    std::vector<std::string> topics;  // role=topic
    bool force = false;
    PrepareOptions options;
  };
  auto args = std::make_shared<Args>();
  PrepareOptions& o = args->options;
  Command cmd;
  cmd.app = parent.add_subcommand(
      "prepare", "turn a sensor sequence into frames folders (rgb, events, fused_<method>)");
  OptionBinder bind(cmd.app);
  cmd.app
      ->add_option("REC", args->seq,
                   "recording: ROS 2 bag (.mcap file, or folder with metadata.yaml + splits), "
                   "M3ED-layout .h5, "
                   "or sensor-sequence folder (events.h5|events.raw, rgb/, imu.csv, gnss.csv, "
                   "range.csv, calib.yaml)")
      ->required();
  cmd.app->add_option(
      "--calib", o.recording.calib_path,
      "Kalibr camchain: cam0 = event camera, cam1 = RGB with T_cn_cnm1 (required for bags; "
      "overrides the calibration inside an M3ED file)");
  cmd.app->add_option("--gnss", o.recording.gnss_path,
                      "GNSS track CSV (t,lat,lon,alt[,h_acc,v_acc]) for recordings without GNSS");
  cmd.app->add_option(
      "--topic", args->topics,
      "bag topic per role, ROLE=TOPIC (roles: events, rgb, imu, gnss, range, trigger); "
      "default: the reference rig's topics, else the single topic of the right type");
  cmd.app
      ->add_option("--bayer", o.recording.bayer,
                   "single-channel RGB frames: auto (detect the mosaic and its pattern), none, RG, "
                   "BG, GR, GB")
      ->capture_default_str();
  cmd.app->add_flag(
      "--no-sync{false}", o.recording.sync,
      "bags: trust the message stamps instead of aligning clocks from the trigger pulses");
  cmd.app
      ->add_option(
          "-o,--output", args->out,
          "output folder PREP (rgb/, events/, fused_<method>/, prepare.json; earlier files of "
          "these names are replaced)")
      ->required();
  cmd.app->add_flag("--force", args->force, "write PREP inside the recording's folder");
  cmd.app->add_flag(
      "--strict", o.strict,
      "invalid events (outside the sensor, polarity not 0/1) are an error, not a warning");
  cmd.app
      ->add_option(
          "--method", o.reconstruction.method,
          "event reconstruction: hpf, hpf2 (two-sided hpf, independent of the direction "
          "of motion), count, cf, learned (the network shipped with evortho, trained on the "
          "simulator) or onnx:MODEL.onnx")
      ->capture_default_str();
  bind.Scaled("--window", &o.reconstruction.window_s, 1e-3, "event window per frame (ms)")
      ->check(FiniteRange(0, 1000, "ms", true));
  bind.Scaled("--history", &o.reconstruction.history_s, 1e-3,
              "extra span before the window for hpf/cf/learned/onnx (ms)")
      ->check(FiniteRange(0, 10000, "ms"));
  cmd.app
      ->add_option("--contrast", o.reconstruction.contrast_threshold,
                   "contrast threshold C (log units per event)")
      ->check(FiniteRange(0, 10, "", true))
      ->capture_default_str();
  cmd.app->add_option("--cutoff-hz", o.reconstruction.cutoff_hz, "hpf/cf cutoff frequency (Hz)")
      ->check(FiniteRange(0, 1000, "Hz"))
      ->capture_default_str();
  cmd.app
      ->add_option("--cutoff-events", o.reconstruction.cutoff_events,
                   "count filter time constant (events)")
      ->check(FiniteRange(0, 1e6, "", true))
      ->capture_default_str();
  cmd.app
      ->add_option("--voxel-bins", o.reconstruction.voxel_bins, "onnx: time bins of the voxel grid")
      ->check(FiniteRange(1, 64))
      ->capture_default_str();
  cmd.app
      ->add_option("--onnx-state-channels", o.reconstruction.onnx_state_channels,
                   "channels of the recurrent state of an onnx model (0 = none)")
      ->check(FiniteRange(0, 4096))
      ->capture_default_str();
  cmd.app
      ->add_option("--max-rate", o.rotation.max_rate_rad_s, "rotation filter: max |omega| (rad/s)")
      ->check(FiniteRange(0, 100, "rad/s", true))
      ->capture_default_str();
  cmd.app->add_option("--rate-guard", o.rotation.guard_s, "rotation filter: guard margin (s)")
      ->check(FiniteRange(0, 10, "s"))
      ->capture_default_str();
  cmd.app
      ->add_option(
          "--rotation-window", o.rotation.averaging_window_s,
          "rotation filter: |omega| is the norm of the rate vector averaged over this window (s; "
          "0 = single samples): vibration averages out, turns do not")
      ->check(FiniteRange(0, 10, "s"))
      ->capture_default_str();
  cmd.app
      ->add_option("--gyro-smoothing", o.gyro_smoothing_s,
                   "rotation compensation: average the gyro rates over this window first (s)")
      ->check(FiniteRange(0, 10, "s"))
      ->capture_default_str();
  cmd.app
      ->add_option("--min-agl", o.altitude.min_agl_m,
                   "altitude filter: min height above ground (m)")
      ->check(FiniteRange(0, 10000, "m"))
      ->capture_default_str();
  cmd.app
      ->add_option("--range-latency", o.altitude.range_latency_s,
                   "range finder latency tolerance (s)")
      ->check(FiniteRange(0, 10, "s"))
      ->capture_default_str();
  cmd.app
      ->add_option("--spacing", o.downsample.spacing_m,
                   "one frame every this many metres of GNSS track")
      ->check(FiniteRange(0, 10000, "m"))
      ->capture_default_str();
  bind.CommaList("--fusion", &o.fusion_methods, "none",
                 "comma-separated fusion methods (brovey,esri,mean,gsa,glp,quality; 'none')");
  cmd.app->add_option("--max-frames", o.max_frames, "keep at most N frames (0 = all)")
      ->check(FiniteRange(0, 1e9))
      ->capture_default_str();
  cmd.app->add_flag("--no-rotation-filter", o.skip_rotation_filter, "keep frames during turns");
  cmd.app->add_flag("--no-rotation-compensation{false}", o.rotation_compensation,
                    "do not move events to the frame-time camera orientation with the gyro");
  cmd.app->add_flag("--no-speed-normalised-time{false}", o.speed_normalised_time,
                    "run hpf/hpf2 on seconds, not on time scaled by the ground speed");
  cmd.app->add_flag("--no-altitude-filter", o.skip_altitude_filter, "keep low frames");
  cmd.app->add_flag("--no-downsampling", o.skip_downsampling,
                    "keep every frame that passes the filters");
  cmd.run = [args]() {
    PrepareOptions opts = args->options;
    for (const std::string& t : args->topics) {
      const size_t eq = t.find('=');
      if (eq == std::string::npos) throw Error("--topic wants ROLE=TOPIC, got '" + t + "'");
      opts.recording.topics[t.substr(0, eq)] = t.substr(eq + 1);
    }
    std::string error;
    if (!opts.Check(&error)) throw Error(error);
    CheckPrepareOutput(*args, opts);
    const PrepareSummary s = Prepare(opts, args->seq, args->out);
    std::printf("%s\n", s.BriefReport().c_str());
    for (const std::string& f : s.folders) std::printf("  %s\n", f.c_str());
    return 0;
  };
  return cmd;
}

}  // namespace evortho::tools
