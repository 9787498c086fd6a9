#pragma once
// Ground-truth heterogeneous materials: what they are made of and where (docs/materials.md).
//
// A material description (JSON, kind "material/1", schemas/material.schema.json) names a few
// basis materials, each homogeneous with per-channel optical properties (a dipole profile per
// colour), and says where each one is on the W x H sample grid (a map: uniform, checker,
// veins, lines or blobs), how the albedo varies, and which structures block light (basis
// materials with a transmittance per mm, polyline cracks and veins, random cracks).
// rasterize() turns that into fields over the grid; sim/truth.h forms Rd from the fields.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "io/manifest.h"
#include "sim/dipole.h"

namespace tl::sim {

struct BasisMaterial {
  std::string name;
  std::array<Optical, 3> rgb;          // per channel; eta is shared
  double transmittance_per_mm = 1.0;   // light crossing 1 mm of it keeps this fraction
};

// Where the basis materials are. Lengths in mm on the sample.
struct MapSpec {
  std::string kind = "uniform";        // uniform | checker | veins | lines | blobs
  std::vector<std::string> materials;  // uniform: 1; others: 2 (base, other)
  int cells_x = 4, cells_y = 4;        // checker: cells across the grid
  double angle_deg = 0;                // veins, lines: orientation
  double period_mm = 2;                // veins, lines: distance between veins / lines
  double width = 0.15;                 // veins: vein width as a fraction of the period;
                                       // lines: fraction of each period that is the other
  double turbulence = 1.0;             // veins: how far noise bends the veins (periods)
  double scale_mm = 2;                 // veins, blobs: feature size of the noise
  double threshold = 0.0;              // blobs: noise level above which the other material is
  std::uint64_t seed = 1;
};

struct AlbedoSpec {
  std::string kind = "constant";  // constant | noise
  double mean = 1.0;              // multiplies Rd (as sqrt(a(xi) a(xo)))
  double amplitude = 0.0;         // noise: relative variation
  double scale_mm = 1.0;
  std::uint64_t seed = 2;
};

struct Blocker {
  std::string kind;  // polyline | random-cracks
  std::vector<std::array<double, 2>> points_mm;  // polyline
  int count = 0;                  // random-cracks
  double length_mm = 0;           // random-cracks: length of each crack
  double width_mm = 0.1;          // both
  double transmittance = 0.2;     // fraction of light that crosses it
  std::uint64_t seed = 3;
};

struct Material {
  std::string name;
  int width = 0, height = 0;  // sample grid points
  double pixel_pitch_mm = 0;
  int kernel_size = 0;        // K, odd
  std::vector<BasisMaterial> basis;
  MapSpec map;
  AlbedoSpec albedo;
  std::vector<Blocker> blockers;

  int index_of(const std::string& basis_name) const;  // -1 when absent
};

// Parses and checks a description; throws tl::Error naming `source`, the field and the fix
// (unknown kind, negative coefficients, even kernel size, missing fields, unknown material).
// `preset` (e.g. "small", "paper") picks one of the description's "presets", whose fields
// (grid, kernel_size) replace the top-level ones; empty keeps the top-level ones.
Material material_from_json(const io::Json& doc, const std::string& source,
                            const std::string& preset = {});
Material load_material(const std::filesystem::path& path, const std::string& preset = {});

// The material as fields over the grid, with a margin of K/2 points on every side (the
// material continues beyond the measured grid so that windows near the edge see material).
struct Fields {
  int width = 0, height = 0;  // grid size, without margin
  int margin = 0;
  int stride = 0;             // width + 2 * margin
  std::vector<std::vector<float>> weight;  // [material][(y + margin) * stride + x + margin]
  std::vector<float> albedo;               // multiplier a(x)
  std::vector<float> attenuation;          // sigma_b(x), per mm, of light-blocking structures

  std::size_t at(int x, int y) const {
    return std::size_t(y + margin) * stride + (x + margin);
  }
};

Fields rasterize(const Material& m);

}  // namespace tl::sim
