#include "acquire/patterns.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <map>
#include <optional>
#include <set>

#include "acquire/multiplex.h"
#include "io/atomic.h"

#include "util/error.h"
#include "util/rng.h"

namespace tl::acquire {
namespace {

int anchor_radius_for(int r) { return std::max(r + 2, static_cast<int>(std::lround(1.75 * r))); }

// Dot lattice along one axis: first centre and count, keeping anchors wholly inside the ROI.
void lattice(int roi_start, int roi_len, int margin, int shift, int spacing, int* first,
             int* count) {
  *first = roi_start + margin + shift;
  const int last_allowed = roi_start + roi_len - 1 - margin;
  *count = *first > last_allowed ? 0 : (last_allowed - *first) / spacing + 1;
}

std::string padded(int v, int width) {
  std::string s = std::to_string(v);
  return std::string(std::max(0, width - static_cast<int>(s.size())), '0') + s;
}

}  // namespace

const char* kind_name(PatternKind k) {
  switch (k) {
    case PatternKind::kBlack: return "black";
    case PatternKind::kWhite: return "white";
    case PatternKind::kDots: return "dots";
    case PatternKind::kGrid: return "grid";
    case PatternKind::kMux: return "mux";
  }
  return "?";
}

bool PatternOptions::IsValid(std::string* error) const {
  const Rect r = effective_roi();
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (projector.w < 1 || projector.h < 1) return fail("projector size must be positive");
  if (!r.inside(projector))
    return fail("ROI " + to_string(r) + " lies outside the " + to_string(projector) +
                " projector; choose an ROI within 0,0," + std::to_string(projector.w) + "," +
                std::to_string(projector.h));
  const Rect d = effective_dot_roi();
  if (!d.inside(projector))
    return fail("dot ROI " + to_string(d) + " lies outside the " + to_string(projector) +
                " projector; choose a dot ROI within 0,0," + std::to_string(projector.w) + "," +
                std::to_string(projector.h));
  if (spacing < 1) return fail("grid spacing must be at least 1, got " + std::to_string(spacing));
  if (spacing > std::min(r.w, r.h))
    return fail("grid spacing " + std::to_string(spacing) + " is larger than the ROI (" +
                std::to_string(r.w) + "x" + std::to_string(r.h) +
                "); choose a spacing between 1 and " + std::to_string(std::min(r.w, r.h)));
  if (bit_depth != 8 && bit_depth != 16)
    return fail("bit depth must be 8 or 16, got " + std::to_string(bit_depth));
  if (multiplex != "none" && multiplex != "hadamard")
    return fail("multiplex must be 'none' or 'hadamard', got " + quote(multiplex));
  if (multiplex == "hadamard" && !is_s_matrix_size(group))
    return fail("a Hadamard group has 2^k - 1 offsets, not " + std::to_string(group) +
                "; choose a group size of 1, 3, 7, 15, 31, 63, 127 or 255");
  if (dot_radius < 1) return fail("dot radius must be at least 1, got " + std::to_string(dot_radius));
  const int ra = anchor_radius_for(dot_radius);
  if (dot_spacing < 2 * ra + 3)
    return fail("dot spacing " + std::to_string(dot_spacing) + " is too small for dots of radius " +
                std::to_string(dot_radius) + " (anchor dots of radius " + std::to_string(ra) +
                " would touch); use a dot spacing of at least " + std::to_string(2 * ra + 3));
  if (dot_shifts < 1 || dot_shifts > dot_spacing)
    return fail("dot shifts must be between 1 and the dot spacing (" +
                std::to_string(dot_spacing) + "), got " + std::to_string(dot_shifts));
  for (int k = 0; k < dot_shifts; ++k) {
    const int shift = k * dot_spacing / dot_shifts;
    int first, nx, ny;
    lattice(d.x, d.w, ra + 1, shift, dot_spacing, &first, &nx);
    lattice(d.y, d.h, ra + 1, shift, dot_spacing, &first, &ny);
    if (nx < 4 || ny < 4)
      return fail("the dot ROI " + to_string(d) + " holds only " + std::to_string(nx) + "x" +
                  std::to_string(ny) + " dots at dot spacing " + std::to_string(dot_spacing) +
                  " (shift " + std::to_string(shift) +
                  "); homography fitting needs at least 4x4: use a smaller --dot-spacing or a "
                  "larger --dot-roi");
  }
  return true;
}

const Pattern& PatternSet::find(const std::string& id) const {
  for (const Pattern& p : patterns)
    if (p.id == id) return p;
  throw Error("pattern " + quote(id) + " is not in the pattern set",
              "check the pattern id against patterns.json");
}

PatternSet plan_patterns(const PatternOptions& opt) {
  if (std::string why; !opt.IsValid(&why)) throw UsageError(why);
  PatternSet set;
  set.projector = opt.projector;
  set.roi = opt.effective_roi();
  set.dot_roi = opt.effective_dot_roi();
  set.bit_depth = opt.bit_depth;
  set.spacing = opt.spacing;
  const Rect& r = set.roi;

  Pattern black;
  black.id = "black";
  black.kind = PatternKind::kBlack;
  set.patterns.push_back(black);
  Pattern white;
  white.id = "white";
  white.kind = PatternKind::kWhite;
  set.patterns.push_back(white);

  const int ra = anchor_radius_for(opt.dot_radius);
  for (int k = 0; k < opt.dot_shifts; ++k) {
    Pattern p;
    p.id = "dots-" + std::to_string(k);
    p.kind = PatternKind::kDots;
    p.shift_x = p.shift_y = k * opt.dot_spacing / opt.dot_shifts;
    p.radius = opt.dot_radius;
    p.anchor_radius = ra;
    int x0, y0, nx, ny;
    const Rect& d = set.dot_roi;
    lattice(d.x, d.w, ra + 1, p.shift_x, opt.dot_spacing, &x0, &nx);
    lattice(d.y, d.h, ra + 1, p.shift_y, opt.dot_spacing, &y0, &ny);
    // The L of anchors: three along x, one more along y, around the lattice's middle.
    const int ci = nx / 2 - 1, cj = ny / 2 - 1;
    auto is_anchor = [&](int i, int j) {
      return (j == cj && i >= ci && i <= ci + 2) || (i == ci && j == cj + 1);
    };
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const std::array<int, 2> c{x0 + i * opt.dot_spacing, y0 + j * opt.dot_spacing};
        (is_anchor(i, j) ? p.anchors : p.dots).push_back(c);
      }
    set.patterns.push_back(std::move(p));
  }

