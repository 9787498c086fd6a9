#pragma once
// HDF5 behind small RAII wrappers.
//
// Files, datasets and attributes are owned handles: closed when they go out of scope. Every
// failure throws tl::Error naming the file and the dataset or attribute, with a hint; the
// HDF5 library's own error printing is switched off. Datasets are N-d with a fixed element
// type (float32, float64, uint16, uint8, int32), chunked by rows (the first dimension) and
// deflate-compressed, so tools read and write them in row blocks (hyperslabs) and stream data
// larger than memory. Object timestamps are off, so the same data gives the same bytes.
//
// Writing is meant to go through io::AtomicFile: create the File at its temp_path(), close
// it (let it go out of scope), then commit().

#include <hdf5.h>

#include <cstdint>
#include <filesystem>
#include <limits>
#include <span>
#include <string>
#include <vector>

namespace tl::h5 {

namespace fs = std::filesystem;

enum class DType { kFloat32, kFloat64, kUInt16, kUInt8, kInt32 };

// "float32", "float64", "uint16", "uint8", "int32" (the names manifests use).
const char* dtype_name(DType t);

template <class T>
constexpr DType dtype_of();
template <> constexpr DType dtype_of<float>() { return DType::kFloat32; }
template <> constexpr DType dtype_of<double>() { return DType::kFloat64; }
template <> constexpr DType dtype_of<std::uint16_t>() { return DType::kUInt16; }
template <> constexpr DType dtype_of<std::uint8_t>() { return DType::kUInt8; }
template <> constexpr DType dtype_of<std::int32_t>() { return DType::kInt32; }

using Shape = std::vector<std::size_t>;

// "[128, 128, 39, 39, 3]".
std::string shape_string(const Shape& s);

// Owns one hid_t and closes it with the matching H5*close. Move-only.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer close) : id_(id), close_(close) {}
  ~Handle() { reset(); }
  Handle(Handle&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = H5I_INVALID_HID; }
  Handle& operator=(Handle&& o) noexcept;
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  explicit operator bool() const { return id_ >= 0; }
  void reset();

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer close_ = nullptr;
};

// Attribute access shared by files (root group) and datasets. Scalars and 1-d arrays of
// float64 or int64, and variable-length UTF-8 strings. Reading converts any numeric type.
class Attributes {
 public:
  void set(const std::string& name, const std::string& value);
  void set(const std::string& name, const char* value) { set(name, std::string(value)); }
  void set(const std::string& name, double value);
  void set(const std::string& name, std::int64_t value);
  void set(const std::string& name, int value) { set(name, static_cast<std::int64_t>(value)); }
  void set(const std::string& name, const std::vector<double>& values);
  void set(const std::string& name, const std::vector<std::int64_t>& values);

  bool has(const std::string& name) const;
  // Names of every attribute, sorted. Throws tl::Error when they cannot be read (damage).
  std::vector<std::string> names() const;
  // Each throws tl::Error when the attribute is missing or of another kind.
  std::string get_string(const std::string& name) const;
  double get_double(const std::string& name) const;
  std::int64_t get_int(const std::string& name) const;
  std::vector<double> get_doubles(const std::string& name) const;
  std::vector<std::int64_t> get_ints(const std::string& name) const;
  // The same, checked to lie in [lo, hi] (by default, to fit an int) before they are narrowed:
  // a value outside throws tl::Error that quotes it and the range, so that a width of 2^40
  // is reported as itself and not as the int it would wrap to.
  int get_int32(const std::string& name, int lo = std::numeric_limits<int>::min(),
                int hi = std::numeric_limits<int>::max()) const;
  std::vector<int> get_int32s(const std::string& name, int lo = std::numeric_limits<int>::min(),
                              int hi = std::numeric_limits<int>::max()) const;

 protected:
  Attributes(hid_t owner, std::string context) : owner_(owner), context_(std::move(context)) {}
  hid_t owner_ = H5I_INVALID_HID;
  std::string context_;  // "'file.h5'" or "'file.h5' dataset '/x'", for messages
};

struct DatasetOptions {
  std::size_t chunk_rows = 0;  // rows per chunk; 0 picks about 1 MiB per chunk
  int deflate = 4;             // 0 = no compression, 1..9
};

class Dataset : public Attributes {
 public:
  const std::string& name() const { return name_; }
  DType dtype() const { return dtype_; }
  const Shape& shape() const { return shape_; }
  std::size_t rows() const { return shape_.empty() ? 1 : shape_[0]; }
  // Elements in one row (product of all dimensions but the first).
  std::size_t row_size() const;
  std::size_t size() const;  // all elements

  // Throws tl::Error (naming file, dataset, expected and actual) when the element type or
  // the rank/shape differ. In `shape`, 0 means "any extent".
  void require(DType dtype, const Shape& shape) const;

  // Rows [row0, row0 + n): `out.size()` must be n * row_size(). The element type T is
  // converted from the stored type by HDF5 when they differ.
  template <class T>
  void read_rows(std::size_t row0, std::size_t n, std::span<T> out) const;
  template <class T>
  void write_rows(std::size_t row0, std::size_t n, std::span<const T> in);

  template <class T>
  std::vector<T> read_all() const {
    std::vector<T> v(size());
    read_rows<T>(0, rows(), std::span<T>(v));
    return v;
  }
  template <class T>
  void write_all(std::span<const T> in) {
    write_rows<T>(0, rows(), in);
  }

 private:
  friend class File;
  Dataset(Handle h, std::string file, std::string name, DType dtype, Shape shape);
  Handle handle_;
  std::string file_;
  std::string name_;
  DType dtype_;
  Shape shape_;
};

class File : public Attributes {
 public:
  // Creates (truncating) a file for writing. Throws tl::Error when it cannot.
  // `shown`, when given, is the name messages use: the destination a temporary stands for.
  static File create(const fs::path& path, const fs::path& shown = {});
  // Opens an existing file read-only. Throws tl::Error naming the file for a missing,
  // non-HDF5, corrupted or truncated file.
  static File open(const fs::path& path);

  const fs::path& path() const { return path_; }

  bool has_dataset(const std::string& dataset) const;
  // Absolute paths ("/a/b") of every dataset in every group, sorted. Follows hard links only,
  // so a dataset linked twice is listed under both names. Throws tl::Error for damage.
  std::vector<std::string> datasets() const;
  // Creates a chunked, compressed dataset; intermediate groups in `name` are created.
  Dataset create_dataset(const std::string& name, DType dtype, const Shape& shape,
                         const DatasetOptions& opt = {});
  // Opens a dataset; throws tl::Error naming file and dataset when missing.
  Dataset dataset(const std::string& name) const;

  // Flushes and closes; further use is an error. Called by the destructor too, but only
  // close() reports failures.
  void close();

 private:
  File(Handle h, fs::path path, const fs::path& shown = {});
  Handle handle_;
  fs::path path_;
};

}  // namespace tl::h5
