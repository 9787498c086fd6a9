// tl::mpi for one process (TL_MPI=OFF): a launcher's world of several cannot be joined.
#include <cstdlib>
#include <string>

#include "mpi/comm.h"
#include "util/error.h"

namespace tl::mpi {
namespace {

[[noreturn]] void alone(const char* what) {
  throw Error(std::string("internal: ") + what + " in a build without MPI");
}

}  // namespace

void init(int&, char**&) {
  if (launched_size() > 1)
    throw UsageError("this build of translucent has no MPI, and " +
                         std::to_string(launched_size()) + " copies of it were started",
                     "run it as one process, or build with cmake -DTL_MPI=ON");
}
void finalize() {}
void abort(int code) {
  std::exit(code);
}
int rank() {
  return 0;
}
int size() {
  return 1;
}
int local_size() {
  return 1;
}
void send(std::span<const double>, int, int) {
  alone("send");
}
void send(std::span<const float>, int, int) {
  alone("send");
}
void recv(std::span<double>, int, int) {
  alone("recv");
}
void recv(std::span<float>, int, int) {
  alone("recv");
}
Pending isend(std::span<const double>, int, int) {
  alone("isend");
}
Pending isend(std::span<const float>, int, int) {
  alone("isend");
}
void Pending::wait() {}
Pending::~Pending() = default;
void broadcast(std::span<double>, int) {}
void broadcast(std::span<float>, int) {}
void broadcast(std::span<std::int32_t>, int) {}
std::vector<double> gather(double value) {
  return {value};
}

}  // namespace tl::mpi