  std::vector<Pattern> grid;
  const int width = static_cast<int>(std::to_string(opt.spacing - 1).size());
  for (int oy = 0; oy < opt.spacing; ++oy)
    for (int ox = 0; ox < opt.spacing; ++ox) {
      Pattern p;
      p.id = "grid-" + padded(ox, width) + "-" + padded(oy, width);
      p.kind = PatternKind::kGrid;
      p.origin_x = r.x + ox;
      p.origin_y = r.y + oy;
      p.step = opt.spacing;
      p.count_x = (r.w - ox + opt.spacing - 1) / opt.spacing;
      p.count_y = (r.h - oy + opt.spacing - 1) / opt.spacing;
      grid.push_back(std::move(p));
    }
  Rng rng(opt.seed);
  rng.shuffle(grid);
  set.multiplex = opt.multiplex;
  if (opt.multiplex == "hadamard") {
    // Consecutive offsets of the shuffled grid form a group, so each group's offsets lie
    // spread over the S x S cell; the mux patterns are shown in a shuffled order too.
    set.group = opt.group;
    const std::vector<int> sizes = group_sizes(static_cast<int>(grid.size()), opt.group);
    const int gw = static_cast<int>(std::to_string(std::max<std::size_t>(sizes.size(), 1) - 1).size());
    const int jw = static_cast<int>(std::to_string(opt.group - 1).size());
    std::vector<Pattern> mux;
    std::size_t first = 0;
    for (std::size_t g = 0; g < sizes.size(); ++g) {
      const int n = sizes[g];
      const std::vector<std::uint8_t> code = s_matrix(n);
      MuxGroup group;
      group.size = n;
      for (int i = 0; i < n; ++i) {
        Pattern& offset = grid[first + std::size_t(i)];
        offset.group = static_cast<int>(g);
        offset.code_index = i;
        offset.shown = false;
        group.offsets.push_back(offset.id);
      }
      for (int j = 0; j < n; ++j) {
        Pattern m;
        m.id = "mux-" + padded(static_cast<int>(g), std::max(gw, 3)) + "-" + padded(j, jw);
        m.kind = PatternKind::kMux;
        m.group = static_cast<int>(g);
        m.code_index = j;
        for (int i = 0; i < n; ++i)
          if (code[std::size_t(j) * n + i]) m.lit.push_back(group.offsets[std::size_t(i)]);
        group.patterns.push_back(m.id);
        mux.push_back(std::move(m));
      }
      set.groups.push_back(std::move(group));
      first += std::size_t(n);
    }
    rng.shuffle(mux);
    for (Pattern& p : mux) set.patterns.push_back(std::move(p));
  }
  for (Pattern& p : grid) set.patterns.push_back(std::move(p));
  for (std::size_t i = 0; i < set.patterns.size(); ++i) set.patterns[i].order = static_cast<int>(i);
  return set;
}

