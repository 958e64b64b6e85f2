// `koop bench envs`: env steps per second with random actions, next to the raw physics step.
//
// Figures are measured in pairs that run interleaved, chunk by chunk, so that both halves of a ratio see the same
// machine load:
// - single: one env runs Env::step (validation, clipping, physics, observation, reward, limits) with the resets
//   its episodes need, timed with those resets; a twin env replays the very same actions calling only
//   step_physics_only (the world step) and resets at the same steps with the resets left off its clock. Both follow
//   identical trajectories, so raw/full - 1 is what our code adds to the physics. Single-thread figures use the
//   thread's CPU time, so a busy machine (other processes on the same cores) does not distort them.
// - vec: a VecEnv of kVecEnvs copies on 1 thread and one on 2 threads step the same action batches, automatic
//   resets included, in wall-clock time (the point is what a second thread buys).

#include <benchmark/benchmark.h>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <map>
#include <regex>

#include <fmt/format.h>

#include "koop/envs/registry.hpp"
#include "koop/envs/vec_env.hpp"
#include "koop/core/error.hpp"
#include "tools/bench/harness.hpp"

namespace koop::bench {

namespace {

using Clock = std::chrono::steady_clock;

constexpr std::uint64_t kSeed = 2024;
constexpr double kChunkSeconds = 2e-3;  // aim for halves this long: the CPU clock costs a system call per read
constexpr int kActions = 4096;          // distinct random actions, cycled
constexpr int kVecEnvs = 8;
constexpr int kVecChunk = 16;     // batches per half-iteration of the vec case
constexpr int kVecBatches = 64;   // distinct random action batches, cycled

/// Seconds and steps accumulated by the last run of a case (Google Benchmark reruns a case while it sizes it).
struct PairTotals {
  double first_s = 0, second_s = 0;
  double steps = 0;  // env steps per half
};

/// CPU seconds used by the calling thread.
double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

Eigen::VectorXd random_action(envs::EnvRng& rng, const envs::EnvSpec& s) {
  Eigen::VectorXd a(s.act_dim);
  for (int j = 0; j < s.act_dim; ++j) a[j] = rng.uniform(s.act_low[j], s.act_high[j]);
  return a;
}

void single_case(benchmark::State& state, const std::string& name, PairTotals& totals) {
  totals = {};
  auto full = envs::make_env(name), raw = envs::make_env(name);
  envs::EnvRng rng(kSeed + 1);
  std::vector<Eigen::VectorXd> actions;
  for (int k = 0; k < kActions; ++k) actions.push_back(random_action(rng, full->spec()));
  Eigen::VectorXd full_obs = full->reset(kSeed), raw_obs(full->spec().obs_dim);

  // Size the chunks from a trial run of a spare env: a few milliseconds each, at least 64 steps.
  int chunk = 64;
  {
    auto probe = envs::make_env(name);
    Eigen::VectorXd obs = probe->reset(kSeed);
    const Clock::time_point start = Clock::now();
    for (int k = 0; k < 64; ++k)
      if (probe->step_into(actions[static_cast<std::size_t>(k)], obs).done()) probe->reset_into(obs);
    chunk = static_cast<int>(std::clamp(64 * kChunkSeconds / std::max(seconds_since(start), 1e-9), 64.0, 1e6));
  }
  raw->reset_into(kSeed, raw_obs);
  std::vector<char> reset_after(static_cast<std::size_t>(chunk));
  std::size_t next = 0;
  double reward = 0;
  for (auto _ : state) {
    const double full_start = thread_cpu_seconds();
    for (int c = 0; c < chunk; ++c) {
      const envs::StepInfo r = full->step_into(actions[(next + c) % kActions], full_obs);
      reward += r.reward;
      reset_after[static_cast<std::size_t>(c)] = r.done();
      if (r.done()) full->reset_into(full_obs);
    }
    const double full_s = thread_cpu_seconds() - full_start;

    // Resets are taken off the raw clock with the cheap wall clock (a CPU-clock read costs more than a reset).
    double reset_s = 0;
    const double raw_start = thread_cpu_seconds();
    for (int c = 0; c < chunk; ++c) {
      raw->step_physics_only(actions[(next + c) % kActions]);
      if (reset_after[static_cast<std::size_t>(c)]) {
        const Clock::time_point reset_start = Clock::now();
        raw->reset_into(raw_obs);
        reset_s += seconds_since(reset_start);
      }
    }
    const double raw_s = thread_cpu_seconds() - raw_start - reset_s;

    next = (next + static_cast<std::size_t>(chunk)) % kActions;
    totals.first_s += full_s;
    totals.second_s += raw_s;
    totals.steps += chunk;
    state.SetIterationTime(full_s + raw_s);
  }
  benchmark::DoNotOptimize(reward);
}

void vec_case(benchmark::State& state, const std::string& name, PairTotals& totals) {
  totals = {};
  envs::VecEnv one(envs::VecEnvDef{name, {}, kVecEnvs, 1}), two(envs::VecEnvDef{name, {}, kVecEnvs, 2});
  envs::EnvRng rng(kSeed + 2);
  std::vector<Eigen::MatrixXd> batches;
  for (int b = 0; b < kVecBatches; ++b) {
    Eigen::MatrixXd a(kVecEnvs, one.spec().act_dim);
    for (int i = 0; i < kVecEnvs; ++i) a.row(i) = random_action(rng, one.spec()).transpose();
    batches.push_back(a);
  }
  one.reset(kSeed);
  two.reset(kSeed);
  std::size_t next = 0;
  for (auto _ : state) {
    const Clock::time_point one_start = Clock::now();
    for (int c = 0; c < kVecChunk; ++c)
      benchmark::DoNotOptimize(one.step(batches[(next + c) % kVecBatches]).rewards.data());
    const double one_s = seconds_since(one_start);
    const Clock::time_point two_start = Clock::now();
    for (int c = 0; c < kVecChunk; ++c)
      benchmark::DoNotOptimize(two.step(batches[(next + c) % kVecBatches]).rewards.data());
    const double two_s = seconds_since(two_start);
    next = (next + kVecChunk) % kVecBatches;
    totals.first_s += one_s;
    totals.second_s += two_s;
    totals.steps += kVecChunk * kVecEnvs;
    state.SetIterationTime(one_s + two_s);
  }
}

double rate(double steps, double seconds) { return seconds > 0 ? steps / seconds : NAN; }

}  // namespace

int run_envs(const SuiteOptions& o) {
  const std::regex filter = case_filter(o, "envs");
  // Totals live in a map whose nodes never move, so the registered cases can keep references to them.
  std::map<std::string, std::pair<PairTotals, PairTotals>> totals;
  for (const std::string& n : envs::env_names()) {
    if (!std::regex_search(n, filter)) continue;
    auto& [single, vec] = totals[n];
    benchmark::RegisterBenchmark(("envs/" + n + "/single").c_str(),
                                 [n, &single](benchmark::State& st) { single_case(st, n, single); })
        ->UseManualTime();
    benchmark::RegisterBenchmark(("envs/" + n + "/vec").c_str(),
                                 [n, &vec](benchmark::State& st) { vec_case(st, n, vec); })
        ->UseManualTime();
  }
  if (totals.empty()) {
    std::cerr << "koop bench envs: no env matches '" << o.filter << "'\n";
    return 2;
  }
  run_registered("envs/", o.min_time);

  std::vector<std::vector<JsonField>> records;
  std::cout << fmt::format("{:<24} {:>6} {:>7} {:>12} {:>12} {:>9} {:>8}\n", "env", "mode", "threads", "steps/s",
                           "raw steps/s", "overhead", "speedup");
  for (const auto& [n, pair] : totals) {
    const PairTotals& s = pair.first;
    const PairTotals& v = pair.second;
    const double full = rate(s.steps, s.first_s), raw = rate(s.steps, s.second_s);
    const double vec1 = rate(v.steps, v.first_s), vec2 = rate(v.steps, v.second_s);
    const double overhead = raw / full - 1;  // extra time per step, as a fraction of the raw step's time
    std::cout << fmt::format("{:<24} {:>6} {:>7} {:>12.0f} {:>12.0f} {:>8.1f}%\n", n, "single", 1, full, raw,
                             100 * overhead);
    std::cout << fmt::format("{:<24} {:>6} {:>7} {:>12.0f}\n", n, "vec", 1, vec1);
    std::cout << fmt::format("{:<24} {:>6} {:>7} {:>12.0f} {:>12} {:>9} {:>7.2f}x\n", n, "vec", 2, vec2, "", "",
                             vec2 / vec1);
    records.push_back({str("env", n), str("mode", "single"), num("threads", 1), num("num_envs", 1),
                       num("steps_per_s", full), num("raw_steps_per_s", raw), num("overhead", overhead)});
    records.push_back({str("env", n), str("mode", "vec"), num("threads", 1), num("num_envs", kVecEnvs),
                       num("steps_per_s", vec1), num("raw_steps_per_s", NAN), num("speedup_vs_1_thread", 1.0)});
    records.push_back({str("env", n), str("mode", "vec"), num("threads", 2), num("num_envs", kVecEnvs),
                       num("steps_per_s", vec2), num("raw_steps_per_s", NAN), num("speedup_vs_1_thread", vec2 / vec1)});
  }
  std::cout << fmt::format(
      "single: thread CPU time, resets timed in steps/s, not in raw; vec: wall time, {} copies, automatic resets\n",
      kVecEnvs);
  if (!o.json_path.empty()) write_json(o.json_path, records);
  return 0;
}

}  // namespace koop::bench
