#pragma once
// Textures for renderers: a factored model written as EXR images over the sample grid, and the
// description (material.json, kind textures/1) of how a renderer evaluates Rd(xi, xo) from them.
//
// Each model kind says what its textures are (a TextureSet): Peers et al. 2006 from a
// model-nmf/1 file (nmf_textures), Kurt et al.'s separable form through SeparableTerms (the
// one thing the svd-ga reader has to fill in). Whatever the kind, the export adds the
// diffuse albedo map (albedo_map, from factor::Model) and, given an evaluation of the model,
// its relative-error map (evaluation_map).
//
// Texel (x, y) of a grid texture is grid point (x, y): projector pixel (roi.x + x, roi.y + y),
// top row first, pixel_pitch_mm apart on the sample. Texel (u, v) of a K x K kernel texture is
// the offset d = (u - K/2, v - K/2) grid texels from the lit point xi to the exit point
// xo = xi + d. Values are per texel, as in responses.h5: the fraction of the light entering
// texel xi that leaves through texel xo (Rd in mm^-2 is the value / pixel_pitch_mm^2).

#include <filesystem>
#include <string>
#include <vector>

#include "factor/model.h"
#include "factor/nmf_model.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "util/progress.h"

namespace tl::textures {

namespace fs = std::filesystem;

struct Texture {
  std::string file;    // name inside the output folder, e.g. "F_00.exr"
  std::string role;    // "F", "H", "kernel", "labels", "f", "v", "albedo", "error"
  int index = -1;      // term or cluster number; -1 for a texture of its own
  bool exact = false;  // kept float32 even when half is asked for (labels)
  exr::Image image;
};

// What one model contributes: its textures and the "rd" section of material.json (formula,
// sizes, which role holds what).
struct TextureSet {
  std::string method;  // "nmf", "svd-ga"
  io::Json rd;
  std::vector<Texture> textures;
};

// ---- Peers et al. 2006 (model-nmf/1) ----

// Per term t: F_t (RGB over the grid, channel c = F[c][i][t]) and H_t (channel c = H[c][t][o]);
// per cluster c: kernel_c (K x K RGB, g_c as fitted); labels (Y over the grid, the cluster of
// each point, -1 unmeasured).
//   Rd(xi, xo)_c = (sum_t F_t(xi)_c H_t(xo)_c) kernel_{labels(xi)}(xo - xi)_c
// when xo lies in xi's K x K window and on the grid and labels(xi) >= 0; 0 otherwise.
TextureSet nmf_textures(const factor::NmfModelData& m);

// ---- Kurt et al. (separable terms under a per-channel transform) ----

// A model of the form, per channel c and lit point i (N = W * H points, K^2 offsets d):
//   R'(xi, d)_c = inverse_c( sum_j s[c][j] f[c][j][i] v[c][j][d] )
// `inverse` says how a renderer undoes the transform (e.g. {"id": "ID3", "a_s": ..., ...}),
// as the model's file states it; it is copied into material.json unchanged.
struct SeparableTerms {
  int terms = 0;         // J
  std::vector<float> s;  // [3][J]
  std::vector<float> f;  // [3][J][N]
  std::vector<float> v;  // [3][J][K*K], offset index (dy + K/2) K + (dx + K/2)
  io::Json inverse = {{"id", "identity"}};
  // False with a message when the sizes do not fit `info` or a value is not finite.
  bool IsValid(const responses::Info& info, std::string* error) const;
};

// Per term j: f_j (RGB over the grid, channel c = s[c][j] f[c][j][i]: the singular value is
// folded in) and v_j (K x K RGB, channel c = v[c][j][d]). Throws tl::Error when `t` is not
// valid for `info`.
TextureSet separable_textures(const responses::Info& info, const SeparableTerms& t,
                              const std::string& method = "svd-ga");

// ---- Any model ----

// The textures of the model file `path` by its kind: model-nmf/1 or model-svdga/1; a responses.h5 is
// refused (it is measured data, not a compact model). tl::Error naming the file otherwise.
TextureSet model_textures(const fs::path& path);

// The diffuse albedo of every lit point, sum over the exit points xo on the grid of
// Rd(xi, xo), per channel (Peers et al. 2006, Figure 7, second column): W x H RGB. Memory: one
// block of model rows. tl::Cancelled when `progress` asks to stop.
exr::Image albedo_map(const factor::Model& model, const Progress& progress = {});

// The relative-error map an evaluation (sss-eval's errors.exr and its manifest) gives for the
// model file `model`: checks that the evaluation is of this model (its first input's hash)
// and of this grid. tl::Error naming the file otherwise.
exr::Image evaluation_map(const fs::path& errors, const fs::path& model,
                          const responses::Info& info);

// The textures/1 fields material.json adds to the envelope: method, grid, roi,
// pixel_pitch_mm, kernel_size, units, pixel_type ("half" | "float"), texel conventions,
// rd (the formula) and textures (file, role, index, size, channels, pixel type of each).
io::Json material_description(const responses::Info& info, const TextureSet& set,
                              exr::PixelType pixel_type);

// Throws tl::Error naming the texture when `pixel_type` is half and a value (of a texture
// not marked exact) is beyond half's range. Values below 6.1e-5 are stored as subnormal
// halves, with less relative precision.
void check_pixel_type(const TextureSet& set, exr::PixelType pixel_type);

// Writes every texture as <dir>/<file> (atomic; identical files keep their mtime). Textures
// marked exact stay float32. Calls check_pixel_type() before writing anything.
void write_textures(const fs::path& dir, const TextureSet& set, exr::PixelType pixel_type,
                    const Progress& progress = {});

}  // namespace tl::textures