double lit_fraction(const PatternSet& set, const Pattern& p) {
  const double area = double(set.roi.w) * set.roi.h;
  switch (p.kind) {
    case PatternKind::kBlack:
      return 0;
    case PatternKind::kWhite:
      return 1;
    case PatternKind::kGrid:
      return double(p.count_x) * p.count_y / area;
    case PatternKind::kMux: {
      double lit = 0;
      for (const std::string& id : p.lit) {
        const Pattern& g = set.find(id);
        lit += double(g.count_x) * g.count_y;
      }
      return lit / area;
    }
    case PatternKind::kDots:
      break;
  }
  throw Error("pattern " + quote(p.id) + " lights dots, not a share of the ROI",
              "plan exposures for a grid or multiplexed pattern");
}

double brightest_capture_fraction(const PatternSet& set) {
  double best = 0;
  for (const Pattern& p : set.patterns)
    if ((p.kind == PatternKind::kGrid || p.kind == PatternKind::kMux) && p.shown)
      best = std::max(best, lit_fraction(set, p));
  if (!(best > 0))
    throw Error("the pattern set shows no grid or multiplexed pattern",
                "plan exposures from a set proj-pattern wrote with a grid");
  return best;
}

cv::Mat render_pattern(const PatternSet& set, const Pattern& p) {
  const int type = set.bit_depth == 16 ? CV_16UC1 : CV_8UC1;
  const double white = set.white_level();
  cv::Mat img(set.projector.h, set.projector.w, type, cv::Scalar(0));
  switch (p.kind) {
    case PatternKind::kBlack:
      break;
    case PatternKind::kWhite:
      img.setTo(cv::Scalar(white));
      break;
    case PatternKind::kGrid:
    case PatternKind::kMux: {
      const auto lattice = [&](const Pattern& g) {
        for (int j = 0; j < g.count_y; ++j)
          for (int i = 0; i < g.count_x; ++i) {
            const int x = g.origin_x + i * g.step, y = g.origin_y + j * g.step;
            if (type == CV_16UC1)
              img.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(white);
            else
              img.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(white);
          }
      };
      if (p.kind == PatternKind::kGrid)
        lattice(p);
      else
        for (const std::string& id : p.lit) lattice(set.find(id));
      break;
    }
    case PatternKind::kDots: {
      // A pixel is lit when its centre is within the radius: (x-cx)^2 + (y-cy)^2 <= r^2.
      auto disc = [&](const std::array<int, 2>& c, int radius) {
        for (int dy = -radius; dy <= radius; ++dy)
          for (int dx = -radius; dx <= radius; ++dx) {
            if (dx * dx + dy * dy > radius * radius) continue;
            const int x = c[0] + dx, y = c[1] + dy;
            if (type == CV_16UC1)
              img.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(white);
            else
              img.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(white);
          }
      };
      for (const auto& c : p.dots) disc(c, p.radius);
      for (const auto& c : p.anchors) disc(c, p.anchor_radius);
      break;
    }
  }
  return img;
}

