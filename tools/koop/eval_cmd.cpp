// `koop eval`: runs a checkpoint's policy for whole episodes and prints mean +- std return and length.

#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "koop/envs/registry.hpp"
#include "koop/rl/evaluate.hpp"
#include "koop/rl/run.hpp"
#include "tools/bench/harness.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"

namespace koop::cli {

namespace {

struct EvalArgs {
  std::string checkpoint, json;
  std::vector<std::string> options;  // KEY=VALUE env options over the run's own
  int episodes = 10;
  std::int64_t seed = 1;
  bool deterministic = false;
};

int run_eval(const EvalArgs& a) {
  rl::LoadedPolicy p = rl::load_policy(a.checkpoint);
  envs::EnvOptions options = p.config.env_options;
  for (const std::string& o : a.options) {
    const std::size_t eq = o.find('=');
    if (eq == std::string::npos || eq == 0)
      throw Error(fmt::format("koop eval: --option takes KEY=VALUE, got '{}'", o));
    options[o.substr(0, eq)] = o.substr(eq + 1);
  }
  std::unique_ptr<envs::Env> env = envs::make_env(p.config.env, options);
  rl::EvalResult r = rl::evaluate(*env, *p.policy, *p.obs_norm, a.episodes, a.deterministic,
                                  static_cast<std::uint64_t>(a.seed));
  double len_sq = 0;
  for (double l : r.lengths) len_sq += (l - r.mean_length) * (l - r.mean_length);
  std::cout << fmt::format("{} {} ({}): return {:.1f} +- {:.1f}, length {:.1f} +- {:.1f} over {} episodes\n",
                           p.config.env, rl::policy_kind_name(p.config.policy.kind),
                           a.deterministic ? "deterministic" : "stochastic", r.mean_return, r.std_return,
                           r.mean_length, std::sqrt(len_sq / std::max<std::size_t>(1, r.lengths.size())), a.episodes);
  if (r.successes) std::cout << fmt::format("success: {} of {} episodes\n", *r.successes, a.episodes);
  std::string returns;
  for (double x : r.returns) returns += fmt::format("{}{:.6g}", returns.empty() ? "" : ", ", x);
  if (!a.json.empty())
    bench::write_json(a.json, {{bench::num("mean_return", r.mean_return), bench::num("std_return", r.std_return),
                                bench::num("mean_length", r.mean_length),
                                bench::num("episodes", static_cast<double>(a.episodes)),
                                bench::str("env", p.config.env),
                                bench::str("policy", rl::policy_kind_name(p.config.policy.kind)),
                                {"deterministic", a.deterministic ? "true" : "false"},
                                {"successes", r.successes ? std::to_string(*r.successes) : "null"},
                                {"returns", "[" + returns + "]"}}});
  return 0;
}

}  // namespace

void add_eval(CLI::App& app, Runner& run) {
  auto a = std::make_shared<EvalArgs>();
  CLI::App* sub = app.add_subcommand("eval", "evaluate a trained policy");
  sub->add_option("--checkpoint", a->checkpoint, "checkpoint file (RUN_DIR/checkpoints/best.koop)")->required();
  add_number(sub, "--episodes", a->episodes, {1, 1000000}, "episodes to run");
  sub->add_flag("--deterministic", a->deterministic, "use the mean action instead of sampling");
  add_number(sub, "--seed", a->seed, 0, "seed of the episodes");
  sub->add_option("--json", a->json, "also write the result to FILE (with every episode's return)");
  sub->add_option("--option", a->options,
                  "KEY=VALUE: an env option over the run's own (repeatable), e.g. start_deg=-40 for Pivoting");
  sub->callback([a, &run] { run = [a] { return run_eval(*a); }; });
}

}  // namespace koop::cli
