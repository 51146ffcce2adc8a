// The layering of docs/architecture.md ("Layers") is what the build uses and
// what the code does: the table equals CMakeLists.txt's EVORTHO_LAYERS_*
// lists, it has no cycle, and no library file includes a folder its layer
// may not see. (The build enforces the same table through per-layer include
// roots; tests/tools/CMakeLists.txt compiles an upward include and expects
// it to fail.)
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "tests/testing/testing.h"

namespace evortho {
namespace {
using testing::ReadTextFile;
using testing::SourceDir;

using LayerTable = std::map<std::string, std::set<std::string>>;  // folder -> may include

// Rows "| `folder/` | `library` | a, b, c |" of the "## Layers" section.
LayerTable LayersFromDocs() {
  const std::string doc = ReadTextFile(SourceDir() + "/docs/architecture.md");
  const size_t start = doc.find("\n## Layers");
  EXPECT_NE(start, std::string::npos) << "docs/architecture.md has no '## Layers' section";
  if (start == std::string::npos) return {};
  const size_t end = doc.find("\n## ", start + 1);
  std::istringstream lines(doc.substr(start, end - start));
  const std::regex row(R"(^\| `(\w+)/` \| `(\w+)` \| ([^|]*)\|)");
  LayerTable table;
  std::string line;
  while (std::getline(lines, line)) {
    std::smatch m;
    if (!std::regex_search(line, m, row)) continue;
    std::set<std::string>& below = table[m[1]];
    std::istringstream deps(m[3].str());
    std::string dep;
    while (std::getline(deps, dep, ',')) {
      dep.erase(0, dep.find_first_not_of(" "));
      dep.erase(dep.find_last_not_of(" ") + 1);
      if (!dep.empty() && dep != "-") below.insert(dep);
    }
  }
  return table;
}

// set(EVORTHO_LAYERS_x x a b ...) -> x: {a, b, ...}
LayerTable LayersFromCmake() {
  const std::string cm = ReadTextFile(SourceDir() + "/CMakeLists.txt");
  const std::regex set(R"(set\(EVORTHO_LAYERS_(\w+) ([^)]*)\))");
  LayerTable table;
  for (std::sregex_iterator it(cm.begin(), cm.end(), set), e; it != e; ++it) {
    const std::string layer = (*it)[1];
    std::istringstream dirs((*it)[2].str());
    std::string dir;
    std::set<std::string>& below = table[layer];
    while (dirs >> dir)
      if (dir != layer) below.insert(dir);
  }
  return table;
}

bool HasCycleFrom(const LayerTable& t, const std::string& node, std::set<std::string>* on_path,
                  std::set<std::string>* done) {
  if (done->count(node)) return false;
  if (!on_path->insert(node).second) return true;
  auto it = t.find(node);
  if (it != t.end())
    for (const auto& dep : it->second)
      if (HasCycleFrom(t, dep, on_path, done)) return true;
  on_path->erase(node);
  done->insert(node);
  return false;
}

TEST(Layers, DocsTableIsTheBuildTableAndHasNoCycle) {
  const LayerTable docs = LayersFromDocs();
  const LayerTable cmake = LayersFromCmake();
  ASSERT_GE(docs.size(), 8u) << "expected core io events sim sfm ortho eval pipeline";
  EXPECT_EQ(docs, cmake)
      << "docs/architecture.md 'Layers' and CMakeLists.txt EVORTHO_LAYERS_* differ";
  std::set<std::string> on_path, done;
  for (const auto& [layer, below] : docs) {
    EXPECT_FALSE(HasCycleFrom(docs, layer, &on_path, &done)) << "cycle through " << layer;
    for (const auto& dep : below) EXPECT_TRUE(docs.count(dep)) << layer << " -> unknown " << dep;
  }
}

TEST(Layers, NoLibraryFileIncludesAFolderItsLayerMayNotSee) {
  const LayerTable table = LayersFromDocs();
  ASSERT_FALSE(table.empty());
  std::set<std::string> folders = {"tools", "tests", "bench"};
  for (const auto& kv : table) folders.insert(kv.first);
  const std::regex include(R"(^\s*#\s*include\s+"(\w+)/)");
  int files = 0, includes = 0;
  for (const auto& [layer, below] : table) {
    const std::filesystem::path dir = SourceDir() + "/" + layer;
    ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      const std::string ext = entry.path().extension().string();
      if (ext != ".h" && ext != ".cc") continue;
      ++files;
      std::ifstream in(entry.path());
      std::string line;
      for (int n = 1; std::getline(in, line); ++n) {
        std::smatch m;
        if (!std::regex_search(line, m, include) || !folders.count(m[1])) continue;
        ++includes;
        const std::string target = m[1];
        EXPECT_TRUE(target == layer || below.count(target))
            << layer << "/" << entry.path().filename().string() << ":" << n << " includes "
            << target << "/, which layer '" << layer << "' may not see";
      }
    }
  }
  EXPECT_GT(files, 100);
  EXPECT_GT(includes, 500);
}

}  // namespace
}  // namespace evortho
