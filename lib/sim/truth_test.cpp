#include "sim/truth.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include "io/atomic.h"
#include "responses/responses.h"
#include "util/rng.h"

namespace tl::sim {
namespace {

namespace fs = std::filesystem;

BasisMaterial basis(const std::string& name, double sa, double ss, double t = 1.0) {
  BasisMaterial b;
  b.name = name;
  for (auto& o : b.rgb) o = {sa, ss, 1.4};
  b.rgb[1].sigma_a = sa * 1.5;
  b.transmittance_per_mm = t;
  return b;
}

Material homogeneous(int size, int k, double pitch) {
  Material m;
  m.name = "h";
  m.width = m.height = size;
  m.kernel_size = k;
  m.pixel_pitch_mm = pitch;
  m.basis = {basis("a", 0.3, 2.5)};
  m.map.kind = "uniform";
  m.map.materials = {"a"};
  return m;
}

TEST(Truth, FootprintProfilesSumToTheTotalReflectance) {
  // A window of +-10 mm holds all but a negligible part of the transport.
  const Material m = homogeneous(4, 41, 0.5);
  const auto table = footprint_profiles(m);
  for (int c = 0; c < 3; ++c) {
    double sum = 0;
    for (std::size_t i = c; i < table[0].size(); i += 3) sum += table[0][i];
    EXPECT_NEAR(sum / Dipole(m.basis[0].rgb[c]).total_reflectance(), 1.0, 0.01) << c;
  }
}

TEST(Truth, HomogeneousResponsesAreAllTheFootprintProfile) {
  const Material m = homogeneous(8, 7, 0.5);
  const Truth t(m);
  const auto table = footprint_profiles(m);
  std::vector<float> rows(std::size_t(8) * 8 * 49 * 3);
  t.rows(0, 8, rows);
  for (std::size_t i = 0; i < rows.size(); ++i)
    ASSERT_NEAR(rows[i], table[0][i % table[0].size()], 1e-6f * table[0][i % table[0].size()]);
}

Material checker_with_vein() {
  Material m = homogeneous(24, 11, 0.5);
  m.basis.push_back(basis("b", 0.9, 2.0, 0.6));
  m.map.kind = "checker";
  m.map.materials = {"a", "b"};
  m.map.cells_x = m.map.cells_y = 3;
  m.albedo.kind = "noise";
  m.albedo.amplitude = 0.2;
  Blocker crack;
  crack.kind = "polyline";
  crack.points_mm = {{1.0, 2.0}, {11.0, 9.0}};
  crack.width_mm = 0.3;
  crack.transmittance = 0.1;
  m.blockers = {crack};
  return m;
}

TEST(Truth, HeterogeneousTransportIsReciprocal) {
  const Truth t(checker_with_vein());
  Rng r(4);
  for (int i = 0; i < 300; ++i) {
    const int xi = int(r.below(24)), yi = int(r.below(24));
    const int xo = std::clamp(xi + int(r.below(11)) - 5, 0, 23);
    const int yo = std::clamp(yi + int(r.below(11)) - 5, 0, 23);
    const auto a = t.rd(xi, yi, xo, yo), b = t.rd(xo, yo, xi, yi);
    for (int c = 0; c < 3; ++c) ASSERT_NEAR(a[c], b[c], 1e-5f * a[c] + 1e-12f);
  }
}

TEST(Truth, AVeinReducesTransportAcrossIt) {
  // A vertical vein at x = 8 mm, 0.5 mm wide, transmittance 0.2.
  Material m = homogeneous(32, 15, 0.5);
  Blocker vein;
  vein.kind = "polyline";
  vein.points_mm = {{8.0, -10.0}, {8.0, 30.0}};
  vein.width_mm = 0.5;
  vein.transmittance = 0.2;
  m.blockers = {vein};
  const Truth t(m);
  const Truth clear(homogeneous(32, 15, 0.5));
  // Points at x = 12 and 20 (centres 6.25 and 10.25 mm) are on either side; 4 and 12 are both left.
  const float across = t.rd(12, 16, 18, 16)[0], clear_across = clear.rd(12, 16, 18, 16)[0];
  const float same_side = t.rd(2, 16, 8, 16)[0], clear_same = clear.rd(2, 16, 8, 16)[0];
  EXPECT_NEAR(across / clear_across, 0.2, 0.03);
  EXPECT_NEAR(same_side / clear_same, 1.0, 1e-4);
}

TEST(Truth, WritesTheResponsesFileDeterministically) {
  const fs::path dir = fs::temp_directory_path() / ("tl-truth-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const Material m = checker_with_vein();
  TruthOptions opt;
  opt.origin_x = 100;
  opt.origin_y = 50;
  opt.rows_per_block = 5;  // not a divisor of 24: the last block is short
  write_truth(m, dir / "a.h5", opt);
  opt.rows_per_block = 24;
  write_truth(m, dir / "b.h5", opt);
  EXPECT_TRUE(io::same_contents(dir / "a.h5", dir / "b.h5"));
  const responses::Reader r(dir / "a.h5");
  EXPECT_EQ(r.info().roi, (Rect{100, 50, 24, 24}));
  EXPECT_EQ(r.info().kernel_size, 11);
  std::vector<float> row(r.info().row_floats());
  r.read_rows(7, 1, row);
  std::vector<float> direct(r.info().row_floats());
  Truth(m).rows(7, 1, direct);
  EXPECT_EQ(row, direct);
  const auto energy = r.energy();
  double e = 0;
  for (std::size_t i = 0; i < 121; ++i) e += row[i * 3 + 1];
  EXPECT_NEAR(energy[(7 * 24 + 0) * 3 + 1], e, 1e-5 * e);
  for (auto v : r.valid()) EXPECT_EQ(v, 1);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace tl::sim
