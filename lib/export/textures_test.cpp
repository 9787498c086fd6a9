#include "export/textures.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/SVD>
#include <functional>

#include "factor/responses_model.h"
#include "factor/svdga_model.h"
#include "factor/test_responses.h"
#include "io/manifest.h"
#include "util/error.h"
#include "util/rng.h"
#include "support/test_util.h"

namespace tl::textures {
namespace {

namespace fs = std::filesystem;
using factor::testing::grid;
using ::testing::HasSubstr;

using test_support::error_message;

// A small valid Peers model: T terms, 2 clusters (left / right half), random positive values.
factor::NmfModelData small_nmf(int w, int h, int k, int terms) {
  factor::NmfModelData m;
  m.info = grid(w, h, k);
  m.info.roi = {3, 4, w, h};
  m.terms = terms;
  m.clusters = 2;
  const std::size_t N = m.points();
  Rng r(4);
  m.F.resize(3 * N * terms);
  m.H.resize(3 * N * terms);
  for (float& v : m.F) v = float(0.1 + r.uniform());
  for (float& v : m.H) v = float(0.1 + r.uniform());
  m.labels.resize(N);
  for (std::size_t i = 0; i < N; ++i) m.labels[i] = int(i % w) < w / 2 ? 0 : 1;
  m.labels[N - 1] = -1;
  m.kernels.resize(2 * std::size_t(k) * k * 3);
  for (float& v : m.kernels) v = float(0.01 + 0.1 * r.uniform());
  m.error_history = {{1, 1, 1}};
  m.eps = 1e-4;
  return m;
}

class TexturesTest : public test_support::TempDirTest {
 protected:
};

const Texture& find(const TextureSet& s, const std::string& role, int index = -1) {
  for (const Texture& t : s.textures)
    if (t.role == role && t.index == index) return t;
  ADD_FAILURE() << "no texture " << role << " " << index;
  static const Texture none;
  return none;
}

// Rd evaluated from the textures alone, as material.json tells a renderer to.
float nmf_from_textures(const TextureSet& s, const responses::Info& info, int x, int y, int dx,
                        int dy, int c) {
  const int label = int(find(s, "labels").image.at(x, y));
  if (label < 0 || !factor::in_support(info, x, y, dx, dy)) return 0;
  const int K = info.kernel_size;
  double fh = 0;
  for (int t = 0; t < s.rd["terms"].get<int>(); ++t)
    fh += double(find(s, "F", t).image.at(x, y, c)) * find(s, "H", t).image.at(x + dx, y + dy, c);
  return float(fh * find(s, "kernel", label).image.at(dx + K / 2, dy + K / 2, c));
}

TEST_F(TexturesTest, PeersTexturesReproduceTheModel) {
  const factor::NmfModelData m = small_nmf(6, 5, 3, 2);
  const TextureSet s = nmf_textures(m);
  EXPECT_EQ(s.method, "nmf");
  ASSERT_EQ(s.textures.size(), 1u + 2 + 2 * 2);
  EXPECT_EQ(s.textures[0].file, "labels.exr");
  EXPECT_EQ(s.textures[1].file, "kernel_00.exr");
  EXPECT_EQ(s.textures[3].file, "F_00.exr");
  EXPECT_EQ(s.textures[4].file, "H_00.exr");
  EXPECT_TRUE(s.textures[0].exact);
  const auto model = factor::make_nmf_model(m);
  std::vector<float> r(27);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x) {
      model->response(x, y, r);
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          for (int c = 0; c < 3; ++c) {
            const float want = r[responses::window_index(3, dx, dy, c)];
            EXPECT_NEAR(nmf_from_textures(s, m.info, x, y, dx, dy, c), want, 1e-6 * want + 1e-9);
          }
    }
}

TEST_F(TexturesTest, HalfTexturesReproduceTheModelWithinHalfPrecision) {
  // Kernels falling off over four decades, as fitted ones do (eps floor 1e-4 of the peak):
  // their tails are subnormal halves.
  factor::NmfModelData m = small_nmf(12, 10, 9, 3);
  for (int c = 0; c < 2; ++c)
    for (int dy = -4; dy <= 4; ++dy)
      for (int dx = -4; dx <= 4; ++dx)
        for (int ch = 0; ch < 3; ++ch)
          m.kernels[c * 243 + responses::window_index(9, dx, dy, ch)] =
              float(0.2 * std::max(1e-4, std::exp(-1.3 * std::hypot(dx, dy) * (1 + 0.3 * c))));
  write_textures(dir_, nmf_textures(m), exr::PixelType::kHalf);
  TextureSet back;
  back.rd = {{"terms", 3}};
  for (const Texture& t : nmf_textures(m).textures)
    back.textures.push_back({t.file, t.role, t.index, t.exact, exr::read(dir_ / t.file)});
  const auto model = factor::make_nmf_model(m);
  std::vector<float> r(243);
  double worst = 0;
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 12; ++x) {
      model->response(x, y, r);
      double err = 0, ref = 0;
      for (int dy = -4; dy <= 4; ++dy)
        for (int dx = -4; dx <= 4; ++dx)
          for (int c = 0; c < 3; ++c) {
            const double want = r[responses::window_index(9, dx, dy, c)];
            const double d = nmf_from_textures(back, m.info, x, y, dx, dy, c) - want;
            err += d * d;
            ref += want * want;
          }
      if (ref > 0) worst = std::max(worst, std::sqrt(err / ref));
    }
  // Three half factors, each within 2^-11 relative: about 1e-3 at most per response.
  EXPECT_LT(worst, 1.5e-3);
  EXPECT_GT(worst, 0);
  RecordProperty("worst_relative_error", std::to_string(worst));
}

