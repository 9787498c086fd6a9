#include "factor/kernel_options.h"

#include "cli/parse.h"
#include "factor/clusters.h"
#include "util/error.h"

namespace tl::factor {

void KernelOptions::add_to(cli::Tool& tool, const std::string& memory_help) {
  clusters_option_ = tool.option(
      "--clusters", clusters_, "clusters.h5 from cluster; without it, one cluster of every point");
  tool.option("--eps", eps_, "Kernel floor: g >= eps * max g per cluster and channel");
  mode_option_ =
      tool.option("--kernel-mode", kernel_mode_,
                  "Without --clusters: the kernel is the mean or the max of the responses");
  tool.app()
      .add_option_function<std::string>(
          "--memory-mb",
          [this](const std::string& s) {
            memory_mb_ = std::size_t(cli::parse_int(s, "--memory-mb", 1, std::int64_t(1) << 32));
          },
          memory_help)
      ->type_name("MB")
      ->default_str("75% of physical memory");
}

void KernelOptions::check() const {
  if (kernel_mode_ != "mean" && kernel_mode_ != "max")
    throw UsageError("--kernel-mode must be 'mean' or 'max', got " + quote(kernel_mode_));
  if (!(eps_ > 0)) throw UsageError("--eps must be positive (the weights are 1/sqrt(G))");
  if (clusters_option_->count() && mode_option_->count())
    throw UsageError("--kernel-mode applies without --clusters only",
                     "the kernels of clusters.h5 are used as cluster made them");
}

NmfKernels KernelOptions::load(const responses::Reader& r, const Progress& progress) const {
  if (clusters_.empty()) return single_cluster(r, kernel_mode_, eps_, progress);
  return kernels_from_clusters(read_clusters(clusters_), r.info(), eps_, clusters_.string());
}

}  // namespace tl::factor
