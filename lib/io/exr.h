#pragma once
// OpenEXR 3 images: one channel (`Y`) or RGB, float32 or half, with string attributes.
//
// Pixels are float32 in memory whatever the file stores, interleaved (RGBRGB...), row-major,
// top row first. Reading a file with other channels, a missing or corrupted file, or one cut
// short throws tl::Error naming the file. Writing goes through io::AtomicFile (atomic, restat).

#include <cstddef>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "io/atomic.h"

namespace tl::exr {

namespace fs = std::filesystem;

struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;  // 1 (Y) or 3 (R, G, B)
  std::vector<float> pixels;  // width * height * channels
  std::map<std::string, std::string> attributes;  // string attributes, e.g. "cfa" -> "RGGB"

  Image() = default;
  Image(int w, int h, int c) : width(w), height(h), channels(c), pixels(std::size_t(w) * h * c) {}
  float& at(int x, int y, int c = 0) { return pixels[(std::size_t(y) * width + x) * channels + c]; }
  float at(int x, int y, int c = 0) const {
    return pixels[(std::size_t(y) * width + x) * channels + c];
  }
};

enum class PixelType { kFloat, kHalf };

struct WriteOptions {
  PixelType pixel_type = PixelType::kFloat;
};

// Throws tl::Error for an invalid image (channels not 1 or 3, size mismatch) or a failed write.
io::CommitResult write(const fs::path& path, const Image& image, const WriteOptions& opt = {});

Image read(const fs::path& path);

}  // namespace tl::exr
