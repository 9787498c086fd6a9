#include "acquire/aravis_camera.h"

#include <arv.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

namespace tl::acquire {
namespace {

// A GError the Aravis call fills in; freed on scope exit.
class GErr {
 public:
  GErr() = default;
  GErr(const GErr&) = delete;
  GErr& operator=(const GErr&) = delete;
  ~GErr() { g_clear_error(&e_); }
  GError** out() {
    g_clear_error(&e_);
    return &e_;
  }
  explicit operator bool() const { return e_ != nullptr; }
  std::string message() const { return e_ ? e_->message : "unknown error"; }
  // True for a command that never got through (as opposed to one the camera refused).
  bool unanswered() const {
    if (!e_ || e_->domain != ARV_DEVICE_ERROR) return false;
    switch (e_->code) {
      case ARV_DEVICE_ERROR_NOT_CONNECTED:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR:
      case ARV_DEVICE_ERROR_TRANSFER_ERROR:
      case ARV_DEVICE_ERROR_TIMEOUT:
        return true;
      default:
        return false;
    }
  }

 private:
  GError* e_ = nullptr;
};

template <class T>
struct GObjectUnref {
  void operator()(T* p) const { g_object_unref(p); }
};
template <class T>
using GPtr = std::unique_ptr<T, GObjectUnref<T>>;

// What a pixel format means for the raw data: mosaic layout and significant bits.
struct Layout {
  ArvPixelFormat format;
  camera::Cfa cfa;
  int bits;
};

// Unpacked formats only: one pixel per 1 or 2 bytes. Packed 10/12-bit formats are refused
// rather than unpacked by hand.
constexpr Layout kLayouts[] = {
    {ARV_PIXEL_FORMAT_MONO_8, camera::Cfa::kMono, 8},       {ARV_PIXEL_FORMAT_MONO_10, camera::Cfa::kMono, 10},
    {ARV_PIXEL_FORMAT_MONO_12, camera::Cfa::kMono, 12},     {ARV_PIXEL_FORMAT_MONO_16, camera::Cfa::kMono, 16},
    {ARV_PIXEL_FORMAT_BAYER_RG_8, camera::Cfa::kRGGB, 8},   {ARV_PIXEL_FORMAT_BAYER_BG_8, camera::Cfa::kBGGR, 8},
    {ARV_PIXEL_FORMAT_BAYER_GR_8, camera::Cfa::kGRBG, 8},   {ARV_PIXEL_FORMAT_BAYER_GB_8, camera::Cfa::kGBRG, 8},
    {ARV_PIXEL_FORMAT_BAYER_RG_10, camera::Cfa::kRGGB, 10}, {ARV_PIXEL_FORMAT_BAYER_BG_10, camera::Cfa::kBGGR, 10},
    {ARV_PIXEL_FORMAT_BAYER_GR_10, camera::Cfa::kGRBG, 10}, {ARV_PIXEL_FORMAT_BAYER_GB_10, camera::Cfa::kGBRG, 10},
    {ARV_PIXEL_FORMAT_BAYER_RG_12, camera::Cfa::kRGGB, 12}, {ARV_PIXEL_FORMAT_BAYER_BG_12, camera::Cfa::kBGGR, 12},
    {ARV_PIXEL_FORMAT_BAYER_GR_12, camera::Cfa::kGRBG, 12}, {ARV_PIXEL_FORMAT_BAYER_GB_12, camera::Cfa::kGBRG, 12},
    {ARV_PIXEL_FORMAT_BAYER_RG_16, camera::Cfa::kRGGB, 16}, {ARV_PIXEL_FORMAT_BAYER_BG_16, camera::Cfa::kBGGR, 16},
    {ARV_PIXEL_FORMAT_BAYER_GR_16, camera::Cfa::kGRBG, 16}, {ARV_PIXEL_FORMAT_BAYER_GB_16, camera::Cfa::kGBRG, 16},
};

const Layout* find_layout(ArvPixelFormat f) {
  for (const Layout& l : kLayouts)
    if (l.format == f) return &l;
  return nullptr;
}

int bytes_per_pixel(const Layout& l) {
  return l.bits > 8 ? 2 : 1;
}

std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", s);
  return buf;
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& s : items) out += (out.empty() ? "" : ", ") + s;
  return out;
}

