#include "io/h5.h"
#include "io/fatal_guard.h"
#include "io/h5_memory.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <system_error>
#include <utility>

#include "util/error.h"

namespace tl::h5 {
namespace {

constexpr std::size_t kChunkBytes = std::size_t{1} << 20;
constexpr std::size_t kMinCacheBytes = std::size_t{1} << 20;
// HDF5 hashes chunks into this many slots; a prime well above the chunks a cache holds keeps
// collisions (which evict) rare.
constexpr std::size_t kCacheSlots = 12421;

constexpr const char* kRecreate = "re-create it with the tool that wrote it";
constexpr const char* kCorrupt =
    "the file may be damaged; re-create it with the tool that wrote it";
constexpr const char* kRightFile = "check that this is the right file";
constexpr const char* kWritable = "check that the disk is not full and the folder is writable";
constexpr const char* kBug = "this is a bug in the tool; please report it";

// HDF5 prints its error stack to stderr unless told not to, and in a thread-safe build (as
// Debian's is) that setting belongs to each thread: hence thread_local, and calls from every
// entry point a worker thread may use first.
// HDF5's exit handler closes the files still open, and crashes (HDF5 1.10, H5F__close_cb) on
// one whose H5Fclose failed, as it does on a full disk: the process would end in SIGSEGV after
// reporting the error. Every file here is closed (or abandoned with its temporary) before the
// process ends, so the handler has nothing to do; it is turned off before HDF5 starts.
[[maybe_unused]] const bool kNoExitHandler = [] {
  H5dont_atexit();
  return true;
}();

void quiet_hdf5_errors() {
  static thread_local const bool quiet = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)quiet;
}

// The innermost entry of HDF5's error stack says why a call failed ("truncated file: eof =
// ..."); the outer ones only name the API calls it passed through. Clears the stack, which
// HDF5 1.10 leaks when a thread ends with errors on it.
std::string hdf5_reason() {
  std::string reason;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* e, void* out) -> herr_t {
        if (n == 0 && e->desc) *static_cast<std::string*>(out) = e->desc;
        return 0;
      },
      &reason);
  H5Eclear2(H5E_DEFAULT);
  // A failed system call: "file write failed: time = ..., errno = 28, error message = 'No
  // space left on device', buf = 0x..." says only its first words and the message to a user.
  const std::size_t msg = reason.find("error message = '");
  if (msg != std::string::npos) {
    const std::size_t from = msg + 17, to = reason.find('\'', from);
    const std::size_t colon = reason.find(':');
    reason = reason.substr(0, std::min(colon, msg)) + ": " +
             reason.substr(from, to == std::string::npos ? std::string::npos : to - from);
  }
  return reason;
}

[[noreturn]] void fail(const std::string& what, const std::string& hint) {
  const std::string reason = hdf5_reason();
  throw Error(reason.empty() ? what : what + " (HDF5: " + reason + ")", hint);
}

template <class R>
R check(R rc, const std::string& what, const std::string& hint) {
  if (rc < 0) fail(what, hint);
  return rc;
}

std::string range_string(std::size_t row0, std::size_t n) {
  return "[" + std::to_string(row0) + ", " + std::to_string(row0 + n) + ")";
}

// Shortest form that reads back the same: "2.5", not to_string's "2.500000".
std::string number_string(double d) {
  char buf[32];
  return std::string(buf, std::to_chars(buf, buf + sizeof buf, d).ptr);
}

std::size_t product(Shape::const_iterator begin, Shape::const_iterator end) {
  return std::accumulate(begin, end, std::size_t{1}, std::multiplies<>());
}

std::size_t dtype_size(DType t) {
  switch (t) {
    case DType::kFloat32:
      return 4;
    case DType::kFloat64:
      return 8;
    case DType::kUInt16:
      return 2;
    case DType::kUInt8:
      return 1;
    case DType::kInt32:
      return 4;
  }
  return 0;
}

// Little-endian on disk whatever the machine, so files are the same bytes everywhere.
hid_t file_type(DType t) {
  switch (t) {
    case DType::kFloat32:
      return H5T_IEEE_F32LE;
    case DType::kFloat64:
      return H5T_IEEE_F64LE;
    case DType::kUInt16:
      return H5T_STD_U16LE;
    case DType::kUInt8:
      return H5T_STD_U8LE;
    case DType::kInt32:
      return H5T_STD_I32LE;
  }
  return H5I_INVALID_HID;
}

hid_t memory_type(DType t) {
  switch (t) {
    case DType::kFloat32:
      return H5T_NATIVE_FLOAT;
    case DType::kFloat64:
      return H5T_NATIVE_DOUBLE;
    case DType::kUInt16:
      return H5T_NATIVE_UINT16;
    case DType::kUInt8:
      return H5T_NATIVE_UINT8;
    case DType::kInt32:
      return H5T_NATIVE_INT32;
  }
  return H5I_INVALID_HID;
}

