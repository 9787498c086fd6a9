#pragma once
// HDF5 files held in memory, opened through HDF5's core driver.
//
// While a MemoryImage lives, h5::File::open(name) opens its bytes instead of a file of that
// name, with every check it makes of a file on disk (empty, not HDF5, truncated, damaged).
// This is how the fuzz harnesses (tests/fuzz) feed bytes to the readers the tools use, by
// name, without a file system in between. One image per name; not thread-safe.

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace tl::h5 {

class MemoryImage {
 public:
  MemoryImage(std::filesystem::path name, std::span<const std::uint8_t> bytes);
  ~MemoryImage();
  MemoryImage(const MemoryImage&) = delete;
  MemoryImage& operator=(const MemoryImage&) = delete;

  // The image registered under `name`, or null.
  static const std::vector<std::uint8_t>* find(const std::filesystem::path& name);

 private:
  std::filesystem::path name_;
};

}  // namespace tl::h5