const char* kUnreachableHint =
    "check that the camera is powered and its cable connected, and that no other program "
    "(arv-viewer, a vendor tool) has taken control of it";

}  // namespace

bool AravisOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (!roi.empty() && (roi.x < 0 || roi.y < 0))
    return fail("the ROI offset must not be negative, got " + to_string(roi));
  if ((roi.w != 0 || roi.h != 0) && roi.empty())
    return fail("the ROI must have a positive width and height, got " + to_string(roi));
  if (stream_buffers < 2 || stream_buffers > 64)
    return fail("stream buffers must be between 2 and 64, got " + std::to_string(stream_buffers));
  if (!(timeout_margin_s > 0) || !std::isfinite(timeout_margin_s))
    return fail("the timeout margin must be a positive number of seconds");
  if (gain && !std::isfinite(*gain)) return fail("the gain must be a finite number");
  return true;
}

std::vector<AravisDeviceInfo> list_aravis_devices() {
  arv_update_device_list();
  std::vector<AravisDeviceInfo> out;
  auto text = [](const char* s) { return std::string(s ? s : ""); };
  for (unsigned i = 0, n = arv_get_n_devices(); i < n; ++i)
    out.push_back({text(arv_get_device_id(i)), text(arv_get_device_vendor(i)),
                   text(arv_get_device_model(i)), text(arv_get_device_serial_nbr(i)),
                   text(arv_get_device_address(i)), text(arv_get_device_physical_id(i)),
                   text(arv_get_device_protocol(i))});
  return out;
}

const char* aravis_buffer_status_name(int status) {
  switch (status) {
    case ARV_BUFFER_STATUS_SUCCESS:
      return "SUCCESS";
    case ARV_BUFFER_STATUS_CLEARED:
      return "CLEARED";
    case ARV_BUFFER_STATUS_TIMEOUT:
      return "TIMEOUT";
    case ARV_BUFFER_STATUS_MISSING_PACKETS:
      return "MISSING_PACKETS";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID:
      return "WRONG_PACKET_ID";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH:
      return "SIZE_MISMATCH";
    case ARV_BUFFER_STATUS_FILLING:
      return "FILLING";
    case ARV_BUFFER_STATUS_ABORTED:
      return "ABORTED";
    default:
      return "UNKNOWN";
  }
}

struct AravisCamera::Impl {
  // Set from the device's heartbeat thread; shared with the signal closure so that an
  // emission racing with our teardown still writes to live memory.
  std::shared_ptr<std::atomic<bool>> control_lost = std::make_shared<std::atomic<bool>>(false);
  GPtr<ArvCamera> camera;
  GPtr<ArvStream> stream;  // declared after `camera`: released first, stopping its thread
  gulong control_lost_handler = 0;

  AravisOptions opt;
  std::string id, model, serial, format_name;
  const Layout* layout = nullptr;
  Rect region;
  Size sensor;
  double exposure_s = 0, exposure_min_s = 0, exposure_max_s = 0;
  bool acquiring = false;
  bool unreachable = false;    // a control command went unanswered
  bool resync_needed = false;  // the last grab timed out: its frame may still turn up
  std::uint64_t stale_frames = 0;

  ~Impl() {
    if (!camera) return;
    if (control_lost_handler) g_signal_handler_disconnect(device(), control_lost_handler);
    const bool answering = !unreachable && !*control_lost;
    if (acquiring && answering) {
      GErr err;
      arv_camera_stop_acquisition(camera.get(), err.out());
    }
    if (answering) return;
    // Releasing a camera that does not answer makes Aravis wait out ~10 s of unanswered
    // commands (closing the stream channel, leaving control) before the caller could even
    // report the error. That happens off the caller's path; if the process ends first, the
    // commands simply are not sent.
    std::thread([s = stream.release(), c = camera.release()] {
      if (s) g_object_unref(s);
      g_object_unref(c);
    }).detach();
  }

  bool lost() const { return *control_lost; }

  ArvDevice* device() const { return arv_camera_get_device(camera.get()); }

