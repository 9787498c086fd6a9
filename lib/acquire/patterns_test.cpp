#include "acquire/patterns.h"

#include <gtest/gtest.h>

#include <functional>
#include <set>

#include "util/error.h"

namespace tl::acquire {
namespace {

PatternOptions small() {
  PatternOptions o;
  o.projector = {320, 240};
  o.roi = {40, 30, 200, 160};
  o.spacing = 7;
  o.dot_spacing = 24;
  return o;
}

TEST(Patterns, GridCoversEveryRoiPixelExactlyOnce) {
  const PatternSet set = plan_patterns(small());
  const Rect roi = set.roi;
  std::vector<int> hits(set.projector.w * set.projector.h, 0);
  int grid = 0;
  for (const Pattern& p : set.patterns) {
    if (p.kind != PatternKind::kGrid) continue;
    ++grid;
    const cv::Mat img = render_pattern(set, p);
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x)
        if (img.at<std::uint8_t>(y, x)) {
          ASSERT_TRUE(roi.contains(x, y)) << p.id << " lights " << x << "," << y;
          EXPECT_EQ(img.at<std::uint8_t>(y, x), 255);
          ++hits[y * img.cols + x];
        }
  }
  EXPECT_EQ(grid, 49);
  for (int y = roi.y; y < roi.y + roi.h; ++y)
    for (int x = roi.x; x < roi.x + roi.w; ++x) ASSERT_EQ(hits[y * set.projector.w + x], 1);
}

TEST(Patterns, DisplayOrderIsSeededAndCompleteAndKeepsCalibrationFirst) {
  PatternOptions o = small();
  const PatternSet a = plan_patterns(o), b = plan_patterns(o);
  o.seed = 2;
  const PatternSet c = plan_patterns(o);
  std::vector<std::string> ia, ib, ic;
  for (std::size_t i = 0; i < a.patterns.size(); ++i) {
    EXPECT_EQ(a.patterns[i].order, static_cast<int>(i));
    ia.push_back(a.patterns[i].id);
    ib.push_back(b.patterns[i].id);
    ic.push_back(c.patterns[i].id);
  }
  EXPECT_EQ(ia, ib);
  EXPECT_NE(ia, ic);
  EXPECT_EQ(ia[0], "black");
  EXPECT_EQ(ia[1], "white");
  EXPECT_EQ(ia[2], "dots-0");
  EXPECT_EQ(std::set<std::string>(ia.begin(), ia.end()).size(), ia.size());
  // Shuffled, not in raster order.
  EXPECT_NE(ia[6], "grid-0-0");
}

TEST(Patterns, DotsAreInsideTheRoiWithAnAsymmetricAnchor) {
  const PatternSet set = plan_patterns(small());
  int dot_patterns = 0;
  for (const Pattern& p : set.patterns) {
    if (p.kind != PatternKind::kDots) continue;
    ++dot_patterns;
    ASSERT_EQ(p.anchors.size(), 4u);
    const cv::Mat img = render_pattern(set, p);
    for (const auto& c : p.anchors) EXPECT_EQ(img.at<std::uint8_t>(c[1], c[0]), 255);
    for (const auto& c : p.dots) {
      EXPECT_TRUE(set.roi.contains(c[0] - p.anchor_radius, c[1] - p.anchor_radius));
      EXPECT_TRUE(set.roi.contains(c[0] + p.anchor_radius, c[1] + p.anchor_radius));
      EXPECT_EQ(img.at<std::uint8_t>(c[1], c[0]), 255);
    }
    // Lit area: regular discs plus larger anchors, nothing else.
    const int lit = cv::countNonZero(img);
    auto disc = [](int r) {
      int n = 0;
      for (int y = -r; y <= r; ++y)
        for (int x = -r; x <= r; ++x) n += x * x + y * y <= r * r;
      return n;
    };
    EXPECT_EQ(lit, static_cast<int>(p.dots.size()) * disc(p.radius) + 4 * disc(p.anchor_radius));
    // The L: three anchors in a row, the fourth below the first.
    EXPECT_EQ(p.anchors[0][1], p.anchors[1][1]);
    EXPECT_EQ(p.anchors[1][1], p.anchors[2][1]);
    EXPECT_EQ(p.anchors[3][0], p.anchors[0][0]);
    EXPECT_GT(p.anchors[3][1], p.anchors[0][1]);
  }
  EXPECT_EQ(dot_patterns, 4);
}

TEST(Patterns, WhiteBlackAndSixteenBit) {
  PatternOptions o = small();
  o.bit_depth = 16;
  const PatternSet set = plan_patterns(o);
  const cv::Mat w = render_pattern(set, set.find("white")), b = render_pattern(set, set.find("black"));
  EXPECT_EQ(w.type(), CV_16UC1);
  EXPECT_EQ(cv::countNonZero(w == 65535), 320 * 240);
  EXPECT_EQ(cv::countNonZero(b), 0);
  EXPECT_THROW(set.find("grid-99-99"), Error);
}

TEST(Patterns, InvalidOptionsSayWhatToDo) {
  auto why = [](PatternOptions o) {
    std::string e;
    EXPECT_FALSE(o.IsValid(&e));
    EXPECT_THROW(plan_patterns(o), UsageError);
    return e;
  };
  PatternOptions o = small();
  o.spacing = 0;
  EXPECT_NE(why(o).find("at least 1"), std::string::npos);
  o = small();
  o.spacing = 161;
  EXPECT_NE(why(o).find("larger than the ROI"), std::string::npos);
  o = small();
  o.roi = {300, 0, 100, 100};
  EXPECT_NE(why(o).find("outside the 320x240 projector"), std::string::npos);
  o = small();
  o.roi = {-1, 0, 100, 100};
  EXPECT_NE(why(o).find("outside"), std::string::npos);
  o = small();
  o.bit_depth = 12;
  EXPECT_NE(why(o).find("8 or 16"), std::string::npos);
  o = small();
  o.dot_spacing = 8;
  EXPECT_NE(why(o).find("too small"), std::string::npos);
  o = small();
  o.dot_spacing = 60;
  EXPECT_NE(why(o).find("4x4"), std::string::npos);
}

TEST(Patterns, JsonRoundTrip) {
  const PatternSet set = plan_patterns(small());
  io::Json j;
  to_json(set, j);
  const PatternSet back = pattern_set_from_json(j, "patterns.json");
  ASSERT_EQ(back.patterns.size(), set.patterns.size());
  EXPECT_EQ(back.roi, set.roi);
  EXPECT_EQ(back.projector, set.projector);
  for (std::size_t i = 0; i < set.patterns.size(); ++i) {
    const cv::Mat a = render_pattern(set, set.patterns[i]);
    const cv::Mat b = render_pattern(back, back.patterns[i]);
    EXPECT_EQ(cv::countNonZero(a != b), 0) << set.patterns[i].id;
  }
  j["patterns"][3].erase("rule");
  EXPECT_THROW(pattern_set_from_json(j, "patterns.json"), Error);
}

TEST(Patterns, JsonIntegersMustFitAnInt) {
  const PatternSet set = plan_patterns(small());
  io::Json good;
  to_json(set, good);
  const auto message = [&](const std::function<void(io::Json&)>& edit) {
    io::Json j = good;
    edit(j);
    try {
      pattern_set_from_json(j, "patterns.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message([](io::Json& j) { j["spacing"] = std::int64_t{1} << 40; }),
            "'patterns.json': 'spacing' must be a whole number that fits an int, got "
            "1099511627776");
  EXPECT_EQ(message([](io::Json& j) { j["roi"][2] = 2.5; }),
            "'patterns.json': 'roi' must be a whole number that fits an int, got 2.5");
  const std::string id = good["patterns"][0]["id"].get<std::string>();
  EXPECT_EQ(message([](io::Json& j) { j["patterns"][0]["order"] = -1e12; }),
            "'patterns.json': pattern '" + id + "''s 'order' must be a whole number that fits an "
            "int, got -1000000000000.0");
  EXPECT_EQ(message([](io::Json&) {}), "no error");
}

// ---- Multiplexed sets (--multiplex hadamard) ----

PatternOptions multiplexed(int group) {
  PatternOptions o = small();
  o.multiplex = "hadamard";
  o.group = group;
  return o;
}

TEST(MultiplexedPatterns, EveryOffsetInOneGroupEachMuxPatternItsCodeRow) {
  const PatternSet set = plan_patterns(multiplexed(7));
  // 49 offsets: seven groups of seven.
  ASSERT_EQ(set.groups.size(), 7u);
  std::set<std::string> offsets;
  for (const MuxGroup& g : set.groups) {
    EXPECT_EQ(g.size, 7);
    offsets.insert(g.offsets.begin(), g.offsets.end());
  }
  EXPECT_EQ(offsets.size(), 49u);
  int mux = 0, shown_grid = 0;
  for (const Pattern& p : set.patterns) {
    shown_grid += p.kind == PatternKind::kGrid && p.shown;
    if (p.kind != PatternKind::kMux) continue;
    ++mux;
    EXPECT_EQ(p.lit.size(), 4u) << p.id;  // (n + 1) / 2
    // The image lights exactly the union of its offsets' lattices.
    const cv::Mat img = render_pattern(set, p);
    cv::Mat want(img.size(), img.type(), cv::Scalar(0));
    for (const std::string& id : p.lit) cv::max(want, render_pattern(set, set.find(id)), want);
    EXPECT_EQ(cv::countNonZero(img != want), 0) << p.id;
  }
  EXPECT_EQ(mux, 49);
  EXPECT_EQ(shown_grid, 0);
  // Shown first: black, white, the dots, then the mux patterns; the grid (not shown) last.
  EXPECT_EQ(set.patterns.back().kind, PatternKind::kGrid);
}

TEST(MultiplexedPatterns, LeftoverOffsetsGoIntoSmallerCodes) {
  const PatternSet set = plan_patterns(multiplexed(15));
  std::vector<int> sizes;
  for (const MuxGroup& g : set.groups) sizes.push_back(g.size);
  EXPECT_EQ(sizes, (std::vector<int>{15, 15, 15, 3, 1}));  // 49 = 3 * 15 + 3 + 1
}

TEST(LitFraction, CountsTheLitPixelsOfTheRenderedPatternOverTheRoi) {
  for (const PatternSet& set : {plan_patterns(small()), plan_patterns(multiplexed(7))}) {
    const double area = double(set.roi.w) * set.roi.h;
    double brightest = 0;
    for (const Pattern& p : set.patterns) {
      if (p.kind == PatternKind::kDots) {
        EXPECT_THROW(lit_fraction(set, p), Error);
        continue;
      }
      const double lit = cv::countNonZero(render_pattern(set, p));
      if (p.kind == PatternKind::kWhite)
        EXPECT_EQ(lit_fraction(set, p), 1.0);  // the whole projector, the ROI with it
      else
        EXPECT_DOUBLE_EQ(lit_fraction(set, p), lit / area) << p.id;
      if ((p.kind == PatternKind::kGrid || p.kind == PatternKind::kMux) && p.shown)
        brightest = std::max(brightest, lit / area);
    }
    EXPECT_DOUBLE_EQ(brightest_capture_fraction(set), brightest);
  }
  // A code of 7 lights 4 offsets: about four times the grid's 1/49.
  EXPECT_NEAR(brightest_capture_fraction(plan_patterns(multiplexed(7))) /
                  brightest_capture_fraction(plan_patterns(small())),
              4.0, 0.3);
}

TEST(MultiplexedPatterns, RoundTripsThroughJsonAndIsChecked) {
  const PatternSet set = plan_patterns(multiplexed(7));
  io::Json j;
  to_json(set, j);
  EXPECT_EQ(j["multiplex"]["code"], "hadamard");
  EXPECT_EQ(j["multiplex"]["groups"][0]["matrix"][0], (std::vector<int>{1, 0, 1, 0, 1, 0, 1}));
  const PatternSet back = pattern_set_from_json(j, "patterns.json");
  ASSERT_EQ(back.groups.size(), set.groups.size());
  EXPECT_EQ(back.groups[3].offsets, set.groups[3].offsets);
  const Pattern& m = back.find(set.groups[2].patterns[5]);
  EXPECT_EQ(m.lit, set.find(m.id).lit);
  EXPECT_FALSE(back.find(set.groups[2].offsets[0]).shown);
  // A mux pattern that lights another offset than its code row says is refused.
  io::Json bad = j;
  for (auto& p : bad["patterns"])
    if (p["kind"] == "mux") {
      p["rule"]["lit"][0] = bad["multiplex"]["groups"][6]["offsets"][0];
      break;
    }
  EXPECT_THROW(pattern_set_from_json(bad, "patterns.json"), Error);
  // A set without "multiplex" (written before it existed) is the plain grid.
  io::Json old;
  to_json(plan_patterns(small()), old);
  old.erase("multiplex");
  EXPECT_EQ(pattern_set_from_json(old, "patterns.json").multiplex, "none");
}

TEST(MultiplexedPatterns, GroupSizeMustBeACodeSize) {
  EXPECT_THROW(plan_patterns(multiplexed(8)), UsageError);
  PatternOptions o = small();
  o.multiplex = "walsh";
  EXPECT_THROW(plan_patterns(o), UsageError);
}

}  // namespace
}  // namespace tl::acquire
