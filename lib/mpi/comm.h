#pragma once
// The processes of one run, for the factor tools that can share their work over MPI.
//
// Started by mpirun or srun, a tool is one of size() processes (ranks); started by itself, it
// is the only one and nothing here talks to MPI. The wrapper keeps <mpi.h> out of the library's
// headers: lib/mpi/openmpi.cpp implements it over MPI (the TL_MPI build), lib/mpi/serial.cpp
// for one process (TL_MPI=OFF), where a launcher's world of several is an error.
//
// Only what the factorisations need: point-to-point messages of doubles and floats (the
// reductions are ordered folds, so that a model's bytes do not depend on the number of
// processes; MPI's own reductions may associate in any order), a broadcast, and abort.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace tl::mpi {

// Joins the launcher's world when the environment says there is one (OpenMPI's
// OMPI_COMM_WORLD_SIZE, PMIx's PMIX_RANK, PMI's PMI_RANK as srun sets them); else a world of
// one. Idempotent. Throws tl::Error when the world cannot be joined.
void init(int& argc, char**& argv);
// Leaves the world (MPI_Finalize) if init joined one. Idempotent.
void finalize();
// Ends every process of the world at once with `code` (MPI_Abort); exits when alone.
[[noreturn]] void abort(int code);

// Whether a launcher started this process, and the size of its world as far as the
// environment says (1 when it does not), both before init.
bool launched();
int launched_size();
// The number of this world's processes on this machine (1 alone): the cores are divided among
// them where the launcher did not bind each to its own.
int local_size();

int rank();
int size();
inline bool root() {
  return rank() == 0;
}

// Blocking messages; `tag` tells apart messages between the same two processes.
void send(std::span<const double> data, int to, int tag);
void send(std::span<const float> data, int to, int tag);
void recv(std::span<double> data, int from, int tag);
void recv(std::span<float> data, int from, int tag);

// A send that returns at once: wait() before `data` is changed or freed.
class Pending {
 public:
  Pending() = default;
  Pending(Pending&& o) noexcept : handle_(o.handle_) { o.handle_ = nullptr; }
  // Completes this send first.
  Pending& operator=(Pending&& o) {
    if (this != &o) {
      wait();
      handle_ = o.handle_;
      o.handle_ = nullptr;
    }
    return *this;
  }
  ~Pending();
  void wait();
  bool active() const { return handle_ != nullptr; }

 private:
  friend Pending isend(std::span<const double>, int, int);
  friend Pending isend(std::span<const float>, int, int);
  void* handle_ = nullptr;  // an MPI_Request, owned
};
[[nodiscard]] Pending isend(std::span<const double> data, int to, int tag);
[[nodiscard]] Pending isend(std::span<const float> data, int to, int tag);

// Every process gets root's data.
void broadcast(std::span<double> data, int from = 0);
void broadcast(std::span<float> data, int from = 0);
void broadcast(std::span<std::int32_t> data, int from = 0);

// Every process's value, in rank order, on root (elsewhere: empty).
std::vector<double> gather(double value);

}  // namespace tl::mpi
