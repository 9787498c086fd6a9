#include "cli/tool.h"

#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <iostream>
#include <iterator>
#include <opencv2/core/utility.hpp>
#include <sstream>

#include "cli/parse.h"
#include "io/atomic.h"
#include "mpi/comm.h"
#include "util/error.h"
#include "util/load.h"
#include "util/version.h"

namespace tl::cli {
namespace {

// --params FILE: a JSON object {"long-option-name": value, ...}. Arrays give several values.
// Unknown names are errors (CLI11 is told not to allow extras).
class JsonConfig : public CLI::Config {
 public:
  std::string to_config(const CLI::App*, bool, bool, std::string) const override { return {}; }

  std::vector<CLI::ConfigItem> from_config(std::istream& in) const override {
    io::Json doc;
    try {
      doc = io::parse_json(std::string(std::istreambuf_iterator<char>(in), {}),
                           "--params: the file", "");
    } catch (const Error& e) {
      throw CLI::ConversionError(e.what());
    }
    if (!doc.is_object())
      throw CLI::ConversionError("--params: the file must hold a JSON object of option values");
    std::vector<CLI::ConfigItem> items;
    for (const auto& [key, value] : doc.items()) {
      CLI::ConfigItem item;
      item.name = key;
      if (value.is_array()) {
        for (const auto& v : value) item.inputs.push_back(scalar(key, v));
      } else {
        item.inputs.push_back(scalar(key, value));
      }
      items.push_back(std::move(item));
    }
    return items;
  }