std::optional<DType> dtype_from(hid_t type) {
  const std::size_t size = H5Tget_size(type);
  switch (H5Tget_class(type)) {
    case H5T_FLOAT:
      if (size == 4) return DType::kFloat32;
      if (size == 8) return DType::kFloat64;
      break;
    case H5T_INTEGER:
      if (H5Tget_sign(type) == H5T_SGN_NONE) {
        if (size == 1) return DType::kUInt8;
        if (size == 2) return DType::kUInt16;
      } else if (size == 4) {
        return DType::kInt32;
      }
      break;
    default:
      break;
  }
  return std::nullopt;
}

// "int64", "float16", "string": for messages about types we do not handle.
std::string describe_type(hid_t type) {
  const std::string bits = std::to_string(8 * H5Tget_size(type));
  switch (H5Tget_class(type)) {
    case H5T_INTEGER:
      return (H5Tget_sign(type) == H5T_SGN_NONE ? "uint" : "int") + bits;
    case H5T_FLOAT:
      return "float" + bits;
    case H5T_STRING:
      return "string";
    case H5T_ENUM:
      return "enum";
    case H5T_COMPOUND:
      return "compound";
    case H5T_ARRAY:
      return "array";
    case H5T_VLEN:
      return "variable-length sequence";
    default:
      return "an unusual HDF5 type";
  }
}

// Without timestamps the same data gives the same bytes, so make's restat sees no change.
Handle untimed(hid_t plist_class, const std::string& what) {
  Handle p(check(H5Pcreate(plist_class), what, kBug), H5Pclose);
  check(H5Pset_obj_track_times(p.get(), false), what, kBug);
  return p;
}

// Room for a few chunks, so row blocks that straddle chunk boundaries do not decompress the
// same chunk again and again. w0 = 1 evicts fully read or written chunks first, which suits
// streaming through the rows.
Handle chunk_cache(std::size_t chunk_bytes, const std::string& what) {
  Handle dapl(check(H5Pcreate(H5P_DATASET_ACCESS), what, kBug), H5Pclose);
  check(H5Pset_chunk_cache(dapl.get(), kCacheSlots, std::max(kMinCacheBytes, 4 * chunk_bytes), 1.0),
        what, kBug);
  return dapl;
}

