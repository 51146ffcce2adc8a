// evortho compare PREP --reference REF -o OUT: build every frames folder of a
// prepare output with the same settings, evaluate each, write the seeds'
// table (Markdown, CSV, JSON) and one comparison figure.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>

#include "core/error.h"
#include "io/output_paths.h"
#include "pipeline/compare.h"
#include "tools/commands.h"
#include "tools/compare_cli.h"
#include "tools/option_checks.h"

namespace evortho::tools {
namespace {

struct CompareArgs {
  std::string prep;
  std::string reference;
  std::string out;
  std::string detail;
  std::vector<std::string> types;
  std::string mode = "sfm";
  double resolution_m = 0.0;  // 0 = auto (median GSD)
  std::string sequence;
  bool auto_registration = false;
};

cv::Rect ParseDetail(const std::string& text) {
  std::stringstream ss(text);
  std::vector<int> v;
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const long x = std::strtol(item.c_str(), &end, 10);
    if (end == item.c_str() || *end)
      throw Error("expected x,y,w,h integers, got '" + text + "'", "", "--detail");
    v.push_back(int(x));
  }
  if (v.size() != 4 || v[2] <= 0 || v[3] <= 0)
    throw Error("expected x,y,w,h with w, h > 0, got '" + text + "'", "", "--detail");
  return {v[0], v[1], v[2], v[3]};
}

}  // namespace

CompareOptions MakeCompareOptions(const std::string& mode, double resolution_m) {
  CompareOptions o;
  o.build.mode = mode == "direct" ? BuildMode::kDirect : BuildMode::kSfm;
  o.build.ortho.resolution_m = resolution_m;
  return o;
}

void PrintCompareSummary(const CompareSummary& s) {
  std::cout << "\n"
            << s.table_markdown << "\n"
            << "table:   " << s.markdown_path << " (also " << s.csv_path << ", " << s.json_path
            << ")\nfigure:  " << s.figure_path << "\nmosaics:";
  for (const auto& r : s.rows)
    if (r.built) std::cout << " " << r.mosaic_path;
  std::cout << "\n";
}

Command AddCompareCommand(CLI::App& parent) {
  auto a = std::make_shared<CompareArgs>();
  Command cmd;
  cmd.app = parent.add_subcommand(
      "compare",
      "build and evaluate every frames folder of a prepare output (RGB vs events vs fusion)");
  auto* app = cmd.app;
  app->add_option("prep", a->prep, "output folder of evortho prepare")
      ->required()
      ->check(CLI::ExistingDirectory);
  app->add_option("--reference,-r", a->reference, "reference orthophoto (e.g. SEQ/truth/world.tif)")
      ->required()
      ->check(CLI::ExistingFile);
  app->add_option("-o,--output", a->out, "output folder")->required();
  app->add_option("--detail", a->detail,
                  "detail crop x,y,w,h in reference pixels (default: most textured area)");
  app->add_option("--types", a->types, "frames folders to compare (default: all)")->delimiter(',');
  app->add_option("--mode", a->mode, "build mode for every type: sfm or direct")
      ->check(CLI::IsMember({"sfm", "direct"}));
  app->add_option("--resolution", a->resolution_m, "mosaic resolution in m/px (0 = median GSD)")
      ->check(FiniteRange(0, 1000, "m"));
  app->add_option("--sequence", a->sequence, "name for the Sequence column");
  app->add_flag("--auto", a->auto_registration,
                "register with SIFT + RANSAC instead of the georeferencing");
  cmd.run = [a]() {
    CompareOptions o = MakeCompareOptions(a->mode, a->resolution_m);
    o.types = a->types;
    o.sequence_name = a->sequence;
    if (!a->detail.empty()) o.detail = ParseDetail(a->detail);
    if (a->auto_registration) {
      o.eval.method_given = true;
      o.eval.registration.method = RegistrationMethod::kAuto;
    }
    OutputPathOptions po;
    po.input_folders = {a->prep};
    po.input_files = {a->reference};
    CheckOutputFolder(a->out, "-o", po);
    const CompareSummary s = Compare(o, a->prep, a->reference, a->out);
    PrintCompareSummary(s);
    return 0;
  };
  return cmd;
}

}  // namespace evortho::tools
