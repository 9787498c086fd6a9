#include "sim/rig.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>

#include "util/error.h"

namespace tl::sim {
namespace {

fs::path source_dir() {
  const char* s = std::getenv("TL_SOURCE_DIR");
  return s ? fs::path(s) : fs::path(__FILE__).parent_path().parent_path().parent_path();
}

io::Json small_doc() {
  std::ifstream in(source_dir() / "examples/rigs/small.json");
  return io::Json::parse(in);
}

cv::Point2d apply(const cv::Matx33d& h, cv::Point2d p) {
  const cv::Vec3d m = h * cv::Vec3d(p.x, p.y, 1);
  return {m[0] / m[2], m[1] / m[2]};
}

TEST(Rig, ExampleRigsAreValidAndDescribeThePapersRig) {
  const RigOptions d = read_rig(source_dir() / "examples/rigs/default.json");
  EXPECT_EQ(d.camera.resolution, (Size{1392, 1040}));
  EXPECT_EQ(d.camera.bit_depth, 10);
  EXPECT_EQ(d.camera.saturation(), 1023);
  EXPECT_EQ(d.camera.cfa, camera::Cfa::kRGGB);
  EXPECT_EQ(d.projector.resolution, (Size{1024, 768}));
  EXPECT_EQ(d.projector.refresh_hz, 30);
  EXPECT_EQ(d.projector.contrast, 2000);
  EXPECT_NE(d.projector.white[0], d.projector.white[2]);  // not neutral
  EXPECT_GT(d.camera.read_noise_dn, 0);
  EXPECT_GT(d.camera.vignetting.k, 0);
  // cos4 with a 15 degree half field is k = tan^2(15 deg).
  EXPECT_NEAR(d.projector.vignetting.k, std::pow(std::tan(15 * M_PI / 180), 2), 1e-12);
  EXPECT_EQ(d.geometry.roi, (Rect{256, 128, 512, 512}));
  const RigOptions s = read_rig(source_dir() / "examples/rigs/small.json");
  EXPECT_EQ(s.camera.resolution, (Size{320, 240}));
  EXPECT_EQ(s.projector.resolution, (Size{256, 192}));
}

TEST(Rig, ParametricHomographyTurnsScalesAndTiltsAboutTheProjectorCentre) {
  GeometryOptions g;
  g.rotation_deg = 30;
  g.scale = 2;
  g.translation = {5, -3};
  const Size p{101, 81}, c{400, 300};
  const cv::Matx33d h = g.homography(p, c);
  EXPECT_DOUBLE_EQ(h(2, 2), 1.0);
  // The projector's centre lands at the camera's centre plus the translation.
  const cv::Point2d o = apply(h, {50, 40});
  EXPECT_NEAR(o.x, 199.5 + 5, 1e-9);
  EXPECT_NEAR(o.y, 149.5 - 3, 1e-9);
  // One pixel along +x becomes 2 pixels turned by 30 degrees (clockwise on screen, y down).
  const cv::Point2d d = apply(h, {51, 40}) - o;
  EXPECT_NEAR(d.x, 2 * std::cos(M_PI / 6), 1e-9);
  EXPECT_NEAR(d.y, 2 * std::sin(M_PI / 6), 1e-9);
  // The tilt acts in centred coordinates: w = 1 + p1 (x - cx) + p2 (y - cy).
  g.perspective = {1e-3, 0};
  const cv::Matx33d t = g.homography(p, c);
  const cv::Vec3d m = t * cv::Vec3d(60, 40, 1);
  EXPECT_NEAR(m[2] / (t * cv::Vec3d(50, 40, 1))[2], 1 + 1e-3 * 10, 1e-12);
  EXPECT_NEAR(apply(t, {50, 40}).x, o.x, 1e-9);
  // An explicit matrix is used as given (normalised).
  GeometryOptions e;
  e.explicit_matrix = true;
  e.matrix = h * 3.0;
  const cv::Matx33d he = e.homography(p, c);
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(he.val[i], h.val[i], 1e-12);
}

TEST(Rig, JsonRoundTripKeepsEveryField) {
  RigOptions r = rig_from_json(small_doc(), "small.json");
  r.scene.kind = SceneKind::kSample;
  r.scene.responses = "/data/truth.h5";
  r.camera.shot_noise = false;
  const RigOptions b = rig_from_json(rig_to_json(r), "round trip");
  EXPECT_EQ(b.camera.serial, r.camera.serial);
  EXPECT_EQ(b.camera.cfa, r.camera.cfa);
  EXPECT_EQ(b.camera.sensitivity, r.camera.sensitivity);
  EXPECT_EQ(b.camera.shot_noise, false);
  EXPECT_EQ(b.camera.vignetting.k, r.camera.vignetting.k);
  EXPECT_EQ(b.projector.white, r.projector.white);
  EXPECT_EQ(b.projector.vignetting.k, r.projector.vignetting.k);
  EXPECT_EQ(b.scene.kind, SceneKind::kSample);
  EXPECT_EQ(b.scene.responses, fs::path("/data/truth.h5"));
  const cv::Matx33d h1 = r.homography(), h2 = b.homography();
  for (int i = 0; i < 9; ++i) EXPECT_DOUBLE_EQ(h1.val[i], h2.val[i]);
}

TEST(Rig, SampleResponsesResolveAgainstTheRigFilesFolder) {
  const fs::path dir = fs::path(::testing::TempDir()) / "rig_relative";
  fs::create_directories(dir);
  io::Json doc = small_doc();
  doc["scene"] = {{"kind", "sample"}, {"responses", "truth/responses.h5"}};
  std::ofstream(dir / "rig.json") << doc.dump(2);
  const RigOptions r = read_rig(dir / "rig.json");
  EXPECT_EQ(r.scene.responses, dir / "truth/responses.h5");
  EXPECT_EQ(parse_scene_kind("cover"), SceneKind::kCover);
  EXPECT_EQ(parse_scene_kind("white-cover"), SceneKind::kCover);
  EXPECT_EQ(parse_scene_kind("sample"), SceneKind::kSample);
  EXPECT_THROW(parse_scene_kind("marble"), Error);
}

TEST(Rig, VignettingIsTheCos4LawAndOneInTheCentre) {
  Vignetting v{std::pow(std::tan(0.4), 2)};
  for (double r : {0.0, 0.3, 0.7, 1.0})
    EXPECT_NEAR(v.at(r), std::pow(std::cos(std::atan(r * std::tan(0.4))), 4), 1e-12);
  const cv::Mat img = v.image({11, 7});
  EXPECT_FLOAT_EQ(img.at<float>(3, 5), 1.0f);
  EXPECT_NEAR(img.at<float>(0, 0), v.at(std::hypot(5, 3) / std::hypot(5.5, 3.5)), 1e-6);
}

// Each bad rig file must be refused with a tl::Error that names the file and the field.
struct BadRig {
  const char* name;
  std::function<void(io::Json&)> spoil;
  const char* field;  // must appear in the message
};

TEST(Rig, BadRigFilesNameTheFileAndTheField) {
  const std::vector<BadRig> cases = {
      {"unknown camera kind", [](io::Json& d) { d["camera"]["kind"] = "webcam"; }, "camera.kind"},
      {"unknown projector kind", [](io::Json& d) { d["projector"]["kind"] = "laser"; },
       "projector.kind"},
      {"unknown scene kind", [](io::Json& d) { d["scene"]["kind"] = "marble"; }, "scene.kind"},
      {"negative read noise", [](io::Json& d) { d["camera"]["read_noise_dn"] = -1; },
       "camera.read_noise_dn"},
      {"negative gain sigma", [](io::Json& d) { d["camera"]["gain_sigma"] = -0.1; },
       "camera.gain_sigma"},
      {"negative vignetting", [](io::Json& d) { d["camera"]["vignetting"]["k"] = -0.2; },
       "camera.vignetting.k"},
      {"zero sensitivity", [](io::Json& d) { d["camera"]["sensitivity"] = 0; },
       "camera.sensitivity"},
      {"contrast below one", [](io::Json& d) { d["projector"]["contrast"] = 0.5; },
       "projector.contrast"},
      {"negative white",
       [](io::Json& d) {
         d["projector"]["white"] = {1, -0.9, 0.8};
       },
       "projector.white"},
      {"albedo above one", [](io::Json& d) { d["scene"]["cover_albedo"] = 1.5; },
       "scene.cover_albedo"},
      {"missing camera resolution", [](io::Json& d) { d["camera"].erase("resolution"); },
       "camera.resolution"},
      {"resolution past an int",
       [](io::Json& d) { d["camera"]["resolution"] = {std::int64_t{1} << 40, 480}; },
       "camera.resolution must be a whole number, got 1099511627776"},
      {"missing camera", [](io::Json& d) { d.erase("camera"); }, "camera"},
      {"missing camera kind", [](io::Json& d) { d["camera"].erase("kind"); }, "camera.kind"},
      {"aravis without device", [](io::Json& d) { d["camera"]["kind"] = "aravis"; },
       "camera.device"},
      {"window without display", [](io::Json& d) { d["projector"]["kind"] = "window"; },
       "projector.display"},
      {"position on a virtual projector", [](io::Json& d) { d["projector"]["position"] = {0, 0}; },
       "projector.position applies to window projectors only"},
      {"sample without responses", [](io::Json& d) { d["scene"]["kind"] = "sample"; },
       "scene.responses"},
      {"geometry without scale or matrix", [](io::Json& d) { d["geometry"].erase("scale"); },
       "geometry.scale"},
      {"odd width for a colour filter",
       [](io::Json& d) {
         d["camera"]["resolution"] = {321, 240};
       },
       "camera.resolution"},
      {"zero projector height",
       [](io::Json& d) {
         d["projector"]["resolution"] = {256, 0};
       },
       "projector.resolution"},
      {"fractional resolution",
       [](io::Json& d) {
         d["camera"]["resolution"] = {320.5, 240};
       },
       "camera.resolution"},
      {"bit depth 20", [](io::Json& d) { d["camera"]["bit_depth"] = 20; }, "camera.bit_depth"},
      {"bit depth as text", [](io::Json& d) { d["camera"]["bit_depth"] = "10"; },
       "camera.bit_depth"},
      {"unknown cfa", [](io::Json& d) { d["camera"]["cfa"] = "RGBW"; }, "camera.cfa"},
      {"misspelt field", [](io::Json& d) { d["camera"]["sensitivty"] = 1; }, "camera.sensitivty"},
      {"singular homography",
       [](io::Json& d) {
         d["geometry"] = {{"matrix", {{1, 2, 0}, {2, 4, 0}, {0, 0, 1}}}};
       },
       "geometry.matrix"},
      {"ROI off the camera", [](io::Json& d) { d["geometry"]["scale"] = 3; }, "geometry"},
      {"ROI beyond the horizon",
       [](io::Json& d) {
         d["geometry"]["perspective"] = {-0.02, 0};
       },
       "geometry.perspective"},
      {"ROI outside the projector",
       [](io::Json& d) {
         d["geometry"]["roi"] = {200, 100, 100, 100};
       },
       "geometry.roi"},
      {"matrix and parameters",
       [](io::Json& d) {
         d["geometry"]["matrix"] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
       },
       "geometry.matrix"},
      {"exposure range reversed", [](io::Json& d) { d["camera"]["exposure_max_s"] = 1e-6; },
       "camera.exposure_max_s"},
      {"offset above saturation", [](io::Json& d) { d["camera"]["black_offset_dn"] = 2000; },
       "camera.black_offset_dn"},
      {"other kind of file", [](io::Json& d) { d["schema"] = "patterns/1"; }, "schema"},
  };
  for (const BadRig& c : cases) {
    io::Json doc = small_doc();
    c.spoil(doc);
    try {
      rig_from_json(doc, "bad-rig.json");
      ADD_FAILURE() << c.name << ": accepted";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("'bad-rig.json'"), std::string::npos) << c.name << ": " << what;
      EXPECT_NE(what.find(c.field), std::string::npos) << c.name << ": " << what;
      EXPECT_FALSE(e.hint().empty()) << c.name;
    }
  }
}

TEST(Rig, UnreadableRigFilesSayWhatToDo) {
  EXPECT_THROW(read_rig("/nonexistent/rig.json"), Error);
  const fs::path bad = fs::path(::testing::TempDir()) / "rig_not_json.json";
  std::ofstream(bad) << "{ \"schema\": \"rig/1\", ";
  try {
    read_rig(bad);
    ADD_FAILURE() << "accepted broken JSON";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not valid JSON"), std::string::npos) << e.what();
  }
  // Real hardware kinds parse and keep their device fields.
  io::Json doc = small_doc();
  doc["camera"]["kind"] = "aravis";
  doc["camera"]["device"] = "Basler-12345";
  doc["projector"] = {{"kind", "window"}, {"display", ":0.1"}, {"resolution", {256, 192}}};
  RigOptions r = rig_from_json(doc, "hw.json");
  EXPECT_EQ(r.camera.kind, CameraKind::kAravis);
  EXPECT_EQ(r.camera.device, "Basler-12345");
  EXPECT_EQ(r.projector.kind, ProjectorKind::kWindow);
  EXPECT_EQ(r.projector.display, ":0.1");
  EXPECT_EQ(r.projector.position, (std::array<int, 2>{0, 0}));
  // A real camera reports its sensor, so the rig file may leave it out; the window's position
  // on its screen is kept.
  doc["camera"].erase("resolution");
  doc["projector"]["position"] = {1920, 0};
  r = rig_from_json(doc, "hw.json");
  EXPECT_EQ(r.camera.resolution, Size{});
  EXPECT_EQ(r.projector.position, (std::array<int, 2>{1920, 0}));
  const RigOptions again = rig_from_json(rig_to_json(r), "again.json");
  EXPECT_FALSE(rig_to_json(again)["camera"].contains("resolution"));
  EXPECT_EQ(again.projector.position, r.projector.position);
  doc["projector"]["position"] = {-5, 0};
  EXPECT_THROW(rig_from_json(doc, "hw.json"), Error);
}

}  // namespace
}  // namespace tl::sim
