// `koop bench sac`: SAC gradient steps per second (critics, actor, entropy coefficient and targets, on a replay
// batch) at the paper's locomotion sizes, next to the same multiply-adds done as bare Eigen matrix products.
//
// Each case runs its two halves interleaved, chunk by chunk, so that both see the same machine load: the update as
// rl::Sac does it (tape, activations, losses, Adam, Polyak averaging) and the dense products alone — every forward
// product of the update's networks and the backward products the update needs (weight gradients where weights
// learn, input gradients where an adjoint flows on). sac/gemm is the floor the tape would reach with no overhead;
// the GFLOP/s column counts 2 flops per multiply-add of that list. The update's rate is read against the cores'
// float FMA peak (fma_peak.hpp) at the case's thread count, measured in the same run: the "floor" rows and the "of
// peak" column.

#include <benchmark/benchmark.h>

#include <chrono>
#include <iostream>
#include <map>
#include <regex>

#include <fmt/format.h>

#include "koop/rl/run.hpp"
#include "koop/rl/sac.hpp"
#include "tools/bench/fma_peak.hpp"
#include "tools/bench/harness.hpp"

namespace koop::bench {

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kChunk = 4;  // updates per half-iteration

/// One dense product a (r x k) times b (k x c), as the update has it.
struct Product {
  Index r, k, c;
};

/// The products of one pass of an MLP over N rows: forward, and optionally the backward ones.
void mlp_products(std::vector<Product>& out, const std::vector<Index>& widths, Index n, bool forward, bool weight_grads,
                  bool input_grads, bool first_input_grad) {
  for (std::size_t l = 0; l + 1 < widths.size(); ++l) {
    const Index in = widths[l], o = widths[l + 1];
    if (forward) out.push_back({n, in, o});                          // X W
    if (weight_grads) out.push_back({in, n, o});                     // X^T dY
    if (input_grads && (l > 0 || first_input_grad)) out.push_back({n, o, in});  // dY W^T
  }
}

/// Every product of one SAC update with an mlp actor (obs n, actions m, hidden widths, batch N).
std::vector<Product> update_products(Index obs, Index act, const std::vector<Index>& hidden, Index batch) {
  std::vector<Index> q{obs + act}, pi{obs};
  q.insert(q.end(), hidden.begin(), hidden.end());
  pi.insert(pi.end(), hidden.begin(), hidden.end());
  q.push_back(1);
  pi.push_back(2 * act);
  std::vector<Product> p;
  mlp_products(p, pi, batch, true, false, false, false);  // target: a' ~ pi(s')
  for (int i = 0; i < 2; ++i) mlp_products(p, q, batch, true, false, false, false);  // Q1', Q2'
  for (int i = 0; i < 2; ++i) mlp_products(p, q, batch, true, true, true, false);    // critics
  mlp_products(p, pi, batch, true, true, true, false);                               // actor
  for (int i = 0; i < 2; ++i) mlp_products(p, q, batch, true, false, true, true);    // Q(s, a~) into a~
  return p;
}

double multiply_adds(const std::vector<Product>& ps) {
  double total = 0;
  for (const Product& p : ps) total += static_cast<double>(p.r) * static_cast<double>(p.k) * static_cast<double>(p.c);
  return total;
}

struct Totals {
  double update_s = 0, gemm_s = 0, updates = 0;
  double multiply_adds = 0;
  bool exact_count = true;  // false for Koopman actors (their recursion is left out of the count)
};

void sac_case(benchmark::State& state, const std::string& env, rl::PolicyKind kind, int threads, Totals& totals) {
  rl::TrainConfig c;
  c.env = env;
  c.algo = "sac";
  c.policy.kind = kind;
  c.sac.buffer_size = 2000;
  c.sac.learning_starts = 1'000'000'000;  // iterate() only collects (random actions)
  c.sac.steps_per_iteration = 1000;
  c.sac.update_threads = threads;
  c.policy.koopman.phi_hidden = c.sac.actor_hidden;
  std::unique_ptr<rl::Run> run = rl::make_run(c);
  auto& sac = dynamic_cast<rl::Sac&>(*run->learner);
  sac.iterate();
  const envs::EnvSpec& spec = run->env->spec();
  const std::vector<Product> products = update_products(spec.obs_dim, spec.act_dim, c.sac.critic_hidden, c.sac.batch_size);
  std::vector<Eigen::MatrixXf> a, b, out;
  for (const Product& p : products) {
    a.push_back(Eigen::MatrixXf::Random(p.r, p.k));
    b.push_back(Eigen::MatrixXf::Random(p.k, p.c));
    out.push_back(Eigen::MatrixXf::Zero(p.r, p.c));
  }
  totals = {};
  totals.multiply_adds = multiply_adds(products);
  totals.exact_count = kind == rl::PolicyKind::Mlp;
  Rng rng(9);
  rl::ReplayBatch batch;
  rl::IterationStats s;
  for (auto _ : state) {
    const Clock::time_point t0 = Clock::now();
    for (int k = 0; k < kChunk; ++k) {
      sac.replay().sample(rng, c.sac.batch_size, batch);
      sac.update(batch, s);
    }
    const double update_s = seconds_since(t0);
    const Clock::time_point t1 = Clock::now();
    for (int k = 0; k < kChunk; ++k)
      for (std::size_t i = 0; i < products.size(); ++i) out[i].noalias() = a[i] * b[i];
    const double gemm_s = seconds_since(t1);
    benchmark::DoNotOptimize(out.front().data());
    totals.update_s += update_s;
    totals.gemm_s += gemm_s;
    totals.updates += kChunk;
    state.SetIterationTime(update_s + gemm_s);
  }
}

}  // namespace

