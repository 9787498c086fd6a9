#include "acquire/raw.h"

#include <cmath>

#include "io/h5.h"
#include "util/error.h"

namespace tl::acquire {
namespace {
constexpr const char* kSchema = "raw/1";
}

bool RawBracket::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (frames.empty()) return fail("the bracket holds no frames");
  if (bit_depth < 1 || bit_depth > 16)
    return fail("bit depth must be between 1 and 16, got " + std::to_string(bit_depth));
  const std::uint32_t limit = 1u << bit_depth;
  for (std::size_t e = 0; e < frames.size(); ++e) {
    const Frame& f = frames[e];
    if (f.width != width() || f.height != height())
      return fail("frame " + std::to_string(e) + " is " + std::to_string(f.width) + "x" +
                  std::to_string(f.height) + ", frame 0 is " + std::to_string(width()) + "x" +
                  std::to_string(height()) + ": frames of a bracket must have one size");
    if (f.width < 1 || f.height < 1 || f.pixels.size() != std::size_t(f.width) * f.height)
      return fail("frame " + std::to_string(e) + " has no pixels or the wrong number of them");
    if (!(f.exposure_s > 0) || !std::isfinite(f.exposure_s))
      return fail("frame " + std::to_string(e) + " has a non-positive exposure");
    for (std::uint16_t v : f.pixels)
      if (v >= limit)
        return fail("frame " + std::to_string(e) + " holds the value " + std::to_string(v) +
                    ", beyond the " + std::to_string(bit_depth) + "-bit range");
  }
  return true;
}

io::CommitResult write_raw(const std::filesystem::path& path, const RawBracket& b) {
  if (std::string why; !b.IsValid(&why))
    throw Error("cannot write " + quote(path.string()) + ": " + why);
  io::AtomicFile out(path);
  {
    h5::File f = h5::File::create(out.temp_path(), out.destination());
    f.set("schema", kSchema);
    f.set("cfa", camera::cfa_name(b.cfa));
    f.set("bit_depth", b.bit_depth);
    f.set("camera_model", b.camera_model);
    f.set("camera_serial", b.camera_serial);
    f.set("pattern", b.pattern);
    f.set("retries", b.retries);
    const std::size_t e = b.frames.size(), h = b.height(), w = b.width();
    h5::DatasetOptions one_frame;
    one_frame.chunk_rows = 1;
    h5::Dataset frames = f.create_dataset("/frames", h5::DType::kUInt16, {e, h, w}, one_frame);
    std::vector<double> exposure, stamp;
    for (std::size_t i = 0; i < e; ++i) {
      frames.write_rows<std::uint16_t>(i, 1, b.frames[i].pixels);
      exposure.push_back(b.frames[i].exposure_s);
      stamp.push_back(b.frames[i].timestamp_s);
    }
    frames.set("units", "DN");
    f.create_dataset("/exposure_s", h5::DType::kFloat64, {e}).write_all<double>(exposure);
    f.create_dataset("/timestamp_s", h5::DType::kFloat64, {e}).write_all<double>(stamp);
    f.close();
  }
  return out.commit();
}

RawBracket read_raw(const std::filesystem::path& path) {
  const h5::File f = h5::File::open(path);
  const std::string name = quote(path.string());
  const std::string hint = "pass a raw bracket written by cam-bracket";
  if (!f.has("schema") || f.get_string("schema") != kSchema)
    throw Error(name + " is not a raw bracket (no schema attribute \"raw/1\")", hint);
  RawBracket b;
  try {
    b.cfa = camera::parse_cfa(f.get_string("cfa"));
  } catch (const Error& e) {
    throw Error(name + ": " + e.what(), e.hint());
  }
  b.bit_depth = f.get_int32("bit_depth");
  b.camera_model = f.get_string("camera_model");
  b.camera_serial = f.get_string("camera_serial");
  b.pattern = f.get_string("pattern");
  b.retries = f.has("retries") ? f.get_int32("retries", 0) : 0;
  const h5::Dataset frames = f.dataset("/frames");
  frames.require(h5::DType::kUInt16, {0, 0, 0});
  const std::size_t e = frames.shape()[0];
  const h5::Dataset exposure = f.dataset("/exposure_s"), stamp = f.dataset("/timestamp_s");
  exposure.require(h5::DType::kFloat64, {e});
  stamp.require(h5::DType::kFloat64, {e});
  const auto ex = exposure.read_all<double>(), ts = stamp.read_all<double>();
  for (std::size_t i = 0; i < e; ++i) {
    Frame fr;
    fr.height = static_cast<int>(frames.shape()[1]);
    fr.width = static_cast<int>(frames.shape()[2]);
    fr.pixels.resize(frames.row_size());
    frames.read_rows<std::uint16_t>(i, 1, fr.pixels);
    fr.exposure_s = ex[i];
    fr.timestamp_s = ts[i];
    fr.frame_id = i;
    b.frames.push_back(std::move(fr));
  }
  if (std::string why; !b.IsValid(&why)) throw Error(name + ": " + why, hint);
  return b;
}

}  // namespace tl::acquire
