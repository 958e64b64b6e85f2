// `koop gradcheck`: runs every registered gradient check and prints a table; exits 1 if any check fails.

#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "koop/koopman/gradcheck_koopman.hpp"
#include "koop/nn/gradcheck_nn.hpp"
#include "koop/tape/gradcheck.hpp"
#include "tools/bench/harness.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"

namespace koop::cli {

namespace {

struct GradcheckArgs {
  std::vector<std::string> ops;
  std::string json;
  std::uint64_t seed = 1;
  bool list = false;
};

GradcheckRegistry all_cases() {
  GradcheckRegistry r;
  register_tape_cases(r);
  nn::register_nn_cases(r);
  koopman::register_koopman_cases(r);
  return r;
}

int run_gradcheck(const GradcheckArgs& a) {
  const GradcheckRegistry registry = all_cases();
  if (a.list) {
    for (const GradcheckCase& c : registry.cases()) std::cout << fmt::format("{:<8} {}\n", c.group, c.name);
    return 0;
  }
  std::vector<const GradcheckCase*> chosen;
  for (const std::string& name : a.ops) {
    const GradcheckCase* c = registry.find(name);
    if (!c) throw Error(fmt::format("gradcheck: unknown op '{}' (koop gradcheck --list shows the {} known checks)", name,
                                    registry.cases().size()));
    chosen.push_back(c);
  }
  if (a.ops.empty())
    for (const GradcheckCase& c : registry.cases()) chosen.push_back(&c);

  GradcheckOptions options;
  options.seed = a.seed;
  std::cout << fmt::format("{:<32} {:<26} {:>12} {:>12}  {}\n", "op", "shapes", "max abs err", "max rel err", "result");
  std::vector<std::vector<bench::JsonField>> records;
  std::vector<GradcheckResult> failures;
  for (const GradcheckCase* c : chosen) {
    GradcheckResult r = c->run(options);
    r.name = c->name;
    std::cout << fmt::format("{:<32} {:<26} {:>12.2e} {:>12.2e}  {}\n", r.name, r.shapes, r.max_abs_err, r.max_rel_err,
                             r.pass ? "pass" : "FAIL")
              << std::flush;
    records.push_back({bench::str("op", r.name), bench::str("shapes", r.shapes), bench::num("max_abs_err", r.max_abs_err),
                       bench::num("max_rel_err", r.max_rel_err), {"pass", r.pass ? "true" : "false"},
                       {"repeat_ok", r.repeat_ok ? "true" : "false"}, {"linear_ok", r.linear_ok ? "true" : "false"},
                       bench::str("worst", r.worst), bench::str("error", r.error)});
    if (!r.pass) failures.push_back(r);
  }
  for (const GradcheckResult& r : failures) {
    std::cout << fmt::format("\nFAIL {}: worst element {}", r.name, r.worst);
    if (!r.repeat_ok) std::cout << "; backward run twice disagrees";
    if (!r.linear_ok) std::cout << "; a doubled seed does not double the gradient";
    if (!r.error.empty()) std::cout << "; error: " << r.error;
    std::cout << "\n";
  }
  std::cout << fmt::format("\n{} of {} checks passed (seed {})\n", chosen.size() - failures.size(), chosen.size(), a.seed);
  if (!a.json.empty()) bench::write_json(a.json, records);
  return failures.empty() ? 0 : 1;
}

}  // namespace

void add_gradcheck(CLI::App& app, Runner& run) {
  auto args = std::make_shared<GradcheckArgs>();
  CLI::App* sub = app.add_subcommand("gradcheck", "check every op's gradient against central differences");
  sub->add_option("--op", args->ops, "check only this op (repeatable; see --list)");
  sub->add_flag("--list", args->list, "list the registered checks and exit");
  add_number(sub, "--seed", args->seed, 0, "seed for inputs and output seeds");
  sub->add_option("--json", args->json, "also write the results to FILE as a JSON list");
  sub->callback([args, &run] { run = [args] { return run_gradcheck(*args); }; });
}

}  // namespace koop::cli