int run_sac(const SuiteOptions& o) {
  const std::regex filter = case_filter(o, "sac");
  std::map<std::string, Totals> totals;  // nodes never move: the registered cases keep references
  for (const std::string env : {"HalfCheetah", "Ant", "Pendulum"})
    for (rl::PolicyKind kind : {rl::PolicyKind::Mlp, rl::PolicyKind::Koopman})
      for (int threads : {1, 2}) {
        const std::string name = fmt::format("sac/{}/{}/{}t", env, rl::policy_kind_name(kind), threads);
        if (!std::regex_search(name, filter)) continue;
        Totals& t = totals[name];
        benchmark::RegisterBenchmark(name.c_str(),
                                     [env, kind, threads, &t](benchmark::State& st) { sac_case(st, env, kind, threads, t); })
            ->UseManualTime();
      }
  if (totals.empty()) {
    std::cerr << "koop bench sac: no case matches '" << o.filter << "'\n";
    return 2;
  }
  run_registered("sac/", o.min_time);
  std::vector<std::vector<JsonField>> records;
  // The floor: the float FMA peak at 1 and 2 threads, measured after the cases so that they ran on cool cores too.
  std::map<int, FmaPeak> peak;
  for (int threads : {1, 2}) {
    peak[threads] = fma_peak(threads, o.min_time);
    const std::string name = fmt::format("sac/floor/fma-peak/{}t", threads);
    std::cout << fmt::format("{:<30} {:>9.1f} GFLOP/s (float multiply-adds in registers, {} x {} lanes)\n", name,
                             peak[threads].gflops, vector_isa_name(), peak[threads].lanes);
    records.push_back({str("case", name), num("gflops", peak[threads].gflops), num("floor_gflops", peak[threads].gflops),
                       num("threads", threads)});
  }
  std::cout << fmt::format("{:<30} {:>10} {:>10} {:>9} {:>9} {:>9} {:>7} {:>8}\n", "case (batch 256, [256, 256])",
                           "updates/s", "gemm-only/s", "GMAC/upd", "GFLOP/s", "gemm GF/s", "ratio", "of peak");
  for (const auto& [name, t] : totals) {
    const double ups = t.updates / t.update_s, gps = t.updates / t.gemm_s;
    const double gflops = 2 * t.multiply_adds * ups / 1e9, gemm_gflops = 2 * t.multiply_adds * gps / 1e9;
    const double floor_gflops = peak[name.ends_with("/2t") ? 2 : 1].gflops;
    std::cout << fmt::format("{:<30} {:>10.1f} {:>10.1f} {:>9.3f} {:>9.1f} {:>9.1f} {:>6.2f}x {:>7.1f}%{}\n", name, ups,
                             gps, t.multiply_adds / 1e9, gflops, gemm_gflops, gps / ups, 100 * gflops / floor_gflops,
                             t.exact_count ? "" : " *");
    records.push_back({str("case", name), num("updates_per_s", ups), num("gemm_only_per_s", gps),
                       num("multiply_adds", t.multiply_adds), num("gflops", gflops), num("gemm_gflops", gemm_gflops),
                       num("floor_gflops", floor_gflops)});
  }
  std::cout << "wall time; Nt: sac.update_threads = N; gemm-only: the update's products on one thread;"
               " ratio = update time / their time; of peak = GFLOP/s / the fma-peak row at the same thread count;"
               " * the Koopman recursion and phi's extra passes are not in the count\n";
  if (!o.json_path.empty()) write_json(o.json_path, records);
  return 0;
}

}  // namespace koop::bench
