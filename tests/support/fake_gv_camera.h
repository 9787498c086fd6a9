#pragma once
// A running arv-fake-gv-camera-0.8 on 127.0.0.1, for tests of the Aravis camera code.
//
// The fake camera listens on the GigE Vision control port 3956 of 127.0.0.1, so only one can
// run on the machine at a time: the constructor first takes an exclusive lock (a flock on
// /tmp/translucent-fake-gv-camera.lock, shared by every checkout and test binary), then
// starts the camera as a child process and waits until it answers GigE Vision discovery with
// its serial number. The destructor kills it and releases the lock. The child dies with the
// test process (PR_SET_PDEATHSIG) and never inherits LD_PRELOAD (the loss shim is for the
// receiving side only).

#include <sys/types.h>

#include <string>

#include "acquire/device.h"

namespace tl::test {

class FakeGvCamera {
 public:
  // Throws std::runtime_error when the lock or a responsive camera cannot be had in time.
  explicit FakeGvCamera(std::string serial = "TLTEST");
  ~FakeGvCamera();
  FakeGvCamera(const FakeGvCamera&) = delete;
  FakeGvCamera& operator=(const FakeGvCamera&) = delete;

  // The Aravis device id: "Aravis-Fake-<serial>".
  std::string id() const { return "Aravis-Fake-" + serial_; }
  const std::string& serial() const { return serial_; }
  pid_t pid() const { return pid_; }

  void kill();    // SIGKILL and reap: the camera vanishes mid-whatever
  void stop();    // SIGSTOP: the camera stalls (answers nothing, sends nothing)
  void resume();  // SIGCONT

 private:
  std::string serial_;
  int lock_fd_ = -1;
  pid_t pid_ = -1;
};

// True when `f` looks like a whole frame of the fake camera's test image, whose pixels depend
// only on x + y and the pixel's position in its 2x2 block (its diagonal ramp, in every pixel
// format). A frame patched together from packets of different frames breaks that: the stale
// part belongs to another frame id, so its ramp is shifted. False with the first mismatch
// in `why`.
bool fake_frame_intact(const acquire::Frame& f, std::string* why);

// True when the fake camera with `serial` answers a GigE Vision discovery on 127.0.0.1
// within `timeout_s`.
bool fake_camera_answers(const std::string& serial, double timeout_s);

}  // namespace tl::test