TEST_F(TexturesTest, AlbedoIsTheSumOverExitPointsOnTheGrid) {
  const auto info = grid(5, 4, 3);
  factor::testing::write_responses(dir_ / "r.h5", info, [](int x, int, int dx, int dy, int c) {
    return float(1 + x + c) * (dx == 0 && dy == 0 ? 0.5f : 0.1f);
  });
  const factor::ResponsesModel model(dir_ / "r.h5");
  const exr::Image a = albedo_map(model);
  EXPECT_EQ(a.width, 5);
  EXPECT_FLOAT_EQ(a.at(2, 1, 0), 3 * (0.5f + 8 * 0.1f));  // interior: the whole window
  EXPECT_FLOAT_EQ(a.at(0, 0, 2), 3 * (0.5f + 3 * 0.1f));  // corner: 4 of 9 exit points
}

TEST_F(TexturesTest, SeparableTermsFromAnSvdOfResponsesReconstructThem) {
  // Kurt's form with the identity transform: the rank-J SVD of R' (N x K^2) per channel.
  const auto info = grid(6, 6, 3);
  const auto all = factor::testing::responses_of(info, [](int x, int y, int dx, int dy, int c) {
    return float(((1 + x) * std::exp(-0.5 * (dx * dx + dy * dy)) + 0.1 * y * (dx == 0)) *
                 (1 + 0.1 * c));
  });
  const int N = 36, KK = 9, J = 2;
  SeparableTerms t;
  t.terms = J;
  t.s.resize(3 * J);
  t.f.resize(3 * J * N);
  t.v.resize(3 * J * KK);
  for (int c = 0; c < 3; ++c) {
    Eigen::MatrixXd R(N, KK);
    for (int i = 0; i < N; ++i)
      for (int d = 0; d < KK; ++d) R(i, d) = all[(i * KK + d) * 3 + c];
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(R, Eigen::ComputeThinU | Eigen::ComputeThinV);
    for (int j = 0; j < J; ++j) {
      t.s[c * J + j] = float(svd.singularValues()(j));
      for (int i = 0; i < N; ++i) t.f[(c * J + j) * N + i] = float(svd.matrixU()(i, j));
      for (int d = 0; d < KK; ++d) t.v[(c * J + j) * KK + d] = float(svd.matrixV()(d, j));
    }
  }
  const TextureSet s = separable_textures(info, t);
  ASSERT_EQ(s.textures.size(), 4u);
  EXPECT_EQ(s.textures[0].file, "f_00.exr");
  EXPECT_EQ(s.textures[1].file, "v_00.exr");
  EXPECT_EQ(s.rd["inverse"]["id"], "identity");
  // The data are of rank 2 per channel: the textures give them back.
  for (int i = 0; i < N; ++i)
    for (int d = 0; d < KK; ++d)
      for (int c = 0; c < 3; ++c) {
        double sum = 0;
        for (int j = 0; j < J; ++j)
          sum += double(find(s, "f", j).image.pixels[i * 3 + c]) *
                 find(s, "v", j).image.pixels[d * 3 + c];
        EXPECT_NEAR(sum, all[(i * KK + d) * 3 + c], 1e-4);
      }
  t.v.pop_back();
  EXPECT_THAT(error_message([&] { separable_textures(info, t); }),
              HasSubstr("v holds 53 values, not 3 J K^2"));
}

