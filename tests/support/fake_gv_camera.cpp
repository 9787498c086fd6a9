#include "fake_gv_camera.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <stdexcept>
#include <thread>
#include <vector>

extern char** environ;

namespace tl::test {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kLockPath = "/tmp/translucent-fake-gv-camera.lock";
constexpr double kLockWait_s = 180;  // another suite's camera tests finish within this
constexpr double kStartWait_s = 10;
constexpr std::uint16_t kGvcpPort = 3956;
constexpr std::size_t kSerialOffset = 8 + 0xd8;  // ack header + GVBS serial number register

Clock::time_point after(double s) {
  return Clock::now() +
         std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

}  // namespace

// A GigE Vision DISCOVERY_CMD sent straight to 127.0.0.1:3956: the fake camera answers
// within a millisecond, where arv_update_device_list() always waits out its one-second
// discovery window. An empty `serial` accepts any camera.
bool fake_camera_answers(const std::string& serial, double timeout_s) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(kGvcpPort);
  ::inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
  // key 0x42, flags: acknowledge + allow broadcast ack, DISCOVERY_CMD 0x0002, length 0, id 1.
  const std::uint8_t cmd[8] = {0x42, 0x11, 0x00, 0x02, 0x00, 0x00, 0x00, 0x01};
  const auto deadline = after(timeout_s);
  bool found = false;
  do {
    ::sendto(fd, cmd, sizeof cmd, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 50) != 1) continue;
    std::uint8_t ack[600];
    const ssize_t n = ::recv(fd, ack, sizeof ack, 0);
    if (n < ssize_t(kSerialOffset + 16) || ack[2] != 0x00 || ack[3] != 0x03) continue;
    const std::string got(reinterpret_cast<const char*>(ack + kSerialOffset),
                          strnlen(reinterpret_cast<const char*>(ack + kSerialOffset), 16));
    found = serial.empty() || got == serial;
    if (!found) break;  // someone else's camera holds the port
  } while (!found && Clock::now() < deadline);
  ::close(fd);
  return found;
}

FakeGvCamera::FakeGvCamera(std::string serial) : serial_(std::move(serial)) {
  lock_fd_ = ::open(kLockPath, O_RDWR | O_CREAT | O_CLOEXEC, 0666);
  if (lock_fd_ < 0) throw std::runtime_error(std::string("cannot open ") + kLockPath);
  for (const auto deadline = after(kLockWait_s); ::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0;) {
    if (Clock::now() > deadline) {
      ::close(lock_fd_);
      throw std::runtime_error(std::string("another test kept the fake camera lock ") + kLockPath +
                               " for too long");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (fake_camera_answers("", 0.1)) {
    ::close(lock_fd_);
    throw std::runtime_error(
        "a GigE Vision camera already answers on 127.0.0.1:3956 (an arv-fake-gv-camera-0.8 "
        "not started by these tests?); stop it and run again");
  }

  // Everything the child needs is built before fork(): after it, only async-signal-safe calls.
  std::vector<std::string> env_strings;
  for (char** e = environ; *e; ++e)
    if (std::strncmp(*e, "LD_PRELOAD=", 11) != 0) env_strings.emplace_back(*e);
  std::vector<char*> envp;
  for (std::string& s : env_strings) envp.push_back(s.data());
  envp.push_back(nullptr);
  std::string path = TL_ARV_FAKE_GV_CAMERA, i = "-i", addr = "127.0.0.1", s = "-s";
  char* argv[] = {path.data(), i.data(), addr.data(), s.data(), serial_.data(), nullptr};
  const pid_t parent = ::getpid();

  pid_ = ::fork();
  if (pid_ < 0) {
    ::close(lock_fd_);
    throw std::runtime_error("fork failed");
  }
  if (pid_ == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(1);
    const int null = ::open("/dev/null", O_RDWR);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execve(argv[0], argv, envp.data());
    ::_exit(127);
  }
  const auto deadline = after(kStartWait_s);
  while (!fake_camera_answers(serial_, 0.2)) {
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_ || Clock::now() > deadline) {
      kill();
      ::close(lock_fd_);
      throw std::runtime_error(std::string("arv-fake-gv-camera-0.8 (") + TL_ARV_FAKE_GV_CAMERA +
                               ") did not answer on 127.0.0.1:3956");
    }
  }
}

FakeGvCamera::~FakeGvCamera() {
  kill();
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

void FakeGvCamera::kill() {
  if (pid_ <= 0) return;
  ::kill(pid_, SIGKILL);  // also ends a stopped process
  int status = 0;
  ::waitpid(pid_, &status, 0);
  pid_ = -1;
}

bool fake_frame_intact(const acquire::Frame& f, std::string* why) {
  if (f.width < 3 || f.height < 3 || f.pixels.size() != std::size_t(f.width) * f.height) {
    *why = "frame has no pixels or the wrong number of them";
    return false;
  }
  for (int y = 2; y < f.height; ++y)
    for (int x = 0; x + 2 < f.width; ++x) {
      const std::uint16_t a = f.pixels[std::size_t(y) * f.width + x];
      const std::uint16_t b = f.pixels[std::size_t(y - 2) * f.width + x + 2];
      if (a != b) {
        *why = "pixel (" + std::to_string(x) + "," + std::to_string(y) +
               ") = " + std::to_string(a) + " but (" + std::to_string(x + 2) + "," +
               std::to_string(y - 2) + ") = " + std::to_string(b);
        return false;
      }
    }
  return true;
}

void FakeGvCamera::stop() {
  if (pid_ > 0) ::kill(pid_, SIGSTOP);
}

void FakeGvCamera::resume() {
  if (pid_ > 0) ::kill(pid_, SIGCONT);
}

}  // namespace tl::test