std::size_t chunk_bytes_of(hid_t dataset, std::size_t element_size, const std::string& what) {
  Handle dcpl(check(H5Dget_create_plist(dataset), what, kCorrupt), H5Pclose);
  if (H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return 0;
  std::vector<hsize_t> dims(H5S_MAX_RANK);
  const int rank = check(H5Pget_chunk(dcpl.get(), H5S_MAX_RANK, dims.data()), what, kCorrupt);
  return std::accumulate(dims.begin(), dims.begin() + rank, element_size, std::multiplies<>());
}

std::string absolute(const std::string& name) {
  return name.starts_with('/') ? name : "/" + name;
}

bool valid_path(const std::string& path) {
  return path.size() > 1 && !path.ends_with('/') && path.find("//") == std::string::npos;
}

// Each "/a", "/a/b" of "/a/b/c" but the last.
std::vector<std::string> parent_groups(const std::string& path) {
  std::vector<std::string> groups;
  for (std::size_t slash = path.find('/', 1); slash != std::string::npos;
       slash = path.find('/', slash + 1))
    groups.push_back(path.substr(0, slash));
  return groups;
}

// H5Lexists fails, rather than saying no, when a parent group is missing: so ask about each
// parent first. A failure (say, a parent that is a dataset) also means "no such link".
bool link_exists(hid_t file, const std::string& path) {
  if (!valid_path(path)) return false;
  for (const std::string& group : parent_groups(path))
    if (H5Lexists(file, group.c_str(), H5P_DEFAULT) <= 0) return false;
  return H5Lexists(file, path.c_str(), H5P_DEFAULT) > 0;
}

void create_parent_groups(hid_t file, const std::string& path, const std::string& what) {
  // Not H5Pset_create_intermediate_group: in the 1.8 format the groups it makes carry
  // timestamps.
  Handle gcpl = untimed(H5P_GROUP_CREATE, what);
  for (const std::string& group : parent_groups(path)) {
    if (check(H5Lexists(file, group.c_str(), H5P_DEFAULT), what, kBug) > 0) continue;
    Handle g(check(H5Gcreate2(file, group.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), what,
                   kWritable),
             H5Gclose);
  }
}

Shape chunk_shape(const Shape& shape, DType dtype, std::size_t chunk_rows) {
  const std::size_t row_bytes = product(shape.begin() + 1, shape.end()) * dtype_size(dtype);
  const std::size_t rows = chunk_rows > 0 ? chunk_rows : kChunkBytes / row_bytes;
  Shape chunk = shape;
  chunk[0] = std::clamp<std::size_t>(rows, 1, shape[0]);
  return chunk;
}

// HDF5 says only "no write intent on file".
void require_writable(hid_t object, const std::string& what) {
  const Handle file(check(H5Iget_file_id(object), what, kBug), H5Fclose);
  unsigned intent = 0;
  check(H5Fget_intent(file.get(), &intent), what, kBug);
  if (!(intent & H5F_ACC_RDWR)) throw Error(what + ": the file is open read-only", kBug);
}

hid_t open_id(const Handle& file, const std::string& context) {
  if (!file) throw Error(context + " is already closed", kBug);
  return file.get();
}

// A row block as HDF5 selections: rows [row0, row0 + n) of the file, all of memory.
struct RowBlock {
  Handle memory;
  Handle file;
};

RowBlock select_rows(hid_t dataset, const Shape& shape, const std::string& context,
                     std::size_t row0, std::size_t n, std::size_t buffer_size) {
  const std::size_t rows = shape.empty() ? 1 : shape[0];
  if (row0 > rows || n > rows - row0)
    throw Error(context + ": rows " + range_string(row0, n) + " are out of range; it has " +
                    std::to_string(rows) + " rows",
                kBug);
  const std::size_t needed =
      n * product(shape.begin() + std::min<std::size_t>(1, shape.size()), shape.end());
  if (buffer_size != needed)
    throw Error(context + ": rows " + range_string(row0, n) + " hold " + std::to_string(needed) +
                    " elements but the buffer holds " + std::to_string(buffer_size),
                kBug);
  if (n == 0) return {};
  if (shape.empty()) return {Handle(H5S_ALL, nullptr), Handle(H5S_ALL, nullptr)};

  const std::string what = context + ": cannot select rows " + range_string(row0, n);
  std::vector<hsize_t> start(shape.size(), 0), count(shape.begin(), shape.end());
  start[0] = row0;
  count[0] = n;
  Handle file(check(H5Dget_space(dataset), what, kCorrupt), H5Sclose);
  check(
      H5Sselect_hyperslab(file.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
      what, kBug);
  Handle memory(
      check(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr), what, kBug),
      H5Sclose);
  return {std::move(memory), std::move(file)};
}

// Attributes ------------------------------------------------------------------------------

std::string attribute_context(const std::string& context, const std::string& name) {
  return context + " attribute " + quote(name);
}

void write_attribute(hid_t owner, const std::string& context, const std::string& name,
                     hid_t file_type, hid_t mem_type, hid_t space, const void* data) {
  quiet_hdf5_errors();
  const std::string what = context + ": cannot write attribute " + quote(name);
  require_writable(owner, what);
  // HDF5 cannot overwrite an attribute with one of another type or size; replace it instead.
  if (check(H5Aexists(owner, name.c_str()), what, kWritable) > 0)
    check(H5Adelete(owner, name.c_str()), what, kWritable);
  Handle attr(check(H5Acreate2(owner, name.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT),
                    what, kWritable),
              H5Aclose);
  // An empty array has nothing to write, and H5Awrite rejects the null pointer it comes with.
  if (data) check(H5Awrite(attr.get(), mem_type, data), what, kWritable);
}

Handle scalar_space(const std::string& what) {
  return Handle(check(H5Screate(H5S_SCALAR), what, kBug), H5Sclose);
}

Handle array_space(std::size_t n, const std::string& what) {
  const hsize_t dims[1] = {n};
  return Handle(check(H5Screate_simple(1, dims, nullptr), what, kBug), H5Sclose);
}

Handle string_type(H5T_cset_t cset, const std::string& what) {
  Handle type(check(H5Tcopy(H5T_C_S1), what, kBug), H5Tclose);
  check(H5Tset_size(type.get(), H5T_VARIABLE), what, kBug);
  check(H5Tset_cset(type.get(), cset), what, kBug);
  return type;
}

// An open attribute with its stored type and element count.
struct StoredAttribute {
  Handle attr;
  Handle type;
  std::size_t count = 0;
  std::string context;  // "'x.h5' attribute 'gain'"
};

StoredAttribute open_attribute(hid_t owner, const std::string& context, const std::string& name) {
  quiet_hdf5_errors();
  const std::string what = context + ": cannot read attribute " + quote(name);
  if (check(H5Aexists(owner, name.c_str()), what, kCorrupt) <= 0)
    throw Error(context + " has no attribute " + quote(name), kRightFile);
  StoredAttribute a;
  a.attr = Handle(check(H5Aopen(owner, name.c_str(), H5P_DEFAULT), what, kCorrupt), H5Aclose);
  a.type = Handle(check(H5Aget_type(a.attr.get()), what, kCorrupt), H5Tclose);
  Handle space(check(H5Aget_space(a.attr.get()), what, kCorrupt), H5Sclose);
  a.count =
      static_cast<std::size_t>(check(H5Sget_simple_extent_npoints(space.get()), what, kCorrupt));
  a.context = attribute_context(context, name);
  return a;
}

[[noreturn]] void wrong_kind(const StoredAttribute& a, const std::string& expected) {
  throw Error(a.context + " is of type " + describe_type(a.type.get()) + ", expected " + expected,
              kRightFile);
}

void require_one(const StoredAttribute& a) {
  if (a.count != 1)
    throw Error(a.context + " holds " + std::to_string(a.count) + " values, expected one",
                kRightFile);
}

bool is_number(const StoredAttribute& a) {
  const H5T_class_t c = H5Tget_class(a.type.get());
  return c == H5T_INTEGER || c == H5T_FLOAT;
}

template <class T>
std::vector<T> read_numbers(const StoredAttribute& a, hid_t mem_type) {
  if (!is_number(a)) wrong_kind(a, "a number");
  std::vector<T> values(a.count);
  if (a.count > 0)
    check(H5Aread(a.attr.get(), mem_type, values.data()), a.context + ": cannot read it", kCorrupt);
  return values;
}

// HDF5 would truncate 2.5 to 2 and clamp 1e300 silently; a stored float is accepted as an
// integer only when it is one.
std::vector<std::int64_t> read_integers(const StoredAttribute& a) {
  if (!is_number(a) || H5Tget_class(a.type.get()) == H5T_INTEGER)
    return read_numbers<std::int64_t>(a, H5T_NATIVE_INT64);
  std::vector<std::int64_t> ints;
  for (double d : read_numbers<double>(a, H5T_NATIVE_DOUBLE)) {
    if (d != std::trunc(d) || !(d >= -0x1p63 && d < 0x1p63))
      throw Error(a.context + " holds " + number_string(d) + ", expected an integer", kRightFile);
    ints.push_back(static_cast<std::int64_t>(d));
  }
  return ints;
}

std::string read_string(const StoredAttribute& a) {
  if (H5Tget_class(a.type.get()) != H5T_STRING) wrong_kind(a, "a string");
  require_one(a);
  const std::string what = a.context + ": cannot read it";
  if (check(H5Tis_variable_str(a.type.get()), what, kCorrupt) > 0) {
    // Same character set as stored: HDF5 converts no string between character sets.
    Handle mem = string_type(H5Tget_cset(a.type.get()), what);
    char* raw = nullptr;
    {
      // HDF5 1.10 reads it from the global heap, and a damaged heap entry crashes or hangs it
      // (io/fatal_guard.h): a clear error either way.
      const io::FatalGuard guard(a.context + ": HDF5 crashed reading it (the file is damaged)",
                                 a.context + ": HDF5 did not finish reading it in " +
                                     number_string(io::damaged_read_limit().count() / 1000.0) +
                                     " s (the file is damaged)",
                                 kRecreate, io::damaged_read_limit());
      check(H5Aread(a.attr.get(), mem.get(), &raw), what, kCorrupt);
    }
    const std::unique_ptr<char, herr_t (*)(void*)> owned(raw, H5free_memory);
    return owned ? std::string(owned.get()) : std::string();
  }
  // Fixed-length, as h5py and MATLAB may write: padded with NULs or (Fortran style) spaces.
  std::string s(H5Tget_size(a.type.get()), '\0');
  check(H5Aread(a.attr.get(), a.type.get(), s.data()), what, kCorrupt);
  s.resize(std::min(s.size(), s.find('\0')));
  if (H5Tget_strpad(a.type.get()) == H5T_STR_SPACEPAD) s.erase(s.find_last_not_of(' ') + 1);
  return s;
}

}  // namespace

