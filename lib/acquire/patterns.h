#pragma once
// The projector pattern set of an acquisition (Peers et al. 2006, section 4).
//
// Inside a region of interest (ROI) of the projector:
//   grid    one lit pixel every S pixels in x and y; S x S patterns cover all offsets, shown in
//           a seeded random order (limits the effect of drift in projector intensity)
//   dots    regular dots of radius r and spacing D for the homography, in several sub-spacing
//           shifts; in each, an L of larger "anchor" dots (arms of 2 and 1 dots) breaks the
//           lattice's symmetry so a camera image that is rotated or mirrored still matches
//   white   the whole projector lit (flat field, white balance)
//   black   nothing lit (black level, background light)
//   mux     with --multiplex hadamard: the grid offsets in groups of Hadamard S-matrix codes
//           (acquire/multiplex.h); pattern j of a group lights the offsets its code row names,
//           and the grid patterns themselves are not shown but recovered from the group's
//           captures (the demultiplexing)
// plan_patterns() decides every pattern; render_pattern() draws one; patterns.json (kind
// "patterns/1") records the plan so later tools know exactly which pixels were lit.

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "io/atomic.h"
#include "io/manifest.h"
#include "util/progress.h"
#include "util/types.h"

namespace tl::acquire {

struct PatternOptions {
  Size projector{1024, 768};
  Rect roi{};           // empty: the whole projector
  Rect dot_roi{};       // where the dots go; empty: the ROI (a larger area fits better)
  int spacing = 21;     // grid spacing S (pixels); S*S grid patterns
  int dot_radius = 3;   // dot radius r (pixels)
  int dot_spacing = 32; // dot lattice spacing D (pixels)
  int dot_shifts = 4;   // dot patterns, shifted by k*D/shifts in x and y
  int bit_depth = 8;    // 8 or 16
  std::string multiplex = "none";  // "none" (the grid shown offset by offset) or "hadamard"
  int group = 15;       // hadamard: the largest code (2^k - 1 offsets per group)
  std::uint64_t seed = 1;

  // The ROI in use: `roi`, or the whole projector when it is empty.
  Rect effective_roi() const { return roi.empty() ? Rect{0, 0, projector.w, projector.h} : roi; }
  Rect effective_dot_roi() const { return dot_roi.empty() ? effective_roi() : dot_roi; }
  // False with a message saying what is wrong and what to do.
  bool IsValid(std::string* error) const;
};

enum class PatternKind { kBlack, kWhite, kDots, kGrid, kMux };
const char* kind_name(PatternKind k);

struct Pattern {
  std::string id;  // "black", "white", "dots-2", "grid-03-17" (x offset, y offset), "mux-004-11"
  PatternKind kind = PatternKind::kBlack;
  int order = 0;   // position in the display sequence
  // Grid: lit pixels at (origin.x + i*step, origin.y + j*step), i < count_x, j < count_y.
  int origin_x = 0, origin_y = 0, step = 0, count_x = 0, count_y = 0;
  // Dots: shift of this pattern, centres of the regular dots and of the anchor dots.
  int shift_x = 0, shift_y = 0;
  int radius = 0, anchor_radius = 0;
  std::vector<std::array<int, 2>> dots, anchors;
  // Multiplexed sets: a mux pattern's group and code row, and the grid patterns it lights; a
  // grid pattern's group and code column, and shown = false (its image is demultiplexed).
  int group = -1, code_index = -1;
  std::vector<std::string> lit;
  bool shown = true;

  std::string file() const { return id + ".png"; }
};

// One group of a multiplexed set: `offsets` (grid ids, code column order) captured as
// `patterns` (mux ids, code row order) through the size x size S-matrix.
struct MuxGroup {
  int size = 0;
  std::vector<std::string> offsets;
  std::vector<std::string> patterns;
};

struct PatternSet {
  Size projector;
  Rect roi;
  Rect dot_roi;
  int bit_depth = 8;
  int spacing = 0;
  std::vector<Pattern> patterns;  // in display order: black, white, dots, then grid (shuffled);
                                  // multiplexed: the mux patterns (shuffled), then the grid
  std::string multiplex = "none";
  int group = 0;                  // hadamard: the largest code asked for
  std::vector<MuxGroup> groups;   // hadamard: every group

  int white_level() const { return bit_depth == 16 ? 65535 : 255; }
  const Pattern& find(const std::string& id) const;  // throws tl::Error when absent
};

// The share of the ROI's pixels a pattern lights: a grid pattern's lattice, a mux pattern's
// lattices together, 0 for black, 1 for white (it lights the whole projector, the ROI with it).
// Throws tl::Error for dots patterns, which light beyond the ROI (the dot ROI).
double lit_fraction(const PatternSet& set, const Pattern& p);
// The largest lit_fraction() among the grid captures the set shows: its grid patterns, or the
// mux patterns of a multiplexed set. The exposure plan (acquire/bracket.h) is made for it.
double brightest_capture_fraction(const PatternSet& set);

// Decides every pattern. Throws tl::UsageError when !opt.IsValid().
PatternSet plan_patterns(const PatternOptions& opt);

// Draws one pattern at projector resolution: CV_8UC1 or CV_16UC1.
cv::Mat render_pattern(const PatternSet& set, const Pattern& p);

// The plan as kind-specific manifest fields ("projector", "roi", "bit_depth", "spacing",
// "patterns"), and back (throws tl::Error naming `source` when a field is missing or wrong).
void to_json(const PatternSet& set, io::Json& out);
PatternSet pattern_set_from_json(const io::Json& doc, const std::string& source);

// Reads one pattern image (PNG, as proj-pattern wrote it) for a projector of `projector`
// pixels: CV_8UC1 or CV_16UC1. Throws tl::Error naming the file when it cannot be read or is
// another size or type.
cv::Mat read_pattern_image(const std::filesystem::path& file, Size projector);

// The captures of the dots patterns a calibration step reads: `id_files` ("ID=FILE", taken
// first) and, with `dir`, DIR/<id>.exr for every other dots pattern of the set. Existence is
// not checked. Throws tl::UsageError for a malformed ID=FILE (`example`, e.g.
// "dots-0=rgb/dots-0.exr", shows the form), one naming a pattern that is not a dots pattern
// or given twice, and when no capture is named at all; tl::Error for an unknown pattern.
std::map<std::string, std::filesystem::path> dot_captures(const PatternSet& set,
                                                          const std::vector<std::string>& id_files,
                                                          const std::filesystem::path& dir,
                                                          const std::string& example);

struct PatternWriteStats {
  int written = 0;    // files replaced or new
  int unchanged = 0;  // byte-identical files kept as they were (restat)
  int removed = 0;    // files of an earlier set that this set no longer has
};

// Writes every pattern as `<id>.png` into the folder's stage (encoded in parallel) and counts
// those byte-identical to the folder's old ones. `previous` lists the files of the old set
// (from its manifest): those this set no longer has are counted as removed, and returned in
// `stale` for the folder's commit, which the caller makes after writing its manifest.
PatternWriteStats write_pattern_images(const PatternSet& set, const io::AtomicFolder& folder,
                                       const std::vector<std::string>& previous,
                                       std::vector<std::string>& stale,
                                       const Progress& progress = {});

}  // namespace tl::acquire