void to_json(const PatternSet& set, io::Json& out) {
  out["projector"] = {set.projector.w, set.projector.h};
  out["roi"] = {set.roi.x, set.roi.y, set.roi.w, set.roi.h};
  out["dot_roi"] = {set.dot_roi.x, set.dot_roi.y, set.dot_roi.w, set.dot_roi.h};
  out["bit_depth"] = set.bit_depth;
  out["white_level"] = set.white_level();
  out["spacing"] = set.spacing;
  io::Json list = io::Json::array();
  for (const Pattern& p : set.patterns) {
    io::Json j;
    j["id"] = p.id;
    j["file"] = p.file();
    j["kind"] = kind_name(p.kind);
    j["order"] = p.order;
    switch (p.kind) {
      case PatternKind::kBlack:
        j["rule"] = {{"type", "fill"}, {"value", 0}};
        break;
      case PatternKind::kWhite:
        j["rule"] = {{"type", "fill"}, {"value", set.white_level()}};
        break;
      case PatternKind::kGrid:
        j["offset"] = {p.origin_x - set.roi.x, p.origin_y - set.roi.y};
        j["rule"] = {{"type", "lattice"},
                     {"origin", {p.origin_x, p.origin_y}},
                     {"step", p.step},
                     {"count", {p.count_x, p.count_y}}};
        if (!p.shown) {
          j["shown"] = false;
          j["group"] = p.group;
          j["code_column"] = p.code_index;
        }
        break;
      case PatternKind::kMux:
        j["group"] = p.group;
        j["code_row"] = p.code_index;
        j["rule"] = {{"type", "lattices"}, {"lit", p.lit}};
        break;
      case PatternKind::kDots:
        j["shift"] = {p.shift_x, p.shift_y};
        j["rule"] = {{"type", "dots"},
                     {"radius", p.radius},
                     {"anchor_radius", p.anchor_radius},
                     {"centers", p.dots},
                     {"anchors", p.anchors}};
        break;
    }
    list.push_back(std::move(j));
  }
  out["patterns"] = std::move(list);
  io::Json mux = {{"code", set.multiplex}};
  if (set.multiplex == "hadamard") {
    mux["group"] = set.group;
    io::Json groups = io::Json::array();
    for (const MuxGroup& g : set.groups) {
      const std::vector<std::uint8_t> code = s_matrix(g.size);
      io::Json matrix = io::Json::array();
      for (int j = 0; j < g.size; ++j)
        matrix.push_back(std::vector<int>(code.begin() + std::ptrdiff_t(j) * g.size,
                                          code.begin() + std::ptrdiff_t(j + 1) * g.size));
      groups.push_back({{"size", g.size}, {"offsets", g.offsets}, {"patterns", g.patterns}, {"matrix", matrix}});
    }
    mux["groups"] = std::move(groups);
  }
  out["multiplex"] = std::move(mux);
}

namespace {

// A multiplexed set read from a file must say consistently what was lit: each group an
// S-matrix size, naming grid and mux patterns of the set that name it back, and each mux
// pattern lighting exactly the offsets of its code row. Readers demultiplex by it.
void check_groups(const PatternSet& set, const std::string& source) {
  const auto bad = [&](const std::string& what) {
    return Error(quote(source) + ": " + what, "re-create the pattern set with proj-pattern");
  };
  std::map<std::string, const Pattern*> by_id;
  for (const Pattern& p : set.patterns) by_id[p.id] = &p;
  const auto get = [&](const std::string& id, PatternKind kind) -> const Pattern& {
    const auto it = by_id.find(id);
    if (it == by_id.end() || it->second->kind != kind)
      throw bad("multiplex group names " + quote(id) + ", which is not a " + kind_name(kind) + " pattern of the set");
    return *it->second;
  };
  for (std::size_t g = 0; g < set.groups.size(); ++g) {
    const MuxGroup& group = set.groups[g];
    const std::string name = "multiplex group " + std::to_string(g);
    if (!is_s_matrix_size(group.size) || group.offsets.size() != std::size_t(group.size) ||
        group.patterns.size() != std::size_t(group.size))
      throw bad(name + " has size " + std::to_string(group.size) + " with " + std::to_string(group.offsets.size()) +
                " offsets and " + std::to_string(group.patterns.size()) + " patterns");
    const std::vector<std::uint8_t> code = s_matrix(group.size);
    for (int j = 0; j < group.size; ++j) {
      const Pattern& m = get(group.patterns[std::size_t(j)], PatternKind::kMux);
      std::vector<std::string> want;
      for (int i = 0; i < group.size; ++i)
        if (code[std::size_t(j) * group.size + i]) want.push_back(group.offsets[std::size_t(i)]);
      if (m.group != int(g) || m.code_index != j || m.lit != want)
        throw bad("pattern " + quote(m.id) + " does not light row " + std::to_string(j) + " of " + name + "'s code");
    }
    for (int i = 0; i < group.size; ++i) {
      const Pattern& o = get(group.offsets[std::size_t(i)], PatternKind::kGrid);
      if (o.group != int(g) || o.code_index != i || o.shown)
        throw bad("grid pattern " + quote(o.id) + " is not column " + std::to_string(i) + " of " + name);
    }
  }
  for (const Pattern& p : set.patterns)
    if ((p.kind == PatternKind::kMux || !p.shown) &&
        (p.group < 0 || std::size_t(p.group) >= set.groups.size()))
      throw bad("pattern " + quote(p.id) + " belongs to no multiplex group");
}

}  // namespace