  static void on_control_lost(ArvDevice*, gpointer flag) {
    *static_cast<std::shared_ptr<std::atomic<bool>>*>(flag)->get() = true;
  }
  static void free_flag(gpointer flag, GClosure*) {
    delete static_cast<std::shared_ptr<std::atomic<bool>>*>(flag);
  }

  // The error for a failed control command: one the camera did not answer (Aravis already
  // retried it) or one it refused.
  Error failed(const std::string& what, const GErr& err) {
    if (!err.unanswered() && !lost())
      return Error("camera " + quote(id) + " refused " + what + ": " + err.message(),
                   "check the camera's features with arv-viewer-0.8; another program may hold "
                   "control of it");
    unreachable = true;
    if (lost())
      return Error("lost control of camera " + quote(id) + " while " + what +
                       " (it stopped answering heartbeats)",
                   kUnreachableHint);
    return Error("camera " + quote(id) + " did not answer while " + what + ": " + err.message(),
                 kUnreachableHint);
  }

  void check_control() {
    if (lost()) {
      unreachable = true;
      throw Error("lost control of camera " + quote(id) + " (it stopped answering heartbeats)",
                  kUnreachableHint);
    }
  }

  // Runs an Aravis call that reports through a GError; a failure is a tl::Error.
  template <class F>
  void command(const std::string& what, F&& f) {
    GErr err;
    f(err.out());
    if (err) throw failed(what, err);
  }

  void open(const std::string& name);
  void configure();
  void choose_pixel_format();
  void set_region();
  void start_stream();
  void push_back_ready_buffers(bool count_as_stale);
  void resync();
  Frame convert(ArvBuffer* b) const;
};

namespace {

std::string resolve_device(const std::string& name, const std::vector<AravisDeviceInfo>& found) {
  if (name.empty())
    throw UsageError("no camera name given", "pass an Aravis device id, serial or address");
  for (const AravisDeviceInfo& d : found)
    if (d.id == name) return d.id;
  std::vector<std::string> matches, ids;
  for (const AravisDeviceInfo& d : found) {
    ids.push_back(d.id);
    if (name == d.serial || name == d.address || name == d.physical_id) matches.push_back(d.id);
  }
  if (matches.size() == 1) return matches[0];
  if (matches.size() > 1)
    throw Error("camera name " + quote(name) + " matches several cameras: " + join(matches),
                "pass the full device id");
  throw Error("no camera " + quote(name) +
                  " found (found: " + (ids.empty() ? std::string("none") : join(ids)) + ")",
              "pass one of the ids found; a GigE camera is only discovered when it is on the "
              "subnet of one of this machine's network interfaces");
}

// Returns a popped buffer to the stream however the grab ends.
class BufferReturn {
 public:
  BufferReturn(ArvStream* s, ArvBuffer* b) : s_(s), b_(b) {}
  BufferReturn(const BufferReturn&) = delete;
  BufferReturn& operator=(const BufferReturn&) = delete;
  ~BufferReturn() { arv_stream_push_buffer(s_, b_); }

 private:
  ArvStream* s_;
  ArvBuffer* b_;
};

}  // namespace

void AravisCamera::Impl::open(const std::string& name) {
  id = resolve_device(name, list_aravis_devices());
  GErr err;
  camera.reset(arv_camera_new(id.c_str(), err.out()));
  if (!camera)
    throw Error("cannot open camera " + quote(id) + ": " + err.message(), kUnreachableHint);
  control_lost_handler = g_signal_connect_data(
      device(), "control-lost", G_CALLBACK(&Impl::on_control_lost),
      new std::shared_ptr<std::atomic<bool>>(control_lost), &Impl::free_flag, GConnectFlags(0));

  auto text = [](const char* s) { return std::string(s ? s : ""); };
  std::string vendor;
  command("reading its identity", [&](GError** e) {
    vendor = text(arv_camera_get_vendor_name(camera.get(), e));
    if (!*e) model = text(arv_camera_get_model_name(camera.get(), e));
    if (!*e) serial = text(arv_camera_get_device_serial_number(camera.get(), e));
  });
  if (!vendor.empty()) model = model.empty() ? vendor : vendor + " " + model;
}

