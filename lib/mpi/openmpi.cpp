// tl::mpi over MPI (the TL_MPI build; OpenMPI from Debian).
// The C API only: no C++ bindings to link.
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>

#include <cstdlib>
#include <string>

#include "mpi/comm.h"
#include "util/error.h"

namespace tl::mpi {
namespace {

bool joined = false;
int world_rank = 0, world_size = 1, machine_size = 1;

void check(int rc, const char* what) {
  if (rc == MPI_SUCCESS) return;
  char text[MPI_MAX_ERROR_STRING];
  int n = 0;
  MPI_Error_string(rc, text, &n);
  throw Error(std::string("MPI: ") + what + " failed: " + std::string(text, std::size_t(n)),
              "check the launcher's command and the network between the processes");
}

int count(std::size_t n) {
  if (n > std::size_t(INT32_MAX))
    throw Error("internal: an MPI message of " + std::to_string(n) + " values (at most 2^31 - 1)");
  return int(n);
}

}  // namespace

void init(int& argc, char**& argv) {
  if (joined || !launched()) return;
  int ready = 0;
  MPI_Initialized(&ready);
  if (!ready) {
    // Threads (OpenMP, OpenBLAS) run between the calls, never inside them: FUNNELED suffices.
    int provided = 0;
    check(MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
    if (provided < MPI_THREAD_FUNNELED) {
      MPI_Finalize();
      throw Error("this MPI library cannot be called from a program that runs threads",
                  "use an MPI built with thread support (Debian's OpenMPI is)");
    }
  }
  joined = true;
  // Errors come back as codes and become tl::Error, not a silent abort inside MPI.
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  MPI_Comm_rank(MPI_COMM_WORLD, &world_rank);
  MPI_Comm_size(MPI_COMM_WORLD, &world_size);
  // The processes that share this machine's memory: those the cores are divided among.
  MPI_Comm machine = MPI_COMM_NULL;
  check(MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, world_rank, MPI_INFO_NULL,
                            &machine),
        "MPI_Comm_split_type");
  MPI_Comm_size(machine, &machine_size);
  MPI_Comm_free(&machine);
}

void finalize() {
  if (!joined) return;
  joined = false;
  int done = 0;
  MPI_Finalized(&done);
  if (!done) MPI_Finalize();
}

void abort(int code) {
  if (joined) MPI_Abort(MPI_COMM_WORLD, code);
  std::exit(code);
}

int rank() {
  return world_rank;
}
int size() {
  return world_size;
}
int local_size() {
  return machine_size;
}

void send(std::span<const double> d, int to, int tag) {
  check(MPI_Send(d.data(), count(d.size()), MPI_DOUBLE, to, tag, MPI_COMM_WORLD), "MPI_Send");
}
void send(std::span<const float> d, int to, int tag) {
  check(MPI_Send(d.data(), count(d.size()), MPI_FLOAT, to, tag, MPI_COMM_WORLD), "MPI_Send");
}
void recv(std::span<double> d, int from, int tag) {
  check(
      MPI_Recv(d.data(), count(d.size()), MPI_DOUBLE, from, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
      "MPI_Recv");
}
void recv(std::span<float> d, int from, int tag) {
  check(
      MPI_Recv(d.data(), count(d.size()), MPI_FLOAT, from, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
      "MPI_Recv");
}

namespace {
void* start_send(const void* data, std::size_t n, MPI_Datatype type, int to, int tag) {
  auto* request = new MPI_Request;
  const int rc = MPI_Isend(data, count(n), type, to, tag, MPI_COMM_WORLD, request);
  if (rc != MPI_SUCCESS) {
    delete request;
    check(rc, "MPI_Isend");
  }
  return request;
}
}  // namespace

Pending isend(std::span<const double> d, int to, int tag) {
  Pending p;
  p.handle_ = start_send(d.data(), d.size(), MPI_DOUBLE, to, tag);
  return p;
}

Pending isend(std::span<const float> d, int to, int tag) {
  Pending p;
  p.handle_ = start_send(d.data(), d.size(), MPI_FLOAT, to, tag);
  return p;
}

void Pending::wait() {
  if (!handle_) return;
  auto* request = static_cast<MPI_Request*>(handle_);
  handle_ = nullptr;
  const int rc = MPI_Wait(request, MPI_STATUS_IGNORE);
  delete request;
  check(rc, "MPI_Wait");
}

Pending::~Pending() {
  // A send still in flight when its owner unwinds (an error): completed, so that its buffer
  // outlives it; the error being thrown is the one to report.
  if (!handle_) return;
  auto* request = static_cast<MPI_Request*>(handle_);
  MPI_Wait(request, MPI_STATUS_IGNORE);
  delete request;
}

// Alone (not launched, or a world of one) there is no one to talk to.
void broadcast(std::span<double> d, int from) {
  if (world_size == 1) return;
  check(MPI_Bcast(d.data(), count(d.size()), MPI_DOUBLE, from, MPI_COMM_WORLD), "MPI_Bcast");
}
void broadcast(std::span<float> d, int from) {
  if (world_size == 1) return;
  check(MPI_Bcast(d.data(), count(d.size()), MPI_FLOAT, from, MPI_COMM_WORLD), "MPI_Bcast");
}

void broadcast(std::span<std::int32_t> d, int from) {
  if (world_size == 1) return;
  check(MPI_Bcast(d.data(), count(d.size()), MPI_INT32_T, from, MPI_COMM_WORLD), "MPI_Bcast");
}

std::vector<double> gather(double value) {
  std::vector<double> all(world_rank == 0 ? std::size_t(world_size) : 0);
  if (world_size == 1) {
    all[0] = value;
    return all;
  }
  check(MPI_Gather(&value, 1, MPI_DOUBLE, all.data(), 1, MPI_DOUBLE, 0, MPI_COMM_WORLD),
        "MPI_Gather");
  return all;
}

}  // namespace tl::mpi
