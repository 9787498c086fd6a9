#include "io/exr.h"

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStdIO.h>
#include <OpenEXR/ImfStringAttribute.h>

#include <cstdint>
#include <exception>
#include <fstream>
#include <limits>
#include <set>

#include "util/error.h"

namespace tl::exr {
namespace {

// In the order they are interleaved in Image::pixels.
const std::vector<std::string>& channel_names(int channels) {
  static const std::vector<std::string> kY = {"Y"};
  static const std::vector<std::string> kRgb = {"R", "G", "B"};
  return channels == 1 ? kY : kRgb;
}

std::string join(const std::set<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
  return out.empty() ? "none" : out;
}

void validate(const fs::path& path, const Image& image) {
  const std::string what = "cannot write " + quote(path.string()) + ": ";
  if (image.channels != 1 && image.channels != 3)
    throw Error(what + "the image has " + std::to_string(image.channels) + " channels",
                "give it 1 (Y) or 3 (R, G, B)");
  if (image.width <= 0 || image.height <= 0)
    throw Error(
        what + "the image is " + std::to_string(image.width) + "x" + std::to_string(image.height),
        "give it a positive width and height");
  const std::size_t expected = std::size_t(image.width) * image.height * image.channels;
  if (image.pixels.size() != expected)
    throw Error(what + "the image has " + std::to_string(image.pixels.size()) +
                    " pixel values, not width * height * channels = " + std::to_string(expected),
                "resize pixels to width * height * channels");
}

Imf::PixelType pixel_type(const WriteOptions& opt) {
  return opt.pixel_type == PixelType::kHalf ? Imf::HALF : Imf::FLOAT;
}

Imf::Header make_header(const fs::path& path, const Image& image, const WriteOptions& opt) {
  Imf::Header header(image.width, image.height);
  header.compression() = Imf::ZIP_COMPRESSION;
  for (const std::string& name : channel_names(image.channels))
    header.channels().insert(name, Imf::Channel(pixel_type(opt)));
  const std::string what = "cannot write " + quote(path.string()) + ": ";
  for (const auto& [name, value] : image.attributes) {
    // OpenEXR would throw ArgExc or TypeExc here; say plainly what is wrong with the name.
    if (name.empty())
      throw Error(what + "an attribute has an empty name", "give every attribute a name");
    if (header.find(name) != header.end())
      throw Error(what + "attribute " + quote(name) + " is reserved by OpenEXR",
                  "rename the attribute");
    header.insert(name, Imf::StringAttribute(value));
  }
  return header;
}

// Values beyond the half range (|v| > 65504) become +-inf, the usual half conversion; callers
// that ask for half accept it, and finite-range data (normalised intensities) never hits it.
std::vector<Imath::half> to_half(const std::vector<float>& pixels) {
  return {pixels.begin(), pixels.end()};
}

void write_pixels(Imf::OStream& stream, const Image& image, const WriteOptions& opt,
                  const Imf::Header& header) {
  std::vector<Imath::half> halves;
  const bool half = opt.pixel_type == PixelType::kHalf;
  if (half) halves = to_half(image.pixels);
  const Imf::PixelType type = pixel_type(opt);
  const std::size_t value_size = half ? sizeof(Imath::half) : sizeof(float);
  const char* base = half ? reinterpret_cast<const char*>(halves.data())
                          : reinterpret_cast<const char*>(image.pixels.data());
  const std::size_t x_stride = value_size * image.channels;

  Imf::FrameBuffer fb;
  const std::vector<std::string>& names = channel_names(image.channels);
  for (int c = 0; c < image.channels; ++c)
    fb.insert(names[c], Imf::Slice::Make(type, base + c * value_size, Imath::V2i(0, 0), image.width,
                                         image.height, x_stride, x_stride * image.width));
  Imf::OutputFile file(stream, header);
  file.setFrameBuffer(fb);
  file.writePixels(image.height);
}

// The number of channels an image with these file channels has, or tl::Error.
int channel_count(const std::string& name, const Imf::ChannelList& list) {
  std::set<std::string> found;
  for (auto it = list.begin(); it != list.end(); ++it) {
    found.insert(it.name());
    if (it.channel().xSampling != 1 || it.channel().ySampling != 1)
      throw Error(name + ": channel " + quote(it.name()) + " is subsampled",
                  "store every channel at full resolution");
  }
  if (found == std::set<std::string>{"Y"}) return 1;
  if (found == std::set<std::string>{"R", "G", "B"}) return 3;
  throw Error(name + " has channels " + join(found) + ", not Y or R, G, B",
              "convert it to a one-channel (Y) or RGB image");
}

// Walks the header's attributes (name, type, 4-byte size, value; a null byte ends a header;
// a multi-part file has several, ended by an empty one) and refuses one that claims more
// bytes than the file holds. OpenEXR 3.1 believes the size and allocates and reads it, so a
// damaged 16 KB file made it spend 5 s and gigabytes before failing (found by fuzzing).
void check_header_sizes(const std::string& name, std::istream& in, std::int64_t file_size) {
  const std::string hint = "re-create it with the tool that wrote it";
  auto corrupt = [&](const std::string& why) {
    throw Error(name + ": not an OpenEXR file or it is corrupted (" + why + ")", hint);
  };
  unsigned char head[8];
  if (!in.read(reinterpret_cast<char*>(head), 8) || head[0] != 0x76 || head[1] != 0x2f ||
      head[2] != 0x31 || head[3] != 0x01)
    corrupt("no OpenEXR magic number");
  const bool multipart = head[5] & 0x10;  // version flags: bit 12 of the 4-byte field
  auto read_string = [&](const char* what) {
    std::string text;
    char c = 0;
    while (in.get(c) && c != '\0') {
      text += c;
      if (text.size() > 255) corrupt(std::string(what) + " longer than 255 bytes");
    }
    if (!in) corrupt("the header ends early");
    return text;
  };
  for (int part = 0;; ++part) {
    int attributes = 0;
    for (;; ++attributes) {
      const std::string attribute = read_string("an attribute name");
      if (attribute.empty()) break;
      read_string("an attribute type");
      unsigned char b[4];
      if (!in.read(reinterpret_cast<char*>(b), 4)) corrupt("the header ends early");
      const std::int64_t size = std::int32_t(std::uint32_t(b[0]) | std::uint32_t(b[1]) << 8 |
                                             std::uint32_t(b[2]) << 16 | std::uint32_t(b[3]) << 24);
      const std::int64_t at = in.tellg();
      if (size < 0 || at + size > file_size)
        corrupt("attribute '" + attribute + "' claims " + std::to_string(size) +
                " bytes, more than the file holds");
      in.seekg(size, std::ios::cur);
    }
    if (!multipart || attributes == 0) return;  // one header, or the empty one ending them
  }
}

Image read_open(const std::string& name, Imf::InputFile& file) {
  const Imf::Header& header = file.header();
  const int channels = channel_count(name, header.channels());
  const Imath::Box2i dw = header.dataWindow();
  const std::int64_t width = std::int64_t(dw.max.x) - dw.min.x + 1;
  const std::int64_t height = std::int64_t(dw.max.y) - dw.min.y + 1;
  if (width > std::numeric_limits<int>::max() || height > std::numeric_limits<int>::max())
    throw Error(name + ": data window " + std::to_string(width) + "x" + std::to_string(height) +
                    " is too large",
                "re-create it with the tool that wrote it");
  // A zero line offset means a chunk was never written; OpenEXR rebuilds the table by scanning
  // and may then read what is there without complaint.
  if (!file.isComplete())
    throw Error(name + " is incomplete: some scan lines are missing (was its writer interrupted?)",
                "re-create it with the tool that wrote it");

  Image image(static_cast<int>(width), static_cast<int>(height), channels);
  // The frame buffer converts HALF and UINT to float (UINT above 2^24 loses precision; such
  // files are not images this library writes, but reading them is harmless).
  Imf::FrameBuffer fb;
  const std::size_t x_stride = sizeof(float) * channels;
  const std::vector<std::string>& names = channel_names(channels);
  for (int c = 0; c < channels; ++c)
    fb.insert(names[c], Imf::Slice::Make(Imf::FLOAT, image.pixels.data() + c, dw, x_stride,
                                         x_stride * image.width));
  file.setFrameBuffer(fb);
  file.readPixels(dw.min.y, dw.max.y);

  for (auto it = header.begin(); it != header.end(); ++it)
    if (const auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute()))
      image.attributes[it.name()] = s->value();
  return image;
}

}  // namespace

