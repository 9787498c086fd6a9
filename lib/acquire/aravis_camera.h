#pragma once
// A GenICam camera (GigE Vision, USB3 Vision) driven through Aravis 0.8, as an acquire::Camera.
//
// Acquisition scheme: the camera runs continuous acquisition with its FrameStart trigger set
// to Software. Each grab() fires one software trigger and waits for the one frame it
// produces, so every frame is exposed with the exposure set before the grab. (A free-running
// camera would hand over frames that were already exposing when the exposure changed, and
// SingleFrame mode would cost an AcquisitionStart/Stop round trip per frame.)
//
// Faults, as grab() reports them:
//   IncompleteFrame  the frame arrived with a status other than ARV_BUFFER_STATUS_SUCCESS
//                    (missing packets, wrong packet id, ...), or no frame arrived within
//                    exposure + timeout_margin_s. Worth retrying; the message names the status.
//   tl::Error        the camera stopped answering control commands (Aravis already retried
//                    them), Aravis reported "control lost" (heartbeats unanswered: camera
//                    unplugged, powered off, process gone), or it delivered something other
//                    than the configured image. Retrying will not mend these.
// Every buffer popped from the stream goes back to it, whatever happens.
//
// Aravis and GLib types stay out of this header: the rest of the library and the tools only
// see the Camera interface.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "acquire/device.h"
#include "util/types.h"

namespace tl::acquire {

struct AravisOptions {
  // GenICam PixelFormat name: Mono8/10/12/16 or Bayer{RG,BG,GR,GB}{8,10,12,16} (unpacked).
  // Empty: the deepest Bayer format the camera offers, else the deepest mono one.
  std::string pixel_format;
  // Region of interest on the sensor (OffsetX/OffsetY/Width/Height); empty: the whole sensor.
  // For Bayer formats the offsets must be even, so the mosaic keeps the layout its name says.
  Rect roi{};
  // Camera gain in the camera's own units (Gain, or GainRaw on older cameras); unset: leave it.
  std::optional<double> gain;
  // Buffers queued on the stream. One frame is in flight at a time; the spares absorb late or
  // duplicate frames without starving the stream.
  int stream_buffers = 4;
  // A grab waits exposure + this long for its frame (readout, transfer, trigger latency).
  double timeout_margin_s = 1.0;
  // GigE Vision: false makes Aravis read the stream through an ordinary UDP socket instead of
  // its PF_PACKET ring (which it uses when running as root). Needed for LD_PRELOAD fault
  // injection; costs some CPU at high data rates.
  bool packet_socket = true;
  // GigE Vision: ask the camera to resend lost packets (cameras that cannot simply ignore it).
  bool packet_resend = true;

  // False with a message saying what is wrong and what to do.
  bool IsValid(std::string* error) const;
};

// One camera Aravis can see: ids as arv_get_device_id() gives them ("<vendor>-<model>-<serial>"
// for GigE Vision).
struct AravisDeviceInfo {
  std::string id, vendor, model, serial, address, physical_id, protocol;
};

// Scans every interface for cameras (arv_update_device_list; about a second for GigE Vision
// discovery) and lists them.
std::vector<AravisDeviceInfo> list_aravis_devices();

// Name of an ArvBufferStatus value ("SUCCESS", "MISSING_PACKETS", "TIMEOUT", ...).
const char* aravis_buffer_status_name(int status);

class AravisCamera : public Camera {
 public:
  // Opens `device`: an Aravis device id, or else a serial number, IP address or physical id
  // (MAC address for GigE Vision) naming exactly one camera. Configures pixel format, ROI, software
  // trigger and gain, and starts acquisition. Throws tl::Error naming the device (and listing the
  // ids found when it is not there), or UsageError when !opt.IsValid().
  explicit AravisCamera(const std::string& device, const AravisOptions& opt = {});
  // Stops acquisition. A camera that stopped answering is released on a background thread,
  // since Aravis would spend ~10 s in unanswered commands releasing it.
  ~AravisCamera() override;
  AravisCamera(const AravisCamera&) = delete;
  AravisCamera& operator=(const AravisCamera&) = delete;

  std::string model() const override;   // "<DeviceVendorName> <DeviceModelName>"
  std::string serial() const override;  // DeviceSerialNumber (DeviceID on older cameras)
  camera::Cfa cfa() const override;
  int bit_depth() const override;
  Size resolution() const override;
  // Throws tl::Error for an exposure outside the camera's range or when the camera does not
  // answer. exposure() is the value read back (cameras round to their line time).
  void set_exposure(double seconds) override;
  double exposure() const override;
  Frame grab() override;

  // The whole sensor (WidthMax x HeightMax), whatever the region of interest.
  Size sensor_size() const;
  const std::string& device_id() const;
  std::string pixel_format() const;  // e.g. "BayerRG8"
  // Stream counters since opening (Aravis' own statistics).
  struct StreamStats {
    std::uint64_t completed = 0, failures = 0, underruns = 0;
    std::uint64_t missing_packets = 0, resent_packets = 0;
    std::uint64_t stale_frames = 0;  // frames from an earlier trigger, dropped by grab()
  };
  StreamStats stream_stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tl::acquire
