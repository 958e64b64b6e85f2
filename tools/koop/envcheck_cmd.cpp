// `koop envcheck`: drives every env (or the ones named) with hostile action streams — random beyond the bounds,
// saturating bang-bang, and huge finite values — and counts what comes back. An env passes with no exception and
// no non-finite observation or reward; physics blow-ups are allowed, as long as they end the episode with the flag.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "koop/envs/registry.hpp"
#include "koop/core/text.hpp"
#include "koop/envs/vec_env.hpp"
#include "koop/core/error.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"
#include "tools/koop/format.hpp"

namespace koop::cli {

namespace {

struct EnvCheckArgs {
  std::vector<std::string> envs;
  std::int64_t steps = 1000000;
  double seconds = 0;  // > 0: each env and stream stops after this much time (the cloth steps in milliseconds)
  int copies = 4, threads = 2;
  std::int64_t seed = 1;
};

enum class Stream { Random, Saturating, Extreme };
constexpr Stream kStreams[] = {Stream::Random, Stream::Saturating, Stream::Extreme};

const char* stream_name(Stream s) {
  return s == Stream::Random ? "random" : s == Stream::Saturating ? "saturating" : "extreme";
}

struct Tally {
  std::int64_t steps = 0, episodes = 0, physics_errors = 0, non_finite = 0;
  std::string error;
  double seconds = 0;
};

/// Runs `steps` steps (over all copies) of one env under one action stream, or fewer if `seconds` runs out.
Tally drive(const std::string& env, const EnvCheckArgs& a, Stream stream) {
  Tally t;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    envs::VecEnv v(envs::VecEnvDef{env, {}, a.copies, a.threads});
    const envs::EnvSpec& spec = v.spec();
    envs::EnvRng rng(static_cast<std::uint64_t>(a.seed) * 3 + static_cast<std::uint64_t>(stream));
    if (!v.reset(static_cast<std::uint64_t>(a.seed)).allFinite()) ++t.non_finite;
    Eigen::MatrixXd action = Eigen::MatrixXd::Zero(a.copies, spec.act_dim);
    Eigen::ArrayXXi hold = Eigen::ArrayXXi::Zero(a.copies, spec.act_dim);  // saturating: steps left at this sign
    while (t.steps < a.steps &&
           (a.seconds <= 0 || std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < a.seconds)) {
      for (Eigen::Index i = 0; i < action.rows(); ++i)
        for (Eigen::Index j = 0; j < action.cols(); ++j) {
          const double high = spec.act_high[j], low = spec.act_low[j];
          switch (stream) {
            case Stream::Random: action(i, j) = rng.uniform(-1.5, 1.5) * std::max(std::abs(low), std::abs(high)); break;
            case Stream::Saturating:
              if (hold(i, j)-- <= 0) {
                action(i, j) = rng.uniform(0, 1) < 0.5 ? low : high;
                hold(i, j) = static_cast<int>(rng.uniform(1, 50));
              }
              break;
            case Stream::Extreme: {
              const double u = rng.uniform(0, 1);
              action(i, j) = u < 0.4 ? 1e300 : u < 0.8 ? -1e300 : u < 0.9 ? 0.0 : rng.uniform(-1e6, 1e6);
              break;
            }
          }
        }
      const envs::VecStep& out = v.step(action);
      if (!out.observations.allFinite() || !out.rewards.allFinite()) ++t.non_finite;
      t.physics_errors += out.physics_error.count();
      t.episodes += static_cast<std::int64_t>(out.finished.size());
      t.steps += a.copies;
    }
  } catch (const std::exception& e) {
    t.error = e.what();
  }
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return t;
}

int run_envcheck(const EnvCheckArgs& a) {
  const std::vector<std::string> known = envs::env_names();
  std::vector<std::string> names = a.envs.empty() ? known : a.envs;
  for (const std::string& n : names)
    if (std::find(known.begin(), known.end(), n) == known.end())
      throw Error(fmt::format("envcheck: unknown env '{}' (known: {})", shown(n), join(known)));
  std::cout << fmt::format("{:<26} {:<11} {:>9} {:>9} {:>14} {:>11} {:>9}  {}\n", "env", "actions", "steps",
                           "episodes", "physics errors", "non-finite", "steps/s", "result");
  int failed = 0;
  for (const std::string& env : names)
    for (Stream stream : kStreams) {
      const Tally t = drive(env, a, stream);
      const bool ok = t.error.empty() && t.non_finite == 0;
      failed += !ok;
      std::cout << fmt::format("{:<26} {:<11} {:>9} {:>9} {:>14} {:>11} {:>9}  {}\n", env, stream_name(stream),
                               si(static_cast<double>(t.steps)), t.episodes, t.physics_errors, t.non_finite,
                               si(static_cast<double>(t.steps) / std::max(t.seconds, 1e-9)),
                               ok ? "ok" : t.error.empty() ? "FAIL: non-finite output" : "FAIL: " + t.error)
                << std::flush;
    }
  std::cout << fmt::format("{} of {} checks passed\n", names.size() * std::size(kStreams) - failed,
                           names.size() * std::size(kStreams));
  return failed ? 1 : 0;
}

}  // namespace

void add_envcheck(CLI::App& app, Runner& run) {
  auto a = std::make_shared<EnvCheckArgs>();
  CLI::App* sub =
      app.add_subcommand("envcheck", "drive envs with random, saturating and extreme actions; count non-finite output");
  sub->add_option("--env", a->envs, "env to check (repeatable; default: every registered env)");
  add_number(sub, "--steps", a->steps, {1, std::int64_t{1} << 40}, "steps per env and action stream (default 1000000)");
  add_number(sub, "--seconds", a->seconds, {0.0, 86400.0, true},
             "stop each env and action stream after this many seconds, steps done or not (default: no limit)");
  add_number(sub, "--envs", a->copies, {1, 256}, "parallel copies (default 4)");
  add_number(sub, "--threads", a->threads, {1, 256}, "stepping threads (default 2)");
  add_number(sub, "--seed", a->seed, 0, "seed of the episodes and the actions");
  sub->callback([a, &run] { run = [a] { return run_envcheck(*a); }; });
}

}  // namespace koop::cli
