#include "sim/material.h"

#include <gtest/gtest.h>

#include "util/error.h"

namespace tl::sim {
namespace {

io::Json checker() {
  return io::Json::parse(R"({
    "schema": "material/1", "name": "t",
    "grid": {"width": 16, "height": 12, "pixel_pitch_mm": 0.5}, "kernel_size": 7,
    "presets": {"big": {"grid": {"width": 64, "height": 64, "pixel_pitch_mm": 0.25}, "kernel_size": 15}},
    "basis": [
      {"name": "a", "sigma_a": [0.2, 0.3, 0.4], "sigma_s_prime": [2, 2, 2], "eta": 1.4},
      {"name": "b", "sigma_a": [0.9, 0.3, 0.8], "sigma_s_prime": [2, 2, 2], "transmittance_per_mm": 0.5}
    ],
    "map": {"kind": "checker", "materials": ["a", "b"], "cells": [2, 2]}
  })");
}

std::string error_of(const io::Json& doc, const std::string& preset = {}) {
  try {
    material_from_json(doc, "m.json", preset);
  } catch (const Error& e) {
    return e.message();
  }
  return "no error";
}

TEST(Material, ParsesAndAppliesPresets) {
  const Material m = material_from_json(checker(), "m.json");
  EXPECT_EQ(m.width, 16);
  EXPECT_EQ(m.kernel_size, 7);
  ASSERT_EQ(m.basis.size(), 2u);
  EXPECT_DOUBLE_EQ(m.basis[1].rgb[0].sigma_a, 0.9);
  EXPECT_DOUBLE_EQ(m.basis[1].rgb[2].eta, 1.3);  // default
  EXPECT_DOUBLE_EQ(m.basis[1].transmittance_per_mm, 0.5);
  const Material big = material_from_json(checker(), "m.json", "big");
  EXPECT_EQ(big.width, 64);
  EXPECT_EQ(big.kernel_size, 15);
  EXPECT_NE(error_of(checker(), "huge").find("no preset 'huge'; choose one of: big"),
            std::string::npos);
}

// Found by fuzzing: a preset that sets "presets" itself replaced the object being iterated
// over (a use after free under AddressSanitizer). A preset that is not an object is refused.
TEST(Material, APresetMayReplaceThePresetsAndMustBeAnObject) {
  io::Json doc = checker();
  doc["presets"]["big"]["presets"] = {{"other", {{"kernel_size", 9}}}};
  const Material big = material_from_json(doc, "m.json", "big");
  EXPECT_EQ(big.width, 64);
  doc["presets"]["odd"] = 3;
  EXPECT_NE(error_of(doc, "odd").find("preset 'odd' must be an object of fields"),
            std::string::npos);
}

TEST(Material, BadDescriptionsNameTheFieldAndTheFile) {
  auto with = [](const std::function<void(io::Json&)>& edit) {
    io::Json j = checker();
    edit(j);
    return error_of(j);
  };
  EXPECT_NE(with([](io::Json& j) { j["map"]["kind"] = "zebra"; })
                .find("map.kind is 'zebra', which is not one of"),
            std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["basis"][0]["sigma_a"][1] = -0.1; })
                .find("basis[0].sigma_a must be positive"),
            std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["kernel_size"] = 8; }).find("kernel_size must be odd"),
            std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["kernel_size"] = std::int64_t{1} << 40; })
                .find("kernel_size must be a whole number that fits an int, got 1099511627776"),
            std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["kernel_size"] = 15.5; })
                .find("kernel_size must be a whole number that fits an int, got 15.5"),
            std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j.erase("grid"); }).find("grid is missing"), std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["basis"][1].erase("sigma_s_prime"); })
                .find("basis[1].sigma_s_prime is missing"),
            std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["map"]["materials"][1] = "c"; })
                .find("'c', which is not a basis material"),
            std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["schema"] = "rig/1"; }).find("expected \"material/1\""),
            std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["basis"][1]["transmittance_per_mm"] = 0; })
                .find("must be in (0, 1]"),
            std::string::npos);
  EXPECT_NE(with([](io::Json& j) {
              j["blockers"] = {{{"kind", "laser"}, {"width_mm", 1}}};
            }).find("blockers[0].kind is 'laser'"),
            std::string::npos);
  EXPECT_NE(with([](io::Json&) {}).find("no error"), std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["basis"][0]["name"] = "b"; }).find("names 'b' twice"),
            std::string::npos);
  EXPECT_NE(with([](io::Json&) {}).find("no error"), std::string::npos);
  EXPECT_NE(error_of(io::Json::array()).find("JSON object"), std::string::npos);
  EXPECT_NE(with([](io::Json& j) { j["kernel_size"] = 8; }).find("m.json"), std::string::npos);
}

TEST(Material, CheckerWeightsSumToOneAndAlternate) {
  const Material m = material_from_json(checker(), "m.json");
  const Fields f = rasterize(m);
  for (int y = -f.margin; y < m.height + f.margin; ++y)
    for (int x = -f.margin; x < m.width + f.margin; ++x)
      ASSERT_NEAR(f.weight[0][f.at(x, y)] + f.weight[1][f.at(x, y)], 1.0f, 1e-6f);
  // 2x2 cells of 8x6 points: (0,0) is a, (8,0) is b, (8,6) is a.
  EXPECT_FLOAT_EQ(f.weight[0][f.at(2, 2)], 1.0f);
  EXPECT_FLOAT_EQ(f.weight[1][f.at(10, 2)], 1.0f);
  EXPECT_FLOAT_EQ(f.weight[0][f.at(10, 8)], 1.0f);
  // Material b blocks: sigma_b = -ln(0.5) per mm where it is.
  EXPECT_NEAR(f.attenuation[f.at(10, 2)], -std::log(0.5), 1e-6);
  EXPECT_NEAR(f.attenuation[f.at(2, 2)], 0.0, 1e-6);
}

}  // namespace
}  // namespace tl::sim