void AravisCamera::Impl::configure() {
  ArvCamera* cam = camera.get();
  // Another program may have left it acquiring; most settings are locked while it does.
  {
    GErr ignored;
    arv_camera_stop_acquisition(cam, ignored.out());
  }
  // Binning would average across the colour filter mosaic.
  GErr err;
  if (arv_camera_is_binning_available(cam, err.out()))
    command("resetting binning", [&](GError** e) { arv_camera_set_binning(cam, 1, 1, e); });
  choose_pixel_format();
  set_region();

  // Raw linear data: nothing may adjust exposure or gain behind our back.
  if (arv_camera_is_exposure_auto_available(cam, err.out()))
    command("turning off auto exposure",
            [&](GError** e) { arv_camera_set_exposure_time_auto(cam, ARV_AUTO_OFF, e); });
  if (arv_camera_is_gain_auto_available(cam, err.out()))
    command("turning off auto gain",
            [&](GError** e) { arv_camera_set_gain_auto(cam, ARV_AUTO_OFF, e); });
  if (opt.gain) {
    double lo = 0, hi = 0;
    command("reading the gain range",
            [&](GError** e) { arv_camera_get_gain_bounds(cam, &lo, &hi, e); });
    if (*opt.gain < lo || *opt.gain > hi)
      throw Error("gain " + seconds_text(*opt.gain) + " is outside camera " + quote(id) +
                      "'s range [" + seconds_text(lo) + ", " + seconds_text(hi) + "]",
                  "choose a gain inside that range");
    command("setting the gain", [&](GError** e) { arv_camera_set_gain(cam, *opt.gain, e); });
  }

  if (!arv_camera_is_software_trigger_supported(cam, err.out()))
    throw Error("camera " + quote(id) + " has no software trigger (TriggerSoftware)",
                "translucent needs one frame per trigger; use a camera that supports "
                "TriggerSource=Software");
  command("setting the software trigger",
          [&](GError** e) { arv_camera_set_trigger(cam, "Software", e); });
  command("setting continuous acquisition", [&](GError** e) {
    arv_camera_set_acquisition_mode(cam, ARV_ACQUISITION_MODE_CONTINUOUS, e);
  });

  double lo = 0, hi = 0, now = 0;
  command("reading the exposure range",
          [&](GError** e) { arv_camera_get_exposure_time_bounds(cam, &lo, &hi, e); });
  command("reading the exposure", [&](GError** e) { now = arv_camera_get_exposure_time(cam, e); });
  exposure_min_s = lo * 1e-6;
  exposure_max_s = hi * 1e-6;
  exposure_s = now * 1e-6;
}

void AravisCamera::Impl::choose_pixel_format() {
  ArvCamera* cam = camera.get();
  guint n = 0;
  gint64* values = nullptr;
  const char** names = nullptr;
  command("listing its pixel formats", [&](GError** e) {
    values = arv_camera_dup_available_pixel_formats(cam, &n, e);
    if (!*e) names = arv_camera_dup_available_pixel_formats_as_strings(cam, &n, e);
  });
  std::vector<std::pair<std::string, ArvPixelFormat>> offered;  // supported ones, by name
  std::vector<std::string> supported;
  for (guint i = 0; values && names && i < n; ++i) {
    const auto f = static_cast<ArvPixelFormat>(values[i]);
    if (find_layout(f)) {
      offered.emplace_back(names[i], f);
      supported.push_back(names[i]);
    }
  }
  g_free(values);
  g_free(names);

  const Layout* pick = nullptr;
  if (!opt.pixel_format.empty()) {
    for (const auto& [name, f] : offered)
      if (name == opt.pixel_format) pick = find_layout(f);
    if (!pick)
      throw Error("camera " + quote(id) + " does not offer the pixel format " +
                      quote(opt.pixel_format) + " (usable formats it offers: " +
                      (supported.empty() ? std::string("none") : join(supported)) + ")",
                  "pick one of those; only unpacked Mono and Bayer 8/10/12/16-bit formats "
                  "carry raw sensor data");
  } else {
    // The deepest Bayer format, else the deepest mono one: most bits for the HDR fit.
    for (const auto& [name, f] : offered) {
      const Layout* l = find_layout(f);
      auto rank = [](const Layout* x) { return (x->cfa != camera::Cfa::kMono ? 100 : 0) + x->bits; };
      if (!pick || rank(l) > rank(pick)) pick = l;
    }
    if (!pick)
      throw Error("camera " + quote(id) + " offers no raw Mono or Bayer pixel format",
                  "translucent needs unpacked Mono8/10/12/16 or Bayer 8/10/12/16-bit data");
  }
  command("setting the pixel format",
          [&](GError** e) { arv_camera_set_pixel_format(cam, pick->format, e); });
  ArvPixelFormat now = 0;
  command("reading the pixel format",
          [&](GError** e) { now = arv_camera_get_pixel_format(cam, e); });
  if (now != pick->format)
    throw Error("camera " + quote(id) + " did not take the pixel format it offered",
                "set it by hand (arv-viewer) to check; the camera may lock it while acquiring");
  layout = pick;
  for (const auto& [name, f] : offered)
    if (f == pick->format) format_name = name;
}

