#include "io/fatal_guard.h"

#include <errno.h>
#include <signal.h>
#include <unistd.h>

#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>

namespace tl::io {
namespace {

// What the signal handler and the watchdog write: composed before the guarded call, so that
// neither has more to do than write(2) and _exit(2), all a signal handler may.
struct Message {
  char text[2048];
  std::size_t size = 0;
  void set(const std::string& what, const std::string& hint) {
    const std::string line = std::string(program_invocation_short_name) + ": error: " + what +
                             (hint.empty() ? "" : "; " + hint) + "\n";
    size = std::min(line.size(), sizeof(text));
    std::memcpy(text, line.data(), size);
  }
  [[noreturn]] void die() const {
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = ::write(STDERR_FILENO, text + done, size - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      done += std::size_t(n);
    }
    ::_exit(1);
  }
};

// Never destroyed: the watchdog waits on `changed` until the process ends, and a condition
// variable destroyed under a waiter blocks in glibc.
struct State {
  std::mutex mutex;
  std::condition_variable changed;
  bool armed = false;
  unsigned long generation = 0;
  std::chrono::steady_clock::time_point deadline;
  Message crashed, hung;
  struct sigaction previous_segv, previous_bus;
};
State& state() {
  static State* s = new State;
  return *s;
}
volatile sig_atomic_t guarding = 0;
State* faulting = nullptr;  // set before `guarding`, for the handler

void on_fault(int) {
  if (guarding) faulting->crashed.die();
}

// One thread for every guard of the process, started with the first; it sleeps until a guard
// is armed, then until that guard's deadline or its end.
void watch() {
  State& s = state();
  std::unique_lock lock(s.mutex);
  for (;;) {
    s.changed.wait(lock, [&] { return s.armed; });
    const unsigned long mine = s.generation;
    const auto until = s.deadline;
    if (!s.changed.wait_until(lock, until, [&] { return !s.armed || s.generation != mine; }))
      s.hung.die();
  }
}

}  // namespace

std::chrono::milliseconds damaged_read_limit() {
  if (const char* env = std::getenv("TL_READ_TIMEOUT_SECONDS")) {
    char* end = nullptr;
    const double s = std::strtod(env, &end);
    if (end != env && s > 0 && s < 1e6) return std::chrono::milliseconds(long(s * 1000));
  }
  return std::chrono::seconds(60);
}

FatalGuard::FatalGuard(const std::string& crashed, const std::string& hung,
                       const std::string& hint, std::chrono::milliseconds limit) {
  State& s = state();
  static std::once_flag started;
  std::call_once(started, [] { std::thread(watch).detach(); });
  std::lock_guard lock(s.mutex);
  if (s.armed) return;  // nested: the outer guard answers
  owner_ = true;
  s.crashed.set(crashed, hint);
  s.hung.set(hung, hint);
  struct sigaction action {};
  action.sa_handler = on_fault;
  sigemptyset(&action.sa_mask);
  ::sigaction(SIGSEGV, &action, &s.previous_segv);
  ::sigaction(SIGBUS, &action, &s.previous_bus);
  faulting = &s;
  guarding = 1;
  s.armed = true;
  ++s.generation;
  s.deadline = std::chrono::steady_clock::now() + limit;
  s.changed.notify_all();
}

FatalGuard::~FatalGuard() {
  if (!owner_) return;
  State& s = state();
  std::lock_guard lock(s.mutex);
  guarding = 0;
  ::sigaction(SIGSEGV, &s.previous_segv, nullptr);
  ::sigaction(SIGBUS, &s.previous_bus, nullptr);
  s.armed = false;
  ++s.generation;
  s.changed.notify_all();
}

}  // namespace tl::io