PatternSet pattern_set_from_json(const io::Json& doc, const std::string& source) {
  PatternSet set;
  // Every integer through io::json_int: get<int>() would take 2.5 as 2 and 2^40 as 0.
  const auto integer = [&](const io::Json& v, const std::string& field) {
    if (const std::optional<int> i = io::json_int(v)) return *i;
    throw Error(quote(source) + ": " + field + " must be a whole number that fits an int, got " +
                    v.dump(),
                "re-create the pattern set with proj-pattern");
  };
  const auto rect = [&](const io::Json& v, const std::string& field) {
    return Rect{integer(v.at(0), field), integer(v.at(1), field), integer(v.at(2), field),
                integer(v.at(3), field)};
  };
  const auto points = [&](const io::Json& v, const std::string& field) {
    std::vector<std::array<int, 2>> out;
    for (const io::Json& xy : v) out.push_back({integer(xy.at(0), field), integer(xy.at(1), field)});
    return out;
  };
  try {
    const auto& pr = doc.at("projector");
    set.projector = {integer(pr.at(0), "'projector'"), integer(pr.at(1), "'projector'")};
    set.roi = rect(doc.at("roi"), "'roi'");
    set.dot_roi = doc.contains("dot_roi") ? rect(doc.at("dot_roi"), "'dot_roi'") : set.roi;
    set.bit_depth = integer(doc.at("bit_depth"), "'bit_depth'");
    set.spacing = integer(doc.at("spacing"), "'spacing'");
    for (const auto& j : doc.at("patterns")) {
      Pattern p;
      p.id = j.at("id").get<std::string>();
      const std::string in = "pattern " + quote(p.id) + "'s ";
      p.order = integer(j.at("order"), in + "'order'");
      const std::string kind = j.at("kind").get<std::string>();
      const auto& rule = j.at("rule");
      if (kind == "black") {
        p.kind = PatternKind::kBlack;
      } else if (kind == "white") {
        p.kind = PatternKind::kWhite;
      } else if (kind == "grid") {
        p.kind = PatternKind::kGrid;
        p.origin_x = integer(rule.at("origin").at(0), in + "'origin'");
        p.origin_y = integer(rule.at("origin").at(1), in + "'origin'");
        p.step = integer(rule.at("step"), in + "'step'");
        p.count_x = integer(rule.at("count").at(0), in + "'count'");
        p.count_y = integer(rule.at("count").at(1), in + "'count'");
        if (j.contains("shown")) {
          p.shown = j.at("shown").get<bool>();
          p.group = integer(j.at("group"), in + "'group'");
          p.code_index = integer(j.at("code_column"), in + "'code_column'");
        }
      } else if (kind == "mux") {
        p.kind = PatternKind::kMux;
        p.group = integer(j.at("group"), in + "'group'");
        p.code_index = integer(j.at("code_row"), in + "'code_row'");
        p.lit = rule.at("lit").get<std::vector<std::string>>();
      } else if (kind == "dots") {
        p.kind = PatternKind::kDots;
        p.shift_x = integer(j.at("shift").at(0), in + "'shift'");
        p.shift_y = integer(j.at("shift").at(1), in + "'shift'");
        p.radius = integer(rule.at("radius"), in + "'radius'");
        p.anchor_radius = integer(rule.at("anchor_radius"), in + "'anchor_radius'");
        p.dots = points(rule.at("centers"), in + "'centers'");
        p.anchors = points(rule.at("anchors"), in + "'anchors'");
      } else {
        throw Error(quote(source) + ": pattern " + quote(p.id) + " has unknown kind " +
                        quote(kind),
                    "re-create the pattern set with proj-pattern");
      }
      set.patterns.push_back(std::move(p));
    }
    // Sets written before multiplexing have no "multiplex": the grid, shown offset by offset.
    if (doc.contains("multiplex")) {
      const io::Json& mux = doc.at("multiplex");
      set.multiplex = mux.at("code").get<std::string>();
      if (set.multiplex == "hadamard") {
        set.group = integer(mux.at("group"), "'multiplex.group'");
        for (const io::Json& g : mux.at("groups")) {
          MuxGroup group;
          group.size = integer(g.at("size"), "a multiplex group's 'size'");
          group.offsets = g.at("offsets").get<std::vector<std::string>>();
          group.patterns = g.at("patterns").get<std::vector<std::string>>();
          set.groups.push_back(std::move(group));
        }
      } else if (set.multiplex != "none") {
        throw Error(quote(source) + ": unknown multiplex code " + quote(set.multiplex),
                    "re-create the pattern set with proj-pattern");
      }
    }
    check_groups(set, source);
  } catch (const io::Json::exception& e) {
    throw Error(quote(source) + " is not a valid pattern set (" + e.what() + ")",
                "re-create it with proj-pattern");
  }
  return set;
}

