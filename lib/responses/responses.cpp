#include "responses/responses.h"

#include <cmath>
#include <limits>

#include "util/error.h"

namespace tl::responses {
namespace {

constexpr const char* kSchema = "responses/1";

h5::Shape responses_shape(const Info& i) {
  return {std::size_t(i.height), std::size_t(i.width), std::size_t(i.kernel_size),
          std::size_t(i.kernel_size), 3};
}

}  // namespace

bool Info::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (width < 1 || height < 1)
    return fail("the sample grid must have at least one point, got " + std::to_string(width) +
                "x" + std::to_string(height));
  if (kernel_size < 1 || kernel_size % 2 == 0)
    return fail("kernel size must be odd and at least 1, got " + std::to_string(kernel_size));
  if (roi.w != width || roi.h != height)
    return fail("ROI " + to_string(roi) + " does not match the " + std::to_string(width) + "x" +
                std::to_string(height) + " sample grid");
  if (!(pixel_pitch_mm > 0) || !std::isfinite(pixel_pitch_mm))
    return fail("pixel pitch must be a positive number of mm");
  for (double w : white_balance)
    if (!(w > 0) || !std::isfinite(w)) return fail("white balance gains must be positive");
  return true;
}

void write_info(h5::File& file, const Info& info) {
  file.set("width", info.width);
  file.set("height", info.height);
  file.set("kernel_size", info.kernel_size);
  file.set("roi", std::vector<std::int64_t>{info.roi.x, info.roi.y, info.roi.w, info.roi.h});
  file.set("pixel_pitch_mm", info.pixel_pitch_mm);
  file.set("white_balance", std::vector<double>(info.white_balance.begin(), info.white_balance.end()));
}

Info read_info(const h5::File& file, const std::string& name, const std::string& hint,
               bool white_balance_optional) {
  Info in;
  in.width = file.get_int32("width");
  in.height = file.get_int32("height");
  in.kernel_size = file.get_int32("kernel_size");
  const auto roi = file.get_int32s("roi");
  if (roi.size() != 4) throw Error(name + ": attribute 'roi' must hold 4 numbers", hint);
  in.roi = {roi[0], roi[1], roi[2], roi[3]};
  in.pixel_pitch_mm = file.get_double("pixel_pitch_mm");
  if (!white_balance_optional || file.has("white_balance")) {
    const auto wb = file.get_doubles("white_balance");
    if (wb.size() != 3) throw Error(name + ": attribute 'white_balance' must hold 3 numbers", hint);
    for (int c = 0; c < 3; ++c) in.white_balance[c] = wb[c];
  }
  if (std::string why; !in.IsValid(&why)) throw Error(name + ": " + why, hint);
  return in;
}

Writer::Writer(const fs::path& path, const Info& info) : info_(info), out_(path) {
  if (std::string why; !info.IsValid(&why))
    throw Error("cannot write " + quote(path.string()) + ": " + why);
  file_ = std::make_unique<h5::File>(h5::File::create(out_.temp_path(), out_.destination()));
  file_->set("schema", kSchema);
  write_info(*file_, info);
  // Chunks of one grid row, not compressed: responses are smooth-but-dense floats that deflate
  // shrinks by only 22% (299 -> 231 MB for the paper-size marble) while doubling the time to
  // write them (bench/truth: 7.5 s uncompressed, 16.8 s at level 1, on 2 busy cores).
  h5::DatasetOptions one_row;
  one_row.chunk_rows = 1;
  one_row.deflate = 0;
  responses_ = std::make_unique<h5::Dataset>(
      file_->create_dataset("/responses", h5::DType::kFloat32, responses_shape(info), one_row));
  responses_->set("units", "fraction of the light entering at xi that leaves at xo");
  responses_->set("layout", "[y][x][dy + K/2][dx + K/2][rgb]");
  valid_ = std::make_unique<h5::Dataset>(file_->create_dataset(
      "/valid", h5::DType::kUInt8, {std::size_t(info.height), std::size_t(info.width)}));
  energy_ = std::make_unique<h5::Dataset>(file_->create_dataset(
      "/energy", h5::DType::kFloat32, {std::size_t(info.height), std::size_t(info.width), 3}));
  written_.assign(info.height, false);
}