const char* dtype_name(DType t) {
  switch (t) {
    case DType::kFloat32:
      return "float32";
    case DType::kFloat64:
      return "float64";
    case DType::kUInt16:
      return "uint16";
    case DType::kUInt8:
      return "uint8";
    case DType::kInt32:
      return "int32";
  }
  return "unknown";
}

std::string shape_string(const Shape& s) {
  std::string out = "[";
  for (std::size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

// Handle ----------------------------------------------------------------------------------

Handle& Handle::operator=(Handle&& o) noexcept {
  if (this != &o) {
    reset();
    id_ = std::exchange(o.id_, H5I_INVALID_HID);
    close_ = o.close_;
  }
  return *this;
}

void Handle::reset() {
  // File::close() closes its id itself to see the result; closing it again would be an error.
  if (id_ >= 0 && close_ && H5Iis_valid(id_) > 0) close_(id_);
  id_ = H5I_INVALID_HID;
}

// Attributes ------------------------------------------------------------------------------

void Attributes::set(const std::string& name, const std::string& value) {
  const std::string what = context_ + ": cannot write attribute " + quote(name);
  Handle type = string_type(H5T_CSET_UTF8, what);
  const char* data = value.c_str();
  write_attribute(owner_, context_, name, type.get(), type.get(), scalar_space(what).get(), &data);
}

void Attributes::set(const std::string& name, double value) {
  write_attribute(owner_, context_, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                  scalar_space(context_).get(), &value);
}

void Attributes::set(const std::string& name, std::int64_t value) {
  write_attribute(owner_, context_, name, H5T_STD_I64LE, H5T_NATIVE_INT64,
                  scalar_space(context_).get(), &value);
}

void Attributes::set(const std::string& name, const std::vector<double>& values) {
  write_attribute(owner_, context_, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                  array_space(values.size(), context_).get(),
                  values.empty() ? nullptr : values.data());
}

void Attributes::set(const std::string& name, const std::vector<std::int64_t>& values) {
  write_attribute(owner_, context_, name, H5T_STD_I64LE, H5T_NATIVE_INT64,
                  array_space(values.size(), context_).get(),
                  values.empty() ? nullptr : values.data());
}

bool Attributes::has(const std::string& name) const {
  quiet_hdf5_errors();
  return check(H5Aexists(owner_, name.c_str()),
               context_ + ": cannot look for attribute " + quote(name), kCorrupt) > 0;
}

std::vector<std::string> Attributes::names() const {
  quiet_hdf5_errors();
  std::vector<std::string> names;
  check(H5Aiterate2(
            owner_, H5_INDEX_NAME, H5_ITER_INC, nullptr,
            [](hid_t, const char* name, const H5A_info_t*, void* out) noexcept -> herr_t {
              try {
                static_cast<std::vector<std::string>*>(out)->emplace_back(name);
                return 0;
              } catch (...) {  // no exception may cross HDF5's C frames
                return -1;
              }
            },
            &names),
        context_ + ": cannot list its attributes", kCorrupt);
  std::ranges::sort(names);
  return names;
}

std::string Attributes::get_string(const std::string& name) const {
  return read_string(open_attribute(owner_, context_, name));
}

double Attributes::get_double(const std::string& name) const {
  const StoredAttribute a = open_attribute(owner_, context_, name);
  const std::vector<double> v = read_numbers<double>(a, H5T_NATIVE_DOUBLE);
  require_one(a);
  return v[0];
}

std::int64_t Attributes::get_int(const std::string& name) const {
  const StoredAttribute a = open_attribute(owner_, context_, name);
  const std::vector<std::int64_t> v = read_integers(a);
  require_one(a);
  return v[0];
}

namespace {
int narrow(const StoredAttribute& a, std::int64_t v, int lo, int hi) {
  if (v < lo || v > hi)
    throw Error(a.context + " holds " + std::to_string(v) + ", outside " + std::to_string(lo) +
                    ".." + std::to_string(hi),
                kRightFile);
  return static_cast<int>(v);
}
}  // namespace

int Attributes::get_int32(const std::string& name, int lo, int hi) const {
  const StoredAttribute a = open_attribute(owner_, context_, name);
  const std::vector<std::int64_t> v = read_integers(a);
  require_one(a);
  return narrow(a, v[0], lo, hi);
}

std::vector<int> Attributes::get_int32s(const std::string& name, int lo, int hi) const {
  const StoredAttribute a = open_attribute(owner_, context_, name);
  std::vector<int> out;
  for (std::int64_t v : read_integers(a)) out.push_back(narrow(a, v, lo, hi));
  return out;
}

std::vector<double> Attributes::get_doubles(const std::string& name) const {
  return read_numbers<double>(open_attribute(owner_, context_, name), H5T_NATIVE_DOUBLE);
}

std::vector<std::int64_t> Attributes::get_ints(const std::string& name) const {
  return read_integers(open_attribute(owner_, context_, name));
}

// Dataset ---------------------------------------------------------------------------------

Dataset::Dataset(Handle h, std::string file, std::string name, DType dtype, Shape shape)
    : Attributes(h.get(), quote(file) + " dataset " + quote(name)),
      handle_(std::move(h)),
      file_(std::move(file)),
      name_(std::move(name)),
      dtype_(dtype),
      shape_(std::move(shape)) {}

std::size_t Dataset::row_size() const {
  return shape_.empty() ? 1 : product(shape_.begin() + 1, shape_.end());
}

std::size_t Dataset::size() const {
  return product(shape_.begin(), shape_.end());
}

void Dataset::require(DType dtype, const Shape& shape) const {
  bool ok = dtype == dtype_ && shape.size() == shape_.size();
  for (std::size_t i = 0; ok && i < shape.size(); ++i) ok = shape[i] == 0 || shape[i] == shape_[i];
  if (ok) return;
  const bool wildcards = std::ranges::find(shape, std::size_t{0}) != shape.end();
  throw Error(context_ + " is " + dtype_name(dtype_) + " " + shape_string(shape_) + ", expected " +
                  dtype_name(dtype) + " " + shape_string(shape) + (wildcards ? " (0 = any)" : ""),
              kRightFile);
}

template <class T>
void Dataset::read_rows(std::size_t row0, std::size_t n, std::span<T> out) const {
  quiet_hdf5_errors();
  const RowBlock block = select_rows(handle_.get(), shape_, context_, row0, n, out.size());
  if (n == 0) return;
  check(H5Dread(handle_.get(), memory_type(dtype_of<T>()), block.memory.get(), block.file.get(),
                H5P_DEFAULT, out.data()),
        context_ + ": cannot read rows " + range_string(row0, n), kCorrupt);
}

template <class T>
void Dataset::write_rows(std::size_t row0, std::size_t n, std::span<const T> in) {
  quiet_hdf5_errors();
  const RowBlock block = select_rows(handle_.get(), shape_, context_, row0, n, in.size());
  if (n == 0) return;
  const std::string what = context_ + ": cannot write rows " + range_string(row0, n);
  require_writable(handle_.get(), what);
  check(H5Dwrite(handle_.get(), memory_type(dtype_of<T>()), block.memory.get(), block.file.get(),
                 H5P_DEFAULT, in.data()),
        what, kWritable);
}

template void Dataset::read_rows<float>(std::size_t, std::size_t, std::span<float>) const;
template void Dataset::read_rows<double>(std::size_t, std::size_t, std::span<double>) const;
template void Dataset::read_rows<std::uint16_t>(std::size_t, std::size_t,
                                                std::span<std::uint16_t>) const;
template void Dataset::read_rows<std::uint8_t>(std::size_t, std::size_t,
                                               std::span<std::uint8_t>) const;
template void Dataset::read_rows<std::int32_t>(std::size_t, std::size_t,
                                               std::span<std::int32_t>) const;
template void Dataset::write_rows<float>(std::size_t, std::size_t, std::span<const float>);
template void Dataset::write_rows<double>(std::size_t, std::size_t, std::span<const double>);
template void Dataset::write_rows<std::uint16_t>(std::size_t, std::size_t,
                                                 std::span<const std::uint16_t>);
template void Dataset::write_rows<std::uint8_t>(std::size_t, std::size_t,
                                                std::span<const std::uint8_t>);
template void Dataset::write_rows<std::int32_t>(std::size_t, std::size_t,
                                                std::span<const std::int32_t>);

// File ------------------------------------------------------------------------------------

File::File(Handle h, fs::path path, const fs::path& shown)
    : Attributes(h.get(), quote((shown.empty() ? path : shown).string())),
      handle_(std::move(h)),
      path_(std::move(path)) {}

File File::create(const fs::path& path, const fs::path& shown) {
  quiet_hdf5_errors();
  const std::string what = "cannot create " + quote((shown.empty() ? path : shown).string());
  // The root group is made from the file creation list, which is a group creation list too.
  Handle fcpl = untimed(H5P_FILE_CREATE, what);
  // The 1.8 format checksums its metadata, so damage is reported instead of misread, and
  // holds attributes over 64 KiB; every HDF5 reader of the last decade understands it.
  Handle fapl(check(H5Pcreate(H5P_FILE_ACCESS), what, kBug), H5Pclose);
  check(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18), what, kBug);
  Handle file(check(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()), what,
                    "check that the folder exists and is writable"),
              H5Fclose);
  return File(std::move(file), path, shown);
}

