// `koop bench SUITE`: runs one benchmark suite, prints its table and optionally writes JSON.

#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "koop/core/error.hpp"
#include "tools/bench/harness.hpp"
#include "tools/koop/bench_mpc.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"

namespace koop::cli {

namespace {

struct BenchArgs {
  std::string suite;
  bench::SuiteOptions options;
  bool list = false;
  std::string plot;  ///< koop bench mpc: Fig. 2 c to this file
};

int run_bench(const BenchArgs& a) {
  const std::vector<bench::Suite> all = bench::suites();
  std::string known;
  for (const bench::Suite& s : all) known += (known.empty() ? "" : ", ") + s.name;
  known += ", mpc";  // the suite of tools/koop/bench_mpc.cpp (it needs il/, which tools/bench does not link)
  if (a.list) {
    for (const bench::Suite& s : all) std::cout << fmt::format("{:<10} {}\n", s.name, s.description);
    std::cout << fmt::format("{:<10} {}\n", "mpc", kBenchMpcDescription);
    return 0;
  }
  if (a.suite.empty()) throw Error(fmt::format("bench: name a suite ({})", known));
  if (a.suite == "mpc") return run_bench_mpc(a.options, a.plot);
  if (!a.plot.empty()) throw Error(fmt::format("bench: --plot draws the mpc suite only, not '{}'", a.suite));
  for (const bench::Suite& s : all)
    if (s.name == a.suite) return s.run(a.options);
  throw Error(fmt::format("bench: unknown suite '{}' (known: {})", a.suite, known));
}

}  // namespace

void add_bench(CLI::App& app, Runner& run) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* sub = app.add_subcommand("bench", "run a benchmark suite (koop bench --list shows them)");
  sub->add_option("suite", args->suite, "suite to run");
  sub->add_flag("--list", args->list, "list the suites and exit");
  sub->add_option("--json", args->options.json_path, "also write the figures to FILE as a JSON list");
  sub->add_option("--filter", args->options.filter, "run only cases whose name matches this regular expression");
  add_number(sub, "--min-time", args->options.min_time, {0.0, 3600.0, true}, "minimum seconds per case");
  sub->add_flag("--torch", args->options.torch, "also run the PyTorch side, where the suite has one");
  sub->add_option("--plot", args->plot, "mpc suite: also draw Fig. 2 c (log-scale ms over k per T) to FILE.png|.svg");
  sub->callback([args, &run] { run = [args] { return run_bench(*args); }; });
}

}  // namespace koop::cli