void AravisCamera::Impl::set_region() {
  ArvCamera* cam = camera.get();
  gint lo = 0, wmax = 0, hmax = 0;
  command("reading the sensor size", [&](GError** e) {
    arv_camera_get_width_bounds(cam, &lo, &wmax, e);
    if (!*e) arv_camera_get_height_bounds(cam, &lo, &hmax, e);
  });
  sensor = {wmax, hmax};
  Rect want = opt.roi;
  if (want.empty()) {
    want = {0, 0, wmax, hmax};
  } else if (layout->cfa != camera::Cfa::kMono && (want.x % 2 || want.y % 2)) {
    throw Error("ROI " + to_string(want) + " starts at an odd pixel",
                "use even offsets with Bayer formats, so the mosaic keeps the layout its "
                "pixel format names");
  }
  command("setting the region of interest",
          [&](GError** e) { arv_camera_set_region(cam, want.x, want.y, want.w, want.h, e); });
  command("reading the region of interest", [&](GError** e) {
    arv_camera_get_region(cam, &region.x, &region.y, &region.w, &region.h, e);
  });
  if (region != want) {
    GErr ignored;
    const gint wi = arv_camera_get_width_increment(cam, ignored.out());
    const gint hi = arv_camera_get_height_increment(cam, ignored.out());
    throw Error(
        "camera " + quote(id) + " took the ROI " + to_string(want) + " as " + to_string(region),
        "pass an ROI inside the sensor with a width that is a multiple of " + std::to_string(wi) +
            " and a height that is a multiple of " + std::to_string(hi));
  }
}