void Writer::write_rows(int y0, int n, std::span<const float> responses,
                        std::span<const std::uint8_t> valid) {
  if (y0 < 0 || n < 0 || y0 + n > info_.height)
    throw Error("internal: responses rows [" + std::to_string(y0) + ", " + std::to_string(y0 + n) +
                ") outside the grid of " + std::to_string(info_.height) + " rows");
  const std::size_t row = info_.row_floats();
  if (responses.size() != row * n || valid.size() != std::size_t(info_.width) * n)
    throw Error("internal: responses row block of the wrong size");
  std::vector<float> energy(std::size_t(n) * info_.width * 3, 0.0f);
  const std::size_t win = info_.window();
  for (std::size_t p = 0; p < std::size_t(n) * info_.width; ++p) {
    double e[3] = {0, 0, 0};
    const float* r = responses.data() + p * win * 3;
    for (std::size_t k = 0; k < win; ++k)
      for (int c = 0; c < 3; ++c) e[c] += r[k * 3 + c];
    for (int c = 0; c < 3; ++c) energy[p * 3 + c] = static_cast<float>(e[c]);
  }
  responses_->write_rows<float>(y0, n, responses);
  valid_->write_rows<std::uint8_t>(y0, n, valid);
  energy_->write_rows<float>(y0, n, energy);
  for (int y = y0; y < y0 + n; ++y) written_[y] = true;
}

io::CommitResult Writer::commit() {
  for (int y = 0; y < info_.height; ++y)
    if (!written_[y])
      throw Error("internal: responses row " + std::to_string(y) + " was never written");
  responses_.reset();
  valid_.reset();
  energy_.reset();
  file_->close();
  file_.reset();
  return out_.commit();
}

Reader::Reader(const fs::path& path) : path_(path), file_(h5::File::open(path)) {
  const std::string name = quote(path.string());
  const std::string hint = "pass a responses.h5 written by extract-responses or rig-sim truth";
  if (!file_.has("schema") || file_.get_string("schema") != kSchema)
    throw Error(name + " is not a responses file (no schema attribute \"responses/1\")", hint);
  info_ = read_info(file_, name, hint);
  file_.dataset("/responses").require(h5::DType::kFloat32, responses_shape(info_));
  file_.dataset("/valid").require(h5::DType::kUInt8,
                                  {std::size_t(info_.height), std::size_t(info_.width)});
  file_.dataset("/energy").require(h5::DType::kFloat32,
                                   {std::size_t(info_.height), std::size_t(info_.width), 3});
}

void Reader::read_rows(int y0, int n, std::span<float> out) const {
  file_.dataset("/responses").read_rows<float>(y0, n, out);
  // One branch-free pass first (it vectorises; NaN fails both comparisons): nmf streams the
  // file through here once per iteration, and the search below is 3x slower per element.
  int bad = 0;
  const float* v = out.data();
#pragma omp simd reduction(| : bad)
  for (std::size_t i = 0; i < out.size(); ++i)
    bad |= !(v[i] >= 0.0f) | !(v[i] <= std::numeric_limits<float>::max());
  if (!bad) return;
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (std::isfinite(out[i]) && out[i] >= 0) continue;
    const std::size_t per_point = info_.window() * 3;
    const std::size_t point = i / per_point;
    const int y = y0 + static_cast<int>(point / info_.width);
    const int x = static_cast<int>(point % info_.width);
    throw Error(quote(path_.string()) + ": response at (" + std::to_string(x) + ", " +
                    std::to_string(y) + ") holds " +
                    (std::isnan(out[i]) ? std::string("NaN")
                     : std::isinf(out[i]) ? std::string("Inf")
                                          : "a negative value (" + std::to_string(out[i]) + ")"),
                "responses must be finite and non-negative; re-create the file");
  }
}

std::vector<std::uint8_t> Reader::valid() const {
  return file_.dataset("/valid").read_all<std::uint8_t>();
}

std::vector<float> Reader::energy() const { return file_.dataset("/energy").read_all<float>(); }

}  // namespace tl::responses