namespace {

std::map<fs::path, std::vector<std::uint8_t>>& memory_images() {
  static std::map<fs::path, std::vector<std::uint8_t>> images;
  return images;
}

// HDF5's signature, which a file holds at offset 0, 512, 1024, 2048, ... (a user block may
// come first): H5Fis_hdf5 for an image in memory.
bool has_hdf5_signature(const std::vector<std::uint8_t>& bytes) {
  static constexpr std::uint8_t kSignature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  for (std::size_t at = 0; at + 8 <= bytes.size(); at = at ? 2 * at : 512)
    if (std::equal(kSignature, kSignature + 8, bytes.begin() + std::ptrdiff_t(at))) return true;
  return false;
}

}  // namespace

MemoryImage::MemoryImage(fs::path name, std::span<const std::uint8_t> bytes)
    : name_(std::move(name)) {
  memory_images()[name_].assign(bytes.begin(), bytes.end());
}
MemoryImage::~MemoryImage() { memory_images().erase(name_); }
const std::vector<std::uint8_t>* MemoryImage::find(const fs::path& name) {
  const auto it = memory_images().find(name);
  return it == memory_images().end() ? nullptr : &it->second;
}

File File::open(const fs::path& path) {
  quiet_hdf5_errors();
  const std::string name = quote(path.string());
  const std::vector<std::uint8_t>* image = MemoryImage::find(path);
  Handle fapl;
  if (image) {
    if (image->empty()) throw Error(name + " is empty (0 bytes), not an HDF5 file", kRecreate);
    if (!has_hdf5_signature(*image)) throw Error(name + " is not an HDF5 file", kRightFile);
    fapl = Handle(check(H5Pcreate(H5P_FILE_ACCESS), "cannot read " + name, kBug), H5Pclose);
    check(H5Pset_fapl_core(fapl.get(), 1 << 16, false), "cannot read " + name, kBug);
    check(H5Pset_file_image(fapl.get(), const_cast<std::uint8_t*>(image->data()), image->size()),
          "cannot read " + name, kBug);
  } else {
    std::error_code ec;
    const fs::file_status status = fs::status(path, ec);
    if (!fs::exists(status)) throw Error(name + " does not exist", "check the path");
    if (fs::is_directory(status))
      throw Error(name + " is a folder, not an HDF5 file", "check the path");
    if (fs::is_regular_file(status) && fs::file_size(path, ec) == 0 && !ec)
      throw Error(name + " is empty (0 bytes), not an HDF5 file", kRecreate);
    const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
    if (is_hdf5 < 0) fail("cannot read " + name, "check that it is readable");
    if (is_hdf5 == 0) throw Error(name + " is not an HDF5 file", kRightFile);
  }
  const hid_t id =
      H5Fopen(path.c_str(), H5F_ACC_RDONLY, image ? fapl.get() : hid_t(H5P_DEFAULT));
  if (id < 0) {
    // HDF5 compares the file's size with the end the superblock records, so a file cut short
    // fails here, before any data is read.
    const std::string reason = hdf5_reason();
    if (reason.starts_with("truncated file"))
      throw Error(name + " is truncated (HDF5: " + reason + ")",
                  "it was not written completely; " + std::string(kRecreate));
    fail(name + " is an HDF5 file but it is damaged", kRecreate);
  }
  return File(Handle(id, H5Fclose), path);
}

