#pragma once
// The command-line shell every tool shares.
//
// A tool's main() builds a Tool, declares its options through it, and hands one function to
// run(). Tool adds the standard flags, parses strictly, reads `--params FILE` (a JSON object
// of option values, so a recipe can keep parameters in a file that make tracks), records
// every option's value for the manifest, and maps errors to messages and exit codes:
//   0 success; 1 failure (tl::Error); 2 usage (bad options, tl::UsageError).
// Messages go to stderr as "<tool>: error: <what>; <what to do>". --help and --version exit 0.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "io/manifest.h"
#include "util/progress.h"
#include "util/types.h"

namespace tl::cli {

namespace fs = std::filesystem;

// The standard flags, after parsing.
struct Standard {
  fs::path output;
  bool overwrite = false;
  std::uint64_t seed = 1;
  int threads = 0;  // 0: all cores
  bool quiet = false;
  bool progress = false;
  fs::path params_file;  // empty when --params was not given
};

class Tool {
 public:
  // `synopsis` is one line; `examples` goes at the end of --help.
  Tool(std::string name, std::string synopsis, std::string examples = {});

  const std::string& name() const { return name_; }
  CLI::App& app() { return app_; }
  const Standard& standard() const { return std_; }

  // Typed options, parsed strictly (see cli/parse.h). The current value is the default shown
  // in --help and recorded in the manifest's params.
  CLI::Option* option(const std::string& flags, int& value, const std::string& help,
                      std::int64_t min = INT32_MIN, std::int64_t max = INT32_MAX);
  CLI::Option* option(const std::string& flags, double& value, const std::string& help);
  CLI::Option* option(const std::string& flags, std::string& value, const std::string& help);
  CLI::Option* option(const std::string& flags, fs::path& value, const std::string& help);
  CLI::Option* option(const std::string& flags, Size& value, const std::string& help);
  CLI::Option* option(const std::string& flags, Rect& value, const std::string& help);
  CLI::Option* flag(const std::string& flags, bool& value, const std::string& help);
  // A repeatable option: each occurrence appends (recorded as an array).
  CLI::Option* option(const std::string& flags, std::vector<std::string>& values,
                      const std::string& help);

  // The output option's help text and default (every tool has -o). An empty default makes
  // -o required, unless `required` is false: then standard().output stays empty without -o
  // (for tools whose output may go to stdout instead).
  void describe_output(const std::string& help, const fs::path& default_path = {},
                       bool required = true);

  // This tool shares its work over MPI (lib/mpi/comm.h): run() joins the launcher's world,
  // gives each process its share of the cores, keeps the processes other than the root quiet
  // and, when one fails, ends them all. The body has the root write the outputs. A tool that
  // does not call this refuses to run as several copies under a launcher.
  void distribute() { distributed_ = true; }

  // Parses argv and runs `body`; returns the exit code. Exceptions are caught here.
  int run(int argc, char** argv, const std::function<void()>& body);

  // After parsing: argv as given, and all options with their values.
  const std::vector<std::string>& command() const { return command_; }
  io::Json params() const;
  // A manifest with schema, tool, version, command and params filled in, and in its timing the
  // machine's load (1-minute average) when the tool started and now: a time is read with the
  // load it was measured under (timing is not compared when deciding a manifest unchanged).
  io::Manifest manifest(const std::string& schema) const;
  // Collective (every process calls it): for the root's manifest timing, the number of
  // processes and each one's peak resident memory, {"processes": P, "peak_rss_mb_per_process":
  // [...]}; empty in a run of one process.
  io::Json processes_timing() const;
  // The reporter the flags ask for: a bar on a terminal or with --progress, else none.
  Progress progress();
  // Prints "<tool>: <message>" on stderr unless --quiet.
  void note(const std::string& message) const;

 private:
  std::string name_;
  CLI::App app_;
  Standard std_;
  CLI::Option* output_ = nullptr;
  std::vector<std::string> command_;
  double load_at_start_ = 0;
  std::vector<std::pair<std::string, std::function<io::Json()>>> recorders_;
  std::unique_ptr<ProgressBar> bar_;
  bool distributed_ = false;

  template <class T>
  CLI::Option* add(const std::string& flags, T& value, const std::string& help,
                   std::function<T(const std::string&, const std::string&)> parse,
                   std::function<io::Json(const T&)> to_json, const std::string& type);
};

}  // namespace tl::cli