 private:
  static std::string scalar(const std::string& key, const io::Json& v) {
    if (v.is_string()) return v.get<std::string>();
    if (v.is_number() || v.is_boolean()) return v.dump();
    throw CLI::ConversionError("--params: value of \"" + key +
                               "\" must be a string, number or boolean");
  }
};

bool stderr_is_terminal() {
  return ::isatty(STDERR_FILENO) == 1;
}

}  // namespace

Tool::Tool(std::string name, std::string synopsis, std::string examples)
    : name_(std::move(name)), app_(std::move(synopsis), name_) {
  app_.set_version_flag("--version", name_ + " (translucent) " + kVersion);
  app_.get_formatter()->column_width(34);
  if (!examples.empty()) app_.footer("\nExamples:\n" + examples);
  app_.config_formatter(std::make_shared<JsonConfig>());
  app_.set_config("--params", "", "Read option values from a JSON object {\"option\": value}")
      ->type_name("FILE");
  app_.allow_config_extras(false);

  output_ = option("-o,--output", std_.output, "Output path");
  // Flags that change how a tool runs but not what it writes stay out of the manifest, so
  // that a re-run with other --threads or --quiet keeps the manifest byte-identical.
  app_.add_flag("--overwrite", std_.overwrite, "Replace an existing output");
  auto* seed = app_.add_option_function<std::string>(
      "--seed", [this](const std::string& s) { std_.seed = parse_uint64(s, "--seed"); },
      "Seed of every random choice (same seed, same bytes)");
  seed->type_name("UINT")->default_str(std::to_string(std_.seed));
  recorders_.emplace_back("seed", [this] { return io::Json(std_.seed); });
  option("--threads", std_.threads, "Worker threads; 0 uses every core", 0, 4096);
  recorders_.pop_back();
  app_.add_flag("-q,--quiet", std_.quiet, "Print nothing but errors");
  app_.add_flag("--progress", std_.progress,
                "Show progress on stderr even when it is not a terminal");
}

template <class T>
CLI::Option* Tool::add(const std::string& flags, T& value, const std::string& help,
                       std::function<T(const std::string&, const std::string&)> parse,
                       std::function<io::Json(const T&)> to_json, const std::string& type) {
  auto long_name = std::make_shared<std::string>();
  auto* opt = app_.add_option_function<std::string>(
      flags, [&value, parse, long_name](const std::string& s) { value = parse(s, *long_name); },
      help);
  *long_name = "--" + opt->get_lnames().front();
  opt->type_name(type)->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  opt->default_str(to_json(value).is_string() ? to_json(value).template get<std::string>()
                                              : to_json(value).dump());
  recorders_.emplace_back(opt->get_lnames().front(), [&value, to_json] { return to_json(value); });
  return opt;
}

CLI::Option* Tool::option(const std::string& flags, int& value, const std::string& help,
                          std::int64_t min, std::int64_t max) {
  return add<int>(
      flags, value, help,
      [min, max](const std::string& s, const std::string& w) {
        return static_cast<int>(parse_int(s, w, min, max));
      },
      [](const int& v) { return io::Json(v); }, "INT");
}

CLI::Option* Tool::option(const std::string& flags, double& value, const std::string& help) {
  return add<double>(
      flags, value, help, parse_double, [](const double& v) { return io::Json(v); }, "FLOAT");
}

CLI::Option* Tool::option(const std::string& flags, std::string& value, const std::string& help) {
  return add<std::string>(
      flags, value, help, [](const std::string& s, const std::string&) { return s; },
      [](const std::string& v) { return io::Json(v); }, "TEXT");
}

CLI::Option* Tool::option(const std::string& flags, std::vector<std::string>& values,
                          const std::string& help) {
  auto* opt = app_.add_option(flags, values, help);
  opt->type_name("TEXT")
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
      ->allow_extra_args(false);
  recorders_.emplace_back(opt->get_lnames().front(), [&values] { return io::Json(values); });
  return opt;
}

CLI::Option* Tool::option(const std::string& flags, fs::path& value, const std::string& help) {
  return add<fs::path>(
      flags, value, help,
      [](const std::string& s, const std::string& w) {
        if (s.empty()) throw UsageError(w + ": the path is empty");
        return fs::path(s);
      },
      [](const fs::path& v) { return io::Json(v.string()); }, "PATH");
}

CLI::Option* Tool::option(const std::string& flags, Size& value, const std::string& help) {
  return add<Size>(
      flags, value, help, parse_size, [](const Size& v) { return io::Json(to_string(v)); }, "WxH");
}

CLI::Option* Tool::option(const std::string& flags, Rect& value, const std::string& help) {
  return add<Rect>(
      flags, value, help, parse_rect,
      [](const Rect& v) { return io::Json(v.empty() ? "all" : to_string(v)); }, "X,Y,W,H");
}

CLI::Option* Tool::flag(const std::string& flags, bool& value, const std::string& help) {
  auto* opt = app_.add_flag(flags, value, help);
  recorders_.emplace_back(opt->get_lnames().front(), [&value] { return io::Json(value); });
  return opt;
}

void Tool::describe_output(const std::string& help, const fs::path& default_path, bool required) {
  output_->description(help);
  std_.output = default_path;
  if (!default_path.empty())
    output_->default_str(default_path.string());
  else if (required)
    output_->required();
}

io::Json Tool::params() const {
  io::Json p = io::Json::object();
  for (const auto& [name, get] : recorders_) p[name] = get();
  return p;
}

io::Manifest Tool::manifest(const std::string& schema) const {
  io::Manifest m(schema, name_, command_, params());
  m.timing()["load_average_start"] = load_at_start_;
  m.timing()["load_average_end"] = load_average();
  return m;
}

Progress Tool::progress() {
  if (std_.quiet) return {};
  const bool terminal = stderr_is_terminal();
  if (!terminal && !std_.progress) return {};
  bar_ = std::make_unique<ProgressBar>(name_, terminal);
  return [bar = bar_.get()](double f, std::string_view m) { return (*bar)(f, m); };
}

void Tool::note(const std::string& message) const {
  if (!std_.quiet) std::cerr << name_ << ": " << message << "\n";
}

io::Json Tool::processes_timing() const {
  const std::vector<double> peaks = mpi::gather(peak_rss_mb());
  if (mpi::size() == 1) return io::Json::object();
  return {{"processes", mpi::size()}, {"peak_rss_mb_per_process", peaks}};
}

int Tool::run(int argc, char** argv, const std::function<void()>& body) {
  command_.assign(argv, argv + argc);
  load_at_start_ = load_average();
  // The program's name, not where it was run from, so manifests do not depend on the path.
  if (!command_.empty()) command_[0] = name_;
  // Leaves the world on every way out but an abort.
  struct Leave {
    ~Leave() { mpi::finalize(); }
  } leave;
  // An error in the options is the same on every process: the root says it and all exit.
  // Any other, once the body runs, may be one process's alone while the rest wait for it (an
  // output that exists on one machine's disk), so the world is ended; a process other than
  // the root waits a moment first, so that an error they all share is said once, by the root,
  // whose abort ends the rest.
  auto fail = [this](const std::string& message, int code, bool uniform = false) {
    if (bar_) bar_->finish();
    if (mpi::size() == 1) {
      std::cerr << name_ << ": error: " << message << "\n";
      return code;
    }
    if (mpi::root()) {
      std::cerr << name_ << ": error: " << message << "\n";
    } else if (!uniform) {
      ::usleep(500000);
      std::cerr << name_ << ": error: process " << mpi::rank() << ": " << message << "\n";
    }
    if (!uniform) mpi::abort(code);
    return code;
  };
  try {
    if (distributed_) {
      mpi::init(argc, argv);
    } else if (mpi::launched_size() > 1) {
      throw UsageError(name_ + " runs as one process, and " + std::to_string(mpi::launched_size()) +
                           " copies of it were started",
                       "run it without mpirun or srun (docs/scaling.md lists the tools that "
                       "share their work)");
    }
    try {
      app_.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
      return mpi::root() ? app_.exit(e) : 0;
    } catch (const CLI::CallForAllHelp& e) {
      return mpi::root() ? app_.exit(e) : 0;
    } catch (const CLI::CallForVersion& e) {
      return mpi::root() ? app_.exit(e) : 0;
    } catch (const CLI::ParseError& e) {
      return fail(std::string(e.what()) + "; run '" + name_ + " --help' for usage", 2,
                  /*uniform=*/true);
    }
    if (auto* cfg = app_.get_config_ptr(); cfg && cfg->count() > 0)
      std_.params_file = cfg->as<std::string>();
    if (!mpi::root()) {
      std_.quiet = true;
      std_.progress = false;
    }
    // Every core this process may run on; the processes of a world on one machine share its
    // cores unless the launcher bound each to its own (OpenMPI's default), which the count of
    // cores this process may use already says.
    int threads = std_.threads > 0 ? std_.threads : omp_get_num_procs();
    if (std_.threads == 0 && omp_get_num_procs() == int(::sysconf(_SC_NPROCESSORS_ONLN)))
      threads = std::max(1, threads / mpi::local_size());
    omp_set_num_threads(threads);
    cv::setNumThreads(threads);
    body();
    if (bar_) bar_->finish();
    return 0;
  } catch (const UsageError& e) {
    return fail(e.message() + (e.hint().empty() ? "; run '" + name_ + " --help' for usage" : ""),
                2);
  } catch (const Error& e) {
    return fail(e.message(), 1);
  } catch (const std::bad_alloc&) {
    return fail("out of memory; try a smaller problem or a memory budget option", 1);
  } catch (const std::exception& e) {
    return fail(std::string("internal error: ") + e.what() + "; please report it", 1);
  }
}

}  // namespace tl::cli
