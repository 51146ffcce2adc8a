// `evortho simulate`: writes a synchronised event + RGB + IMU + GNSS flight
// with its ground truth (sim/simulator.h, docs/simulator.md).
#include <cstdio>
#include <memory>

#include "core/error.h"
#include "io/output_paths.h"
#include "sim/simulator.h"
#include "tools/commands.h"
#include "tools/option_checks.h"

namespace evortho::tools {
namespace {

struct SimulateArgs {
  std::string preset = "small";
  std::string out;
  std::string light = "day";
  std::string world = "procedural";
  std::string gnss_noise = "rtk";
  uint64_t seed = 1;
  double altitude_m = 0, speed_mps = 0, bias = 50, heading_deg = 0, line_length_m = 0;
  double lat_deg = 0, lon_deg = 0, rgb_rate_hz = 0, event_window_s = 0, overlap = 0;
  int buildings = 0, cars = 0, lines = 0, event_window_every = 0;
  int event_width = 0, event_height = 0, rgb_width = 0, rgb_height = 0;
  bool no_truth_frames = false;
  bool raw = false;
};

}  // namespace

Command AddSimulateCommand(CLI::App& parent) {
  auto args = std::make_shared<SimulateArgs>();
  Command cmd;
  CLI::App* app = parent.add_subcommand(
      "simulate", "simulate a synchronised event + RGB flight with ground truth");
  cmd.app = app;
  app->add_option("-o,--output", args->out, "output sequence folder")->required();
  app->add_option("--preset", args->preset, "tiny, small or survey (explicit options win)")
      ->check(CLI::IsMember({"tiny", "small", "survey"}));
  app->add_option("--light", args->light, "day, hdr, dusk or night")
      ->check(CLI::IsMember({"day", "hdr", "dusk", "night"}));
  app->add_option("--world", args->world,
                  "procedural, checkerboard or a GDAL raster with a projected CRS");
  app->add_option("--seed", args->seed, "random seed");
  auto* o_alt = app->add_option("--altitude", args->altitude_m, "flight height above ground, m")
                    ->check(FiniteRange(0, 10000, "m", true));
  auto* o_speed = app->add_option("--speed", args->speed_mps, "ground speed on the lines, m/s")
                      ->check(FiniteRange(0, 100, "m/s", true));
  auto* o_heading = app->add_option("--heading", args->heading_deg, "first line heading, deg")
                        ->check(FiniteRange(-360, 360, "deg"));
  auto* o_len = app->add_option("--line-length", args->line_length_m, "survey line length, m")
                    ->check(FiniteRange(0, 100000, "m", true));
  auto* o_lines = app->add_option("--lines", args->lines, "number of survey lines")
                      ->check(FiniteRange(1, 1000));
  auto* o_overlap = app->add_option("--side-overlap", args->overlap, "side overlap 0..0.95")
                        ->check(FiniteRange(0, 0.95));
  auto* o_bias = app->add_option("--bias", args->bias, "event bias 0..100 (C = 0.15 + 0.0025 bias)")
                     ->check(FiniteRange(0, 100));
  auto* o_bld = app->add_option("--buildings", args->buildings, "procedural buildings with heights")
                    ->check(FiniteRange(0, 100000));
  auto* o_cars = app->add_option("--cars", args->cars,
                                 "moving cars on the roads, 5-15 m/s (default 0: none; not in "
                                 "truth/world.tif)")
                     ->check(FiniteRange(0, 100000));
  auto* o_gnss = app->add_option("--gnss-noise", args->gnss_noise, "rtk, consumer or sigma in m");
  auto* o_lat = app->add_option("--lat", args->lat_deg, "site latitude, deg")
                    ->check(FiniteRange(-80, 84, "deg"));
  auto* o_lon = app->add_option("--lon", args->lon_deg, "site longitude, deg")
                    ->check(FiniteRange(-180, 180, "deg"));
  auto* o_rate = app->add_option("--rgb-rate", args->rgb_rate_hz, "RGB frame rate, Hz")
                     ->check(FiniteRange(0, 1000, "Hz", true));
  auto* o_win = app->add_option("--event-window", args->event_window_s,
                                "events only in windows of this length (s) around frames; 0 = all")
                    ->check(FiniteRange(0, 10, "s"));
  auto* o_every = app->add_option("--event-window-every", args->event_window_every,
                                  "window around every N-th RGB frame")
                      ->check(FiniteRange(1, 1000000));
  auto* o_ew = app->add_option("--event-width", args->event_width, "event sensor width, px")
                   ->check(FiniteRange(16, 8192, "px"));
  auto* o_eh = app->add_option("--event-height", args->event_height, "event sensor height, px")
                   ->check(FiniteRange(16, 8192, "px"));
  auto* o_rw = app->add_option("--rgb-width", args->rgb_width, "RGB sensor width, px")
                   ->check(FiniteRange(16, 16384, "px"));
  auto* o_rh = app->add_option("--rgb-height", args->rgb_height, "RGB sensor height, px")
                   ->check(FiniteRange(16, 16384, "px"));
  app->add_flag("--no-truth-frames", args->no_truth_frames, "skip truth/cam0 images");
  app->add_flag("--raw", args->raw, "also write events.raw (EVT 3.0 with triggers)");

  cmd.run = [=]() {
    SimulatorOptions o;
    ApplySimulatorPreset(args->preset, &o);
    o.seed = args->seed;
    o.light = args->light;
    o.world = args->world;
    if (o_alt->count()) o.flight.altitude_m = args->altitude_m;
    if (o_speed->count()) o.flight.speed_mps = args->speed_mps;
    if (o_heading->count()) o.flight.heading_deg = args->heading_deg;
    if (o_len->count()) o.flight.line_length_m = args->line_length_m;
    if (o_lines->count()) o.flight.num_lines = args->lines;
    if (o_overlap->count()) o.flight.side_overlap = args->overlap;
    if (o_bias->count()) o.bias = args->bias;
    if (o_bld->count()) o.buildings = args->buildings;
    if (o_cars->count()) o.cars = args->cars;
    if (o_gnss->count()) o.gnss_noise = args->gnss_noise;
    if (o_lat->count()) o.lat_deg = args->lat_deg;
    if (o_lon->count()) o.lon_deg = args->lon_deg;
    if (o_rate->count()) o.rgb_rate_hz = args->rgb_rate_hz;
    if (o_win->count()) o.event_window_s = args->event_window_s;
    if (o_every->count()) o.event_window_every = args->event_window_every;
    if (o_ew->count()) o.event_width = args->event_width;
    if (o_eh->count()) o.event_height = args->event_height;
    if (o_rw->count()) o.rgb_width = args->rgb_width;
    if (o_rh->count()) o.rgb_height = args->rgb_height;
    if (args->no_truth_frames) o.truth_frames = false;
    if (args->raw) o.write_raw = true;
    std::string error;
    if (!o.Check(&error)) throw Error("invalid options: " + error, "", "simulate");
    CheckOutputFolder(args->out, "-o", {});
    const SimulateSummary s = Simulate(o, args->out);
    std::printf("%s: %s\n", args->out.c_str(), s.BriefReport().c_str());
    return 0;
  };
  return cmd;
}

}  // namespace evortho::tools
