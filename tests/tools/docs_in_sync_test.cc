// Documentation kept in sync with the code: docs/cli.md is the CLI's --help
// output, and docs/api.md contains the consumer example verbatim.
#include <gtest/gtest.h>

#include <algorithm>
#include <regex>
#include <sstream>
#include <vector>

#include "tests/testing/testing.h"

namespace evortho {
namespace {
using testing::CliPath;
using testing::ReadTextFile;
using testing::RunCommand;
using testing::SourceDir;

TEST(DocsInSync, CliReferenceMatchesHelp) {
  const std::string doc = ReadTextFile(SourceDir() + "/docs/cli.md");
  ASSERT_FALSE(doc.empty()) << "docs/cli.md missing: run scripts/gen_cli_docs.sh";
  // Every subcommand the top-level --help lists, so a new one cannot be missed.
  std::string top;
  ASSERT_EQ(RunCommand(CliPath() + " --help", &top), 0);
  std::vector<std::string> commands = {""};
  const size_t list = top.find("Subcommands:");
  ASSERT_NE(list, std::string::npos) << top;
  std::istringstream rows(top.substr(list));
  std::string row;
  std::getline(rows, row);
  const std::regex name(R"(^  ([a-z][a-z-]*) )");
  while (std::getline(rows, row)) {
    std::smatch m;
    if (std::regex_search(row, m, name)) commands.push_back(m[1]);
  }
  EXPECT_GE(commands.size(), 10u) << top;
  EXPECT_NE(std::find(commands.begin(), commands.end(), "eval-poses"), commands.end());
  for (const std::string& cmd : commands) {
    std::string help;
    ASSERT_EQ(RunCommand(CliPath() + " " + cmd + " --help", &help), 0) << cmd;
    EXPECT_NE(doc.find(help), std::string::npos)
        << "docs/cli.md is stale for '" << cmd << "': run scripts/gen_cli_docs.sh";
  }
}

// Every FLOAT/INT option states its range in --help (and so checks it:
// tools/option_checks.h); seeds (UINT) take any value.
TEST(DocsInSync, EveryNumericOptionStatesItsRange) {
  const std::string doc = ReadTextFile(SourceDir() + "/docs/cli.md");
  const std::regex numeric(R"(^\s+(-\w,)?--[\w-]+ (FLOAT|INT)\b)");
  std::istringstream lines(doc);
  std::string line;
  int numeric_options = 0;
  while (std::getline(lines, line)) {
    if (!std::regex_search(line, numeric)) continue;
    ++numeric_options;
    EXPECT_TRUE(line.find("in [") != std::string::npos || line.find("in (") != std::string::npos ||
                line.find("a multiple of") != std::string::npos)
        << "no range in --help: " << line;
  }
  EXPECT_GT(numeric_options, 40);
}

TEST(DocsInSync, ApiExampleIsTheCompiledConsumer) {
  const std::string doc = ReadTextFile(SourceDir() + "/docs/api.md");
  const std::string src = ReadTextFile(SourceDir() + "/tests/tools/consumer/main.cc");
  ASSERT_FALSE(src.empty());
  EXPECT_NE(doc.find(src), std::string::npos)
      << "docs/api.md must contain tests/tools/consumer/main.cc";
}

TEST(Cli, VersionAndUnknownCommand) {
  std::string out;
  EXPECT_EQ(RunCommand(CliPath() + " --version", &out), 0);
  EXPECT_NE(out.find("evortho "), std::string::npos) << out;
  EXPECT_NE(RunCommand(CliPath() + " frobnicate", &out), 0);
  EXPECT_NE(RunCommand(CliPath(), &out), 0);
}

}  // namespace
}  // namespace evortho
