#include "io/output_paths.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/error.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {
namespace fs = std::filesystem;
using testing::TempDir;
using testing::WriteTextFile;

std::string FileError(const std::string& path, const OutputPathOptions& o) {
  try {
    CheckOutputFile(path, "-o", o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string FolderError(const std::string& path, const OutputPathOptions& o,
                        const std::vector<std::string>& written = {}) {
  try {
    CheckOutputFolder(path, "-o", o, written);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(OutputPaths, FileOutputsThatWouldDestroySomethingAreRefused) {
  TempDir tmp;
  const std::string frames = tmp.Join("frames");
  fs::create_directories(frames);
  WriteTextFile(frames + "/a.jpg", "jpeg");
  WriteTextFile(tmp.Join("geo.txt"), "EPSG:4326\n");
  OutputPathOptions o;
  o.input_folders = {frames};
  o.input_files = {frames + "/a.jpg", tmp.Join("geo.txt")};
  o.replaceable_magics = TiffMagics();

  EXPECT_NE(FileError("/dev/null", o).find("character device"), std::string::npos);
  EXPECT_NE(FileError(tmp.path(), o).find("is a folder"), std::string::npos);
  EXPECT_NE(FileError(frames, o).find("is a folder"), std::string::npos);
  EXPECT_NE(FileError(tmp.Join("geo.txt"), o).find("replace an input file"), std::string::npos);
  // The same input through a symbolic link and a "..".
  fs::create_symlink(frames + "/a.jpg", tmp.Join("link.jpg"));
  EXPECT_NE(FileError(tmp.Join("link.jpg"), o).find("replace an input file"), std::string::npos);
  EXPECT_NE(FileError(frames + "/../geo.txt", o).find("replace an input file"), std::string::npos);
  // Inside the frames folder: refused unless allowed (--force).
  const std::string inside = FileError(frames + "/m.tif", o);
  EXPECT_NE(inside.find("inside the input folder"), std::string::npos) << inside;
  EXPECT_NE(inside.find("--force"), std::string::npos) << inside;
  OutputPathOptions forced = o;
  forced.allow_inside_input_folder = true;
  EXPECT_EQ(FileError(frames + "/m.tif", forced), "");
  EXPECT_NE(FileError(frames + "/a.jpg", forced).find("input file"), std::string::npos);
  // Missing parent folder.
  EXPECT_NE(FileError(tmp.Join("nope/m.tif"), o).find("does not exist"), std::string::npos);
}

TEST(OutputPaths, ExistingFileReplacedOnlyWhenItIsAnEarlierOutput) {
  TempDir tmp;
  OutputPathOptions o;
  o.replaceable_magics = TiffMagics();
  EXPECT_EQ(FileError(tmp.Join("new.tif"), o), "");
  WriteTextFile(tmp.Join("old.tif"), std::string("II*\0rest", 8));
  EXPECT_EQ(FileError(tmp.Join("old.tif"), o), "");
  WriteTextFile(tmp.Join("empty.tif"), "");
  EXPECT_EQ(FileError(tmp.Join("empty.tif"), o), "");
  WriteTextFile(tmp.Join("notes.txt"), "my notes");
  EXPECT_NE(FileError(tmp.Join("notes.txt"), o).find("--overwrite"), std::string::npos);
  o.overwrite = true;
  EXPECT_EQ(FileError(tmp.Join("notes.txt"), o), "");
}

TEST(OutputPaths, FolderOutputs) {
  TempDir tmp;
  const std::string seq = tmp.Join("seq");
  fs::create_directories(seq + "/rgb");
  OutputPathOptions o;
  o.input_folders = {seq};
  WriteTextFile(tmp.Join("file"), "x");
  EXPECT_NE(FolderError(tmp.Join("file"), o).find("is a file"), std::string::npos);
  EXPECT_NE(FolderError("/dev/null", o).find("character device"), std::string::npos);
  EXPECT_NE(FolderError(seq, o).find("names an input folder"), std::string::npos);
  EXPECT_NE(FolderError(seq + "/prep", o).find("inside the input folder"), std::string::npos);
  EXPECT_EQ(FolderError(tmp.Join("prep"), o, {"rgb", "events"}), "");
  // OUT/rgb would be the input's own folder.
  OutputPathOptions rgb_input;
  rgb_input.input_folders = {seq + "/rgb"};
  EXPECT_NE(FolderError(seq, rgb_input, {"rgb"}).find("holds the input"), std::string::npos);
}

}  // namespace
}  // namespace evortho