void AravisCamera::Impl::start_stream() {
  ArvCamera* cam = camera.get();
  if (arv_camera_is_gv_device(cam) && !opt.packet_socket)
    arv_camera_gv_set_stream_options(cam, ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
  GErr err;
  stream.reset(arv_camera_create_stream(cam, nullptr, nullptr, err.out()));
  if (!stream) throw failed("creating its stream", err);
  if (ARV_IS_GV_STREAM(stream.get()))
    g_object_set(
        stream.get(), "packet-resend",
        opt.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER,
        nullptr);
  guint payload = 0;
  command("reading the payload size",
          [&](GError** e) { payload = arv_camera_get_payload(cam, e); });
  const std::size_t image_bytes = std::size_t(region.w) * region.h * bytes_per_pixel(*layout);
  if (payload < image_bytes)
    throw Error("camera " + quote(id) + " announces " + std::to_string(payload) +
                    "-byte frames, smaller than a " + to_string(Size{region.w, region.h}) + " " +
                    format_name + " image",
                "report the camera model; its PayloadSize looks wrong");
  for (int i = 0; i < opt.stream_buffers; ++i)
    arv_stream_push_buffer(stream.get(), arv_buffer_new_allocate(payload));
  command("starting acquisition", [&](GError** e) { arv_camera_start_acquisition(cam, e); });
  acquiring = true;
}

void AravisCamera::Impl::push_back_ready_buffers(bool count_as_stale) {
  while (ArvBuffer* b = arv_stream_try_pop_buffer(stream.get())) {
    if (count_as_stale) ++stale_frames;
    arv_stream_push_buffer(stream.get(), b);
  }
}

// After a timed-out grab the camera may still deliver that frame, late; if it arrived during
// a later grab at another exposure it would be taken for that one. Stopping acquisition
// drops pending triggers and ends the frame in flight, so what comes after the restart was
// triggered after it.
void AravisCamera::Impl::resync() {
  ArvCamera* cam = camera.get();
  command("stopping acquisition", [&](GError** e) { arv_camera_stop_acquisition(cam, e); });
  acquiring = false;
  push_back_ready_buffers(true);
  command("starting acquisition", [&](GError** e) { arv_camera_start_acquisition(cam, e); });
  acquiring = true;
  resync_needed = false;
}

Frame AravisCamera::Impl::convert(ArvBuffer* b) const {
  const ArvBufferPayloadType type = arv_buffer_get_payload_type(b);
  if (type != ARV_BUFFER_PAYLOAD_TYPE_IMAGE && type != ARV_BUFFER_PAYLOAD_TYPE_EXTENDED_CHUNK_DATA)
    throw Error("camera " + quote(id) + " delivered a non-image payload (type " +
                    std::to_string(int(type)) + ")",
                "turn off multipart, chunk or compressed transfer modes on the camera");
  const ArvPixelFormat format = arv_buffer_get_image_pixel_format(b);
  const int w = arv_buffer_get_image_width(b), h = arv_buffer_get_image_height(b);
  if (format != layout->format || w != region.w || h != region.h)
    throw Error(
        "camera " + quote(id) + " delivered a " + std::to_string(w) + "x" + std::to_string(h) +
            " frame in pixel format 0x" +
            [&] {
              char buf[16];
              std::snprintf(buf, sizeof buf, "%08x", unsigned(format));
              return std::string(buf);
            }() +
            ", configured " + to_string(Size{region.w, region.h}) + " " + format_name,
        "check that no other program reconfigures the camera during a capture");
  gint x_padding = 0, y_padding = 0;
  arv_buffer_get_image_padding(b, &x_padding, &y_padding);
  std::size_t size = 0;
  const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_image_data(b, &size));
  const int bpp = bytes_per_pixel(*layout);
  const std::size_t line = std::size_t(w) * bpp, stride = line + std::size_t(x_padding);
  if (!data || size < stride * (h - 1) + line)
    throw Error("camera " + quote(id) + " delivered " + std::to_string(size) + " bytes for a " +
                    std::to_string(w) + "x" + std::to_string(h) + " " + format_name + " frame",
                "report the camera model; its image layout is not what it announces");

  Frame f;
  f.width = w;
  f.height = h;
  f.exposure_s = exposure_s;
  f.timestamp_s = double(arv_buffer_get_timestamp(b)) * 1e-9;
  f.frame_id = arv_buffer_get_frame_id(b);
  f.pixels.resize(std::size_t(w) * h);
  std::uint16_t* out = f.pixels.data();
  const std::uint32_t limit = 1u << layout->bits;
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* row = data + stride * y;
    if (bpp == 1) {
      for (int x = 0; x < w; ++x) *out++ = row[x];
    } else {
      // GigE Vision and USB3 Vision send multi-byte pixels little-endian, LSB-aligned.
      for (int x = 0; x < w; ++x) {
        const std::uint16_t v = std::uint16_t(row[2 * x] | (row[2 * x + 1] << 8));
        if (v >= limit)
          throw Error("camera " + quote(id) + " delivered the value " + std::to_string(v) +
                          " in the " + std::to_string(layout->bits) + "-bit format " + format_name,
                      "the camera may align its data to the most significant bit; use a "
                      "16-bit pixel format");
        *out++ = v;
      }
    }
  }
  return f;
}

AravisCamera::AravisCamera(const std::string& device, const AravisOptions& opt)
    : impl_(std::make_unique<Impl>()) {
  if (std::string why; !opt.IsValid(&why)) throw UsageError("camera options: " + why);
  impl_->opt = opt;
  impl_->open(device);
  impl_->configure();
  impl_->start_stream();
}

AravisCamera::~AravisCamera() = default;

