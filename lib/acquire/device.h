#pragma once
// The camera and projector of an acquisition rig, as cam-bracket sees them.
//
// One interface for real hardware (an Aravis GenICam camera, a projector driven as a
// fullscreen window) and for the virtual rig of rig-sim, so that a recipe switches from
// simulation to hardware by changing the rig file and nothing else.

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "camera/cfa.h"
#include "util/error.h"
#include "util/types.h"

namespace tl::acquire {

// One raw frame as the sensor delivered it.
struct Frame {
  int width = 0;
  int height = 0;
  std::vector<std::uint16_t> pixels;  // width * height, row-major, values < 2^bit_depth
  double exposure_s = 0;              // the exposure the camera actually used
  double timestamp_s = 0;             // camera clock at the start of the exposure
  std::uint64_t frame_id = 0;
};

// A frame that did not arrive whole (missing packets, timeout). Worth retrying.
class IncompleteFrame : public Error {
 public:
  using Error::Error;
};

class Camera {
 public:
  virtual ~Camera() = default;
  virtual std::string model() const = 0;
  virtual std::string serial() const = 0;
  virtual camera::Cfa cfa() const = 0;
  virtual int bit_depth() const = 0;
  virtual Size resolution() const = 0;
  // Sets the exposure; the camera may round it (exposure() tells what it will use).
  virtual void set_exposure(double seconds) = 0;
  virtual double exposure() const = 0;
  // Captures one frame at the current exposure. Throws IncompleteFrame for a frame that did
  // not arrive whole, tl::Error for anything that retrying will not mend.
  virtual Frame grab() = 0;
};

class Projector {
 public:
  virtual ~Projector() = default;
  virtual Size resolution() const = 0;
  virtual double refresh_hz() const = 0;
  // Shows `image` (CV_8UC1 or CV_16UC1 at the projector's resolution) until the next show().
  virtual void show(const cv::Mat& image) = 0;
};

}  // namespace tl::acquire
