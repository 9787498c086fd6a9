#pragma once
// raw/<pattern>.h5: one exposure bracket of raw sensor frames, as cam-bracket captured it.
//
// Layout (HDF5, kind "raw/1"; see docs/formats.md):
//   /frames       uint16  [E][H][W]  raw values, < 2^bit_depth, row-major
//   /exposure_s   float64 [E]        exposure each frame actually used (seconds)
//   /timestamp_s  float64 [E]        camera clock at the start of each exposure
// Root attributes: schema "raw/1", cfa ("RGGB", "BGGR", "GRBG", "GBRG" or "mono"),
// bit_depth, camera_model, camera_serial, pattern (the pattern id), retries (frames
// captured again because they arrived incomplete).

#include <filesystem>
#include <string>
#include <vector>

#include "acquire/device.h"
#include "io/atomic.h"

namespace tl::acquire {

struct RawBracket {
  camera::Cfa cfa = camera::Cfa::kRGGB;
  int bit_depth = 0;
  std::string camera_model, camera_serial, pattern;
  int retries = 0;
  std::vector<Frame> frames;  // all of one size, in capture order

  int width() const { return frames.empty() ? 0 : frames[0].width; }
  int height() const { return frames.empty() ? 0 : frames[0].height; }
  // False with a message for an empty bracket, frames of differing sizes, values beyond
  // the bit depth, or non-positive exposures.
  bool IsValid(std::string* error) const;
};

// Writes atomically (restat). Throws tl::Error for an invalid bracket or a failed write.
io::CommitResult write_raw(const std::filesystem::path& path, const RawBracket& b);

// Reads and checks the layout; tl::Error naming the file and what is wrong otherwise.
RawBracket read_raw(const std::filesystem::path& path);

}  // namespace tl::acquire
