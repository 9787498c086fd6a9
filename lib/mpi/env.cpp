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
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
    if (const int n = env_int(name)) return n;
  // srun with PMIx sets no size of its own; its step's task count is it. (Not SLURM_NTASKS
  // alone: a batch script's allocation sets that for processes srun did not start.)
  if (std::getenv("PMIX_RANK"))
    if (const int n = env_int("SLURM_STEP_NUM_TASKS")) return n;
  return 1;
}

}  // namespace tl::mpi