bool File::has_dataset(const std::string& dataset) const {
  const hid_t file = open_id(handle_, context_);
  const std::string path = absolute(dataset);
  // A dangling soft link exists as a link but leads to no object.
  if (!link_exists(file, path) || H5Oexists_by_name(file, path.c_str(), H5P_DEFAULT) <= 0)
    return false;
  // An object that is there but will not open is damage, not absence.
  const Handle object(check(H5Oopen(file, path.c_str(), H5P_DEFAULT),
                            context_ + ": cannot open " + quote(path), kCorrupt),
                      H5Oclose);
  return H5Iget_type(object.get()) == H5I_DATASET;
}

std::vector<std::string> File::datasets() const {
  quiet_hdf5_errors();
  const hid_t file = open_id(handle_, context_);
  std::vector<std::string> found;
  // H5Lvisit rather than H5Ovisit: H5Ovisit's object info changed between 1.10 and 1.12,
  // while the link type, all this reads, is in every version of H5L_info_t. An object that
  // will not open stops the walk: damage, reported below.
  check(
      H5Lvisit(
          file, H5_INDEX_NAME, H5_ITER_INC,
          [](hid_t group, const char* name, const H5L_info_t* info, void* out) noexcept -> herr_t {
            if (info->type != H5L_TYPE_HARD) return 0;
            const hid_t object = H5Oopen(group, name, H5P_DEFAULT);
            if (object < 0) return -1;
            const bool dataset = H5Iget_type(object) == H5I_DATASET;
            H5Oclose(object);
            try {  // no exception may cross HDF5's C frames
              if (dataset) static_cast<std::vector<std::string>*>(out)->push_back(absolute(name));
              return 0;
            } catch (...) {
              return -1;
            }
          },
          &found),
      context_ + ": cannot list its datasets", kCorrupt);
  std::ranges::sort(found);
  return found;
}

