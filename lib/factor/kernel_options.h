#pragma once
// The command-line options nmf and knmf share: which kernels are divided out (--clusters, or one
// cluster of every point with --kernel-mode), their floor (--eps), and the memory budget
// (--memory-mb, not recorded in the manifest's params since the output does not depend on it).

#include <cstddef>
#include <filesystem>
#include <string>

#include "cli/tool.h"
#include "factor/nmf.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::factor {

class KernelOptions {
 public:
  // Adds the options to `tool`; `memory_help` says what the budget decides for this tool.
  void add_to(cli::Tool& tool, const std::string& memory_help);
  // Throws UsageError for a bad --kernel-mode, --eps <= 0, or --kernel-mode with --clusters.
  void check() const;
  // The kernels for `r`: from the clusters file, or one cluster of every point (reads r once).
  NmfKernels load(const responses::Reader& r, const Progress& progress) const;

  const std::filesystem::path& clusters() const { return clusters_; }
  std::size_t memory_budget() const { return memory_mb_ * 1000000; }

 private:
  std::filesystem::path clusters_;
  double eps_ = 1e-4;
  std::string kernel_mode_ = "mean";
  std::size_t memory_mb_ = 0;
  CLI::Option* clusters_option_ = nullptr;
  CLI::Option* mode_option_ = nullptr;
};

}  // namespace tl::factor
