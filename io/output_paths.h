// Checks on output paths before any work starts, so that an output never
// destroys what is at its path: a device node, a folder, an input file, or
// the images of an input folder (a mosaic written into the frames folder is
// read back as an image by the next build).
#pragma once

#include <string>
#include <vector>

namespace evortho {

struct OutputPathOptions {
  // Files the run reads (an output must not be one of them).
  std::vector<std::string> input_files;
  // Folders the run reads (an output must not be one, nor lie inside one).
  std::vector<std::string> input_folders;
  // Allow an output inside an input folder (--force): the user's choice.
  bool allow_inside_input_folder = false;
  // Replace an existing regular file even when it does not look like an
  // earlier output of the same kind (--overwrite).
  bool overwrite = false;
  // For CheckOutputFile: the magic numbers an earlier output of this kind
  // starts with (any of them); such a file is replaced without --overwrite
  // (atomically: the old file stays until the new one is complete). Empty =
  // any existing regular file is replaced.
  std::vector<std::string> replaceable_magics;
};

// TIFF / BigTIFF signatures, for a mosaic or DSM GeoTIFF output.
std::vector<std::string> TiffMagics();

// Throws evortho::Error (file = path, field = option) when `path`:
// is an existing folder, device, FIFO or socket; is (the same file as) an
// input; lies inside an input folder (unless allowed); exists as a regular
// file that is not replaceable without --overwrite; or its parent folder is
// missing or not writable.
void CheckOutputFile(const std::string& path, const std::string& option,
                     const OutputPathOptions& options);

// The same for an output folder: refused when `path` exists and is not a
// folder, is an input folder or lies inside one (unless allowed), or when an
// input lies inside one of `written_subfolders` of it (e.g. prepare writes
// OUT/rgb/: the sequence's own rgb/ must not be OUT/rgb/).
void CheckOutputFolder(const std::string& path, const std::string& option,
                       const OutputPathOptions& options,
                       const std::vector<std::string>& written_subfolders = {});

}  // namespace evortho
