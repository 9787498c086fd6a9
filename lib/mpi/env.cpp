// The launcher's environment: read the same way by both builds.
#include <algorithm>
#include <cstdlib>
#include <string>

#include "mpi/comm.h"

namespace tl::mpi {
namespace {

int env_int(const char* name) {
  const char* v = std::getenv(name);
  if (!v || !*v) return 0;
  char* end = nullptr;
  const long n = std::strtol(v, &end, 10);
  return *end == 0 && n > 0 && n < (1 << 24) ? int(n) : 0;
}

}  // namespace

bool launched() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_RANK", "PMIX_RANK"})
    if (std::getenv(name)) return true;
  return false;
}

int launched_size() {
  // SLURM_NTASKS is not read: a batch script's allocation sets it for processes srun did not
  // start. PMIx alone says the size only once the world is joined.
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
    if (const int n = env_int(name)) return n;
  return 1;
}

int local_size() {
  for (const char* name :
       {"OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS", "SLURM_NTASKS_PER_NODE"})
    if (const int n = env_int(name)) return n;
  return 1;
}

}  // namespace tl::mpi
