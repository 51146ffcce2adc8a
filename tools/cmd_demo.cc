// evortho demo [-o DIR]: README command 1. Simulates a small flight in day
// and night light, prepares RGB / event / fused frames, builds and compares
// them against the true orthophoto, and prints both tables.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include "core/error.h"
#include "core/logging.h"
#include "io/output_paths.h"
#include "pipeline/compare.h"
#include "pipeline/prepare.h"
#include "sim/simulator.h"
#include "tools/commands.h"
#include "tools/compare_cli.h"

namespace evortho::tools {
namespace {

namespace fs = std::filesystem;

struct DemoArgs {
  std::string out = "evortho_demo";
  std::string preset = "small";
  std::vector<std::string> lights = {"day", "night"};
  std::vector<std::string> fusion;  // empty = prepare's defaults
  std::string mode = "direct";
  uint64_t seed = 1;
};

int RunDemo(const DemoArgs& a) {
  Timer timer;
  CheckOutputFolder(a.out, "-o", {});
  fs::create_directories(a.out);
  std::vector<CompareSummary> results;
  int step = 0;
  const int steps = int(a.lights.size()) * 3;
  for (const auto& light : a.lights) {
    const fs::path base = fs::path(a.out) / light;
    const std::string seq = (base / "seq").string();
    const std::string prep = (base / "prep").string();
    const std::string cmp = (base / "compare").string();

    LogInfo("demo", Str() << "[" << ++step << "/" << steps << "] simulating the '" << a.preset
                          << "' flight in " << light << " light -> " << seq);
    SimulatorOptions so;
    ApplySimulatorPreset(a.preset, &so);
    so.light = light;
    so.seed = a.seed;
    const SimulateSummary sim = Simulate(so, seq);
    LogInfo("demo", sim.BriefReport());

    LogInfo("demo", Str() << "[" << ++step << "/" << steps << "] preparing frames -> " << prep);
    PrepareOptions po;
    if (!a.fusion.empty()) po.fusion_methods = a.fusion;
    const PrepareSummary ps = Prepare(po, seq, prep);
    LogInfo("demo", ps.BriefReport());

    LogInfo("demo",
            Str() << "[" << ++step << "/" << steps << "] building and comparing -> " << cmp);
    CompareOptions co = MakeCompareOptions(a.mode, 0.0);
    co.sequence_name = light == "day" ? "Day" : light == "night" ? "Night" : light;
    results.push_back(Compare(co, prep, (fs::path(seq) / "truth" / "world.tif").string(), cmp));
  }
  for (const auto& s : results) PrintCompareSummary(s);
  std::printf("\ndemo finished in %.1f s; everything is under %s\n", timer.ElapsedSeconds(),
              a.out.c_str());
  return 0;
}

}  // namespace

Command AddDemoCommand(CLI::App& parent) {
  auto a = std::make_shared<DemoArgs>();
  Command cmd;
  cmd.app = parent.add_subcommand(
      "demo", "simulate day and night flights, prepare, build and compare RGB vs events vs fusion");
  auto* app = cmd.app;
  app->add_option("-o,--output", a->out, "output folder")->capture_default_str();
  app->add_option("--preset", a->preset, "simulator preset: tiny, small or survey")
      ->check(CLI::IsMember({"tiny", "small", "survey"}))
      ->capture_default_str();
  app->add_option("--lights", a->lights, "light conditions (day, hdr, dusk, night)")
      ->delimiter(',')
      ->check(CLI::IsMember({"day", "hdr", "dusk", "night"}));
  app->add_option("--fusion", a->fusion, "fusion methods to prepare (default: prepare's list)")
      ->delimiter(',');
  app->add_option("--mode", a->mode, "build mode: direct (GNSS + attitude) or sfm")
      ->check(CLI::IsMember({"sfm", "direct"}))
      ->capture_default_str();
  app->add_option("--seed", a->seed, "simulation seed")->capture_default_str();
  cmd.run = [a]() { return RunDemo(*a); };
  return cmd;
}

}  // namespace evortho::tools