PatternWriteStats write_pattern_images(const PatternSet& set, const io::AtomicFolder& folder,
                                       const std::vector<std::string>& previous,
                                       std::vector<std::string>& stale,
                                       const Progress& progress) {
  const int n = static_cast<int>(set.patterns.size());
  std::vector<std::vector<unsigned char>> png(n);
  std::vector<std::string> failure(n);
  int done = 0;
  bool cancelled = false;
#pragma omp parallel for schedule(dynamic)
  for (int i = 0; i < n; ++i) {
    try {
      if (!cv::imencode(".png", render_pattern(set, set.patterns[i]), png[i],
                        {cv::IMWRITE_PNG_COMPRESSION, 6}))
        failure[i] = "OpenCV could not encode pattern " + quote(set.patterns[i].id) + " as PNG";
    } catch (const std::exception& e) {
      failure[i] = e.what();
    }
#pragma omp critical
    {
      ++done;
      if (progress && !cancelled) cancelled = !progress(0.95 * done / n, "encoding");
    }
  }
  if (cancelled) throw Cancelled();
  for (const std::string& f : failure)
    if (!f.empty()) throw Error(f);

  PatternWriteStats stats;
  for (int i = 0; i < n; ++i) {
    const std::string file = set.patterns[i].file();
    const auto& bytes = png[i];
    io::write_file_atomic(folder.stage() / file, std::string_view(reinterpret_cast<const char*>(
                                                                      bytes.data()),
                                                                  bytes.size()));
    (folder.unchanged(file) ? stats.unchanged : stats.written)++;
  }
  stale = folder.stale(previous);
  stats.removed = static_cast<int>(stale.size());
  report(progress, 1.0, "written");
  return stats;
}

std::map<std::string, std::filesystem::path> dot_captures(const PatternSet& set,
                                                          const std::vector<std::string>& id_files,
                                                          const std::filesystem::path& dir,
                                                          const std::string& example) {
  std::map<std::string, std::filesystem::path> out;
  for (const auto& a : id_files) {
    const auto eq = a.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == a.size())
      throw UsageError("capture " + quote(a) + " is not ID=FILE", "e.g. " + example);
    const std::string id = a.substr(0, eq);
    if (set.find(id).kind != PatternKind::kDots)
      throw UsageError("pattern " + quote(id) + " is not a dots pattern", "pass dots-* captures only");
    if (!out.emplace(id, a.substr(eq + 1)).second)
      throw UsageError("pattern " + quote(id) + " is given twice", "pass each capture once");
  }
  if (!dir.empty())
    for (const auto& p : set.patterns)
      if (p.kind == PatternKind::kDots && !out.count(p.id)) out.emplace(p.id, dir / (p.id + ".exr"));
  if (out.empty()) throw UsageError("no dot captures given", "pass --images DIR or ID=FILE arguments");
  return out;
}

cv::Mat read_pattern_image(const std::filesystem::path& file, Size projector) {
  const cv::Mat img = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  if (img.empty())
    throw Error("cannot read pattern image " + quote(file.string()),
                "re-create the pattern set with proj-pattern");
  if ((img.type() != CV_8UC1 && img.type() != CV_16UC1) || img.cols != projector.w ||
      img.rows != projector.h)
    throw Error("pattern image " + quote(file.string()) + " is " + std::to_string(img.cols) + "x" +
                    std::to_string(img.rows) + " " + cv::typeToString(img.type()) +
                    ", the rig's projector is " + to_string(projector),
                "make the pattern set for this projector (proj-pattern --projector)");
  return img;
}

}  // namespace tl::acquire