Dataset File::create_dataset(const std::string& name, DType dtype, const Shape& shape,
                             const DatasetOptions& opt) {
  quiet_hdf5_errors();
  const hid_t file = open_id(handle_, context_);
  const std::string path = absolute(name);
  const std::string what = context_ + ": cannot create dataset " + quote(path);
  if (!valid_path(path)) throw Error(what + ": that is not a valid dataset name", kBug);
  if (shape.empty() || shape.size() > H5S_MAX_RANK)
    throw Error(what + " of shape " + shape_string(shape) + ": it needs 1 to " +
                    std::to_string(H5S_MAX_RANK) + " dimensions",
                kBug);
  if (std::ranges::find(shape, std::size_t{0}) != shape.end())
    throw Error(what + " of shape " + shape_string(shape) + ": every extent must be at least 1",
                kBug);
  if (opt.deflate < 0 || opt.deflate > 9)
    throw Error(what + ": deflate level " + std::to_string(opt.deflate) + " is not 0..9", kBug);
  require_writable(file, what);
  if (link_exists(file, path)) throw Error(context_ + " already has " + quote(path), kBug);

  create_parent_groups(file, path, what);
  const Shape chunk = chunk_shape(shape, dtype, opt.chunk_rows);
  const std::vector<hsize_t> dims(shape.begin(), shape.end()),
      chunk_dims(chunk.begin(), chunk.end());
  const int rank = static_cast<int>(dims.size());
  Handle dcpl = untimed(H5P_DATASET_CREATE, what);
  check(H5Pset_chunk(dcpl.get(), rank, chunk_dims.data()), what, kBug);
  if (opt.deflate > 0) {
    // Grouping the bytes of each element by significance first compresses numbers far better.
    check(H5Pset_shuffle(dcpl.get()), what, kBug);
    check(H5Pset_deflate(dcpl.get(), static_cast<unsigned>(opt.deflate)), what, kBug);
  }
  const Handle dapl = chunk_cache(product(chunk.begin(), chunk.end()) * dtype_size(dtype), what);
  const Handle space(check(H5Screate_simple(rank, dims.data(), nullptr), what, kBug), H5Sclose);
  Handle d(check(H5Dcreate2(file, path.c_str(), file_type(dtype), space.get(), H5P_DEFAULT,
                            dcpl.get(), dapl.get()),
                 what, kWritable),
           H5Dclose);
  return Dataset(std::move(d), path_.string(), path, dtype, shape);
}