TEST_F(TexturesTest, MaterialDescriptionListsEveryTexture) {
  const factor::NmfModelData m = small_nmf(4, 4, 3, 1);
  const TextureSet s = nmf_textures(m);
  const io::Json j = material_description(m.info, s, exr::PixelType::kHalf);
  EXPECT_EQ(j["method"], "nmf");
  EXPECT_EQ(j["roi"], io::Json::parse("[3, 4, 4, 4]"));
  EXPECT_EQ(j["pixel_type"], "half");
  ASSERT_EQ(j["textures"].size(), s.textures.size());
  EXPECT_EQ(j["textures"][0]["pixel_type"], "float");  // labels stay exact
  EXPECT_EQ(j["textures"][1]["pixel_type"], "half");
  EXPECT_EQ(j["textures"][1]["size"], io::Json::parse("[3, 3]"));
  write_textures(dir_, s, exr::PixelType::kHalf);
  EXPECT_EQ(exr::read(dir_ / "labels.exr").at(3, 3), -1.0f);
  EXPECT_TRUE(fs::exists(dir_ / "H_00.exr"));
  TextureSet big = s;
  big.textures[0].image.pixels[0] = 1e6f;  // labels are written as float: fine
  check_pixel_type(big, exr::PixelType::kHalf);
  big.textures[3].image.pixels[2] = -7e4f;
  EXPECT_THAT(error_message([&] { write_textures(dir_ / "none", big, exr::PixelType::kHalf); }),
              HasSubstr("texture 'F_00.exr' holds -70000.000000, beyond the range of half"));
  check_pixel_type(big, exr::PixelType::kFloat);
}

TEST_F(TexturesTest, FilesOfOtherKindsAreRefused) {
  const auto info = grid(4, 4, 3);
  factor::testing::write_responses(dir_ / "r.h5", info,
                                   [](int, int, int, int, int) { return 0.1f; });
  EXPECT_THAT(error_message([&] { model_textures(dir_ / "r.h5"); }),
              HasSubstr("holds measured responses, not a compact model"));
  factor::write_nmf_model(dir_ / "m.h5", small_nmf(4, 4, 3, 1));
  EXPECT_EQ(model_textures(dir_ / "m.h5").textures.size(), 1u + 2 + 2);
}

TEST_F(TexturesTest, AnEvaluationOfAnotherModelIsRefused) {
  const auto info = grid(4, 4, 3);
  factor::write_nmf_model(dir_ / "m.h5", small_nmf(4, 4, 3, 1));
  factor::write_nmf_model(dir_ / "other.h5", small_nmf(4, 4, 3, 2));
  exr::Image map(4, 4, 1);
  map.pixels[5] = 0.25f;
  exr::write(dir_ / "errors.exr", map);
  io::Manifest man("evaluation/1", "sss-eval");
  man.add_input(dir_ / "m.h5");
  man.write(dir_ / "errors.exr.json");
  EXPECT_EQ(evaluation_map(dir_ / "errors.exr", dir_ / "m.h5", info).pixels[5], 0.25f);
  EXPECT_THAT(error_message([&] { evaluation_map(dir_ / "errors.exr", dir_ / "other.h5", info); }),
              HasSubstr("not this model"));
  EXPECT_THAT(
      error_message([&] { evaluation_map(dir_ / "errors.exr", dir_ / "m.h5", grid(5, 4, 3)); }),
      HasSubstr("is 4x4 with 1 channels, the grid 5x4"));
}

}  // namespace
}  // namespace tl::textures

namespace tl::textures {
namespace {

TEST_F(TexturesTest, SvdGaModelFileBecomesItsTermsAndTheInverseTransform) {
  factor::SvdGaModelData m;
  m.info = grid(6, 5, 3);
  m.terms = 2;
  m.transform.id = 1;
  m.transform.genes = {0.5, 0.25, 2.0};
  const std::size_t n = m.points(), k2 = 9;
  Rng rng(3);
  m.f.resize(3 * 2 * n);
  m.v.resize(3 * 2 * k2);
  m.s = {2.0, 1.0, 3.0, 1.5, 4.0, 0.5};
  for (auto& x : m.f) x = float(rng.uniform());
  for (auto& x : m.v) x = float(rng.uniform());
  m.valid.assign(n, 1);
  m.algorithm = "none";
  const fs::path path = dir_ / "model-svdga.h5";
  factor::write_svdga_model(path, m);

  const TextureSet s = model_textures(path);
  EXPECT_EQ(s.method, "svd-ga");
  // f_1 of point (4, 3), green: s[G][1] f[G][1][i].
  const Texture& f1 = find(s, "f", 1);
  const std::size_t i = 3 * 6 + 4;
  EXPECT_NEAR(f1.image.pixels[i * 3 + 1], 1.5f * m.f[(1 * 2 + 1) * n + i], 1e-6);
  const Texture& v0 = find(s, "v", 0);
  EXPECT_NEAR(v0.image.pixels[4 * 3 + 2], m.v[(2 * 2 + 0) * k2 + 4], 1e-6);
  const io::Json& inv = s.rd["inverse"];
  EXPECT_EQ(inv["id"], "ID1");
  EXPECT_THAT(inv["formula"].get<std::string>(), HasSubstr("exp(T) - 1"));
  EXPECT_EQ(inv["genes"].size(), 3u);
}

}  // namespace
}  // namespace tl::textures