io::CommitResult write(const fs::path& path, const Image& image, const WriteOptions& opt) {
  validate(path, image);
  const std::string name = quote(path.string());
  const std::string hint = "check that the disk is not full and the folder is writable";
  io::AtomicFile out(path);
  // Our own stream, because ~OutputFile writes the line offset table and swallows any error
  // doing so; the failure stays visible in the stream's state.
  std::ofstream f(out.temp_path(), std::ios::binary | std::ios::trunc);
  if (!f) throw Error("cannot create " + quote(out.temp_path().string()), hint);
  try {
    const Imf::Header header = make_header(path, image, opt);
    Imf::StdOFStream stream(f, out.temp_path().c_str());
    write_pixels(stream, image, opt, header);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error("cannot write " + name + ": " + e.what(), hint);
  }
  f.close();
  if (!f) throw Error("cannot write " + name, hint);
  return out.commit();
}

Image read(const fs::path& path) {
  const std::string name = quote(path.string());
  std::error_code ec;
  if (!fs::exists(path, ec))
    throw Error(name + " does not exist", "check the path, or run the step that makes it");
  const std::string hint = "re-create it with the tool that wrote it";
  std::ifstream in(path, std::ios::binary);
  const std::int64_t size = std::int64_t(fs::file_size(path, ec));
  if (!in || ec) throw Error("cannot read " + name, "check that it is readable");
  check_header_sizes(name, in, size);
  try {
    // The same open file for OpenEXR: what was checked is what it reads.
    in.clear();
    in.seekg(0);
    Imf::StdIFStream stream(in, path.c_str());
    Imf::InputFile file(stream);
    return read_open(name, file);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(name + ": not an OpenEXR file or it is corrupted (" + e.what() + ")", hint);
  } catch (...) {
    throw Error(name + ": not an OpenEXR file or it is corrupted (unknown error)", hint);
  }
}

}  // namespace tl::exr