std::string AravisCamera::model() const {
  return impl_->model;
}
std::string AravisCamera::serial() const {
  return impl_->serial;
}
camera::Cfa AravisCamera::cfa() const {
  return impl_->layout->cfa;
}
int AravisCamera::bit_depth() const {
  return impl_->layout->bits;
}
Size AravisCamera::resolution() const {
  return {impl_->region.w, impl_->region.h};
}
double AravisCamera::exposure() const {
  return impl_->exposure_s;
}
Size AravisCamera::sensor_size() const {
  return impl_->sensor;
}
const std::string& AravisCamera::device_id() const {
  return impl_->id;
}
std::string AravisCamera::pixel_format() const {
  return impl_->format_name;
}

void AravisCamera::set_exposure(double seconds) {
  Impl& m = *impl_;
  m.check_control();
  // A little slack: ranges are stored in microseconds as doubles.
  const double slack = 1e-9;
  if (!std::isfinite(seconds) || seconds < m.exposure_min_s - slack ||
      seconds > m.exposure_max_s + slack)
    throw Error("exposure " + seconds_text(seconds) + " s is outside camera " + quote(m.id) +
                    "'s range [" + seconds_text(m.exposure_min_s) + ", " +
                    seconds_text(m.exposure_max_s) + "] s",
                "choose exposures inside that range");
  double now = 0;
  m.command("setting the exposure", [&](GError** e) {
    arv_camera_set_exposure_time(m.camera.get(), seconds * 1e6, e);
    if (!*e) now = arv_camera_get_exposure_time(m.camera.get(), e);
  });
  m.exposure_s = now * 1e-6;
}

Frame AravisCamera::grab() {
  Impl& m = *impl_;
  m.check_control();
  if (m.resync_needed) m.resync();
  m.push_back_ready_buffers(true);

  // A frame whose leader arrived before this trigger belongs to an earlier one. Aravis
  // stamps buffers with g_get_real_time(), so the same clock is used here.
  const guint64 trigger_ns = guint64(g_get_real_time()) * 1000;
  m.command("triggering a frame",
            [&](GError** e) { arv_camera_software_trigger(m.camera.get(), e); });

  using Clock = std::chrono::steady_clock;
  const double wait_s = m.exposure_s + m.opt.timeout_margin_s;
  const Clock::time_point deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                        std::chrono::duration<double>(wait_s));
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::microseconds>(deadline - Clock::now());
    ArvBuffer* b =
        left.count() > 0 ? arv_stream_timeout_pop_buffer(m.stream.get(), left.count()) : nullptr;
    if (!b) {
      m.check_control();
      m.resync_needed = true;
      throw IncompleteFrame("no frame from camera " + quote(m.id) + " within " +
                                seconds_text(wait_s) + " s of its trigger: TIMEOUT",
                            "check the network and cable, or raise the timeout margin");
    }
    BufferReturn give_back(m.stream.get(), b);
    const ArvBufferStatus status = arv_buffer_get_status(b);
    if (status != ARV_BUFFER_STATUS_SUCCESS) {
      m.check_control();
      throw IncompleteFrame("frame from camera " + quote(m.id) +
                                " arrived incomplete: " + aravis_buffer_status_name(status),
                            "check the network and cable");
    }
    if (arv_buffer_get_system_timestamp(b) < trigger_ns) {
      ++m.stale_frames;
      continue;
    }
    return m.convert(b);
  }
}

AravisCamera::StreamStats AravisCamera::stream_stats() const {
  ArvStream* s = impl_->stream.get();
  StreamStats st;
  st.completed = arv_stream_get_info_uint64_by_name(s, "n_completed_buffers");
  st.failures = arv_stream_get_info_uint64_by_name(s, "n_failures");
  st.underruns = arv_stream_get_info_uint64_by_name(s, "n_underruns");
  if (ARV_IS_GV_STREAM(s)) {
    st.missing_packets = arv_stream_get_info_uint64_by_name(s, "n_missing_packets");
    st.resent_packets = arv_stream_get_info_uint64_by_name(s, "n_resent_packets");
  }
  st.stale_frames = impl_->stale_frames;
  return st;
}

}  // namespace tl::acquire