Dataset File::dataset(const std::string& name) const {
  quiet_hdf5_errors();
  const hid_t file = open_id(handle_, context_);
  const std::string path = absolute(name);
  if (!has_dataset(path)) throw Error(context_ + " has no dataset " + quote(path), kRightFile);
  const std::string context = context_ + " dataset " + quote(path);
  const std::string what = context + ": cannot open it";

  // The chunk cache is sized when a dataset is first opened, from its chunk shape, which is
  // only known once it is open: so look at it first, and close it before opening it for real.
  DType dtype;
  Shape shape;
  std::size_t chunk_bytes = 0;
  {
    const Handle probe(check(H5Dopen2(file, path.c_str(), H5P_DEFAULT), what, kCorrupt), H5Dclose);
    const Handle type(check(H5Dget_type(probe.get()), what, kCorrupt), H5Tclose);
    const std::optional<DType> t = dtype_from(type.get());
    if (!t)
      throw Error(
          context + " holds " + describe_type(type.get()) + " elements, which are not supported",
          "store float32, float64, uint16, uint8 or int32");
    dtype = *t;
    const Handle space(check(H5Dget_space(probe.get()), what, kCorrupt), H5Sclose);
    const int rank = check(H5Sget_simple_extent_ndims(space.get()), what, kCorrupt);
    std::vector<hsize_t> dims(rank);
    check(H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr), what, kCorrupt);
    shape.assign(dims.begin(), dims.end());
    chunk_bytes = chunk_bytes_of(probe.get(), dtype_size(dtype), what);
  }
  Handle d(
      check(H5Dopen2(file, path.c_str(), chunk_cache(chunk_bytes, what).get()), what, kCorrupt),
      H5Dclose);
  return Dataset(std::move(d), path_.string(), path, dtype, std::move(shape));
}

void File::close() {
  if (!handle_) return;
  const std::string what = "cannot finish writing " + context_;
  // With datasets still open HDF5 keeps the file open past H5Fclose; flushing makes sure
  // everything written so far is on disk now, and reports failures now.
  check(H5Fflush(handle_.get(), H5F_SCOPE_LOCAL), what, kWritable);
  check(H5Fclose(handle_.get()), what, kWritable);
  handle_.reset();
}

}  // namespace tl::h5
