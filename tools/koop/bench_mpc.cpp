// `koop bench mpc`: the paper's Fig. 2 (c) on MpcPendulum's sizes (n 3, m 1, |u| <= 2), float, batch 1. For each
// embedding size k and horizon T it times one action of the Koopman policy (φ, the Riccati recursion and the
// output on a tape, nothing cached), and for each T one action of differentiable MPC: the box-constrained iLQR of
// il/ilqr.hpp, cold-started at u = 0, at 32 and 128 iterations, over a dynamics network of φ's size fitted to
// MpcPendulum transitions. The +grad columns add the backward pass: through the policy for the Koopman side, and
// through the recorded last LQR (Ilqr::record) for the MPC side, into every weight and the cost's weights.

#include "tools/koop/bench_mpc.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <regex>

#include <fmt/format.h>

#include "koop/envs/registry.hpp"
#include "koop/il/behaviour_cloning.hpp"
#include "koop/il/ilqr.hpp"
#include "koop/koopman/koopman_lqr.hpp"
#include "koop/nn/optim.hpp"
#include "tools/draw/figure.hpp"
#include "tools/draw/picture.hpp"

namespace koop::cli {

namespace {

using Mf = Matrix<float>;
using Vf = Eigen::VectorXf;
using bench::Measurement;

constexpr Index kState = 3, kAction = 1, kHidden = 64;
constexpr float kBound = 2;
constexpr double kTheta = 2.0, kThetaDot = 0.5;  // the state every action is computed for
const std::vector<Index> kLatents = {4, 8, 16, 32, 64};
const std::vector<int> kHorizons = {5, 10, 20, 50};
const std::vector<int> kIterations = {32, 128};

/// The dynamics network (n + m) -> 64 -> 64 -> n (tanh) of x' = x + net([x u]), fitted by Adam to the transitions
/// of uniformly random torques on MpcPendulum. Returns the fit's mean-square error and that of x' = x.
std::pair<double, double> fit_dynamics(nn::Mlp<float>& net) {
  auto env = envs::make_env("MpcPendulum");
  Rng act_rng(5);
  const il::ExpertDataset data = il::collect_expert(
      *env, [&](const Eigen::VectorXd&, Eigen::VectorXd& a) { a[0] = act_rng.uniform(-kBound, kBound); }, 40, 100, 3);
  const Index rows = data.obs.rows();
  Mf inputs(rows, kState + kAction);
  inputs << data.obs.cast<float>(), data.actions.cast<float>();
  const Mf deltas = (data.next_obs - data.obs).cast<float>();
  nn::ParamList<float> params;
  net.collect(params);
  nn::Adam<float> adam(params, 3e-3);
  Rng rng(7);
  Tape<float> t;
  constexpr Index batch = 256;
  Mf xb(batch, kState + kAction), yb(batch, kState);
  for (int it = 0; it < 1500; ++it) {
    for (Index r = 0; r < batch; ++r) {
      const Index i = static_cast<Index>(rng.below(static_cast<std::uint64_t>(rows)));
      xb.row(r) = inputs.row(i);
      yb.row(r) = deltas.row(i);
    }
    adam.zero_grad();
    t.backward(mse(net(t, t.constant(xb)), t.constant(yb)));
    adam.step();
    t.reset();
  }
  nn::Mlp<float>::Workspace ws;
  const Mf pred = net.infer(inputs, ws);
  return {static_cast<double>((pred - deltas).squaredNorm()) / static_cast<double>(deltas.size()),
          static_cast<double>(deltas.squaredNorm()) / static_cast<double>(deltas.size())};
}

Vf start_state() { return Vf{{static_cast<float>(std::cos(kTheta)), static_cast<float>(std::sin(kTheta)), float(kThetaDot)}}; }

koopman::KoopmanLqr<float>::Def koopman_def(Index latent, int horizon) {
  koopman::KoopmanLqr<float>::Def d;
  d.state_dim = kState;
  d.action_dim = kAction;
  d.latent_dim = latent;
  d.horizon = horizon;
  d.phi_hidden = {kHidden, kHidden};
  d.decoder = false;
  return d;
}

/// MpcPendulum's cost over τ = (cos θ, sin θ, θ̇, u): C = diag(exp(log_w)) with log_w = log(1, 1, 0.1, 0.001),
/// c = (−1, 0, 0, 0); log_w is a parameter so the +grad case differentiates the cost too.
struct MpcCase {
  nn::Mlp<float>& net;
  il::NnDynamics<float> dynamics;
  Param<float> log_w{"log_w", Mf{{0.f}, {0.f}, {std::log(0.1f)}, {std::log(0.001f)}}};
  Mf c{{-1.f}, {0.f}, {0.f}, {0.f}};
  il::Ilqr<float> solver;
  Tape<float> tape;
  il::IlqrSolution<float> last;

  static il::IlqrDef def(int horizon, int iterations, bool stop_early) {
    il::IlqrDef d;
    d.horizon = horizon;
    d.iterations = iterations;
    d.stop_when_converged = stop_early;
    return d;
  }
  MpcCase(nn::Mlp<float>& network, int horizon, int iterations, bool stop_early = false)
      : net(network), dynamics(network, kState, kAction, true),
        solver(dynamics, il::QuadCost<float>{Mf(log_w.value.array().exp().matrix().asDiagonal()), c},
               Vf::Constant(kAction, -kBound), Vf::Constant(kAction, kBound), def(horizon, iterations, stop_early)) {}

  /// One action: the solve from the start state, cold.
  float act() {
    last = solver.solve(start_state());
    return last.u(0, 0);
  }
  /// One action and its gradient with respect to the dynamics weights and the cost weights.
  float act_and_grad() {
    last = solver.solve(start_state());
    const il::IlqrTape<float> out = solver.record(tape, last, tape.constant(start_state().transpose()),
                                                  diag(exp(tape.param(log_w))), tape.constant(c));
    tape.backward(slice(out.u, 0, 0, 1, kAction));
    const float u0 = out.u.value()(0, 0);
    tape.reset();
    return u0;
  }
};

struct KoopCase {
  koopman::KoopmanLqr<float> policy;
  Tape<float> tape;
  Mf x = start_state().transpose();
  KoopCase(Index latent, int horizon, Rng& rng) : policy("policy", koopman_def(latent, horizon), rng) {}

  float act() {
    const float u = policy.policy(tape, tape.constant(x)).value()(0, 0);
    tape.reset();
    return u;
  }
  float act_and_grad() {
    const Var<float> u = policy.policy(tape, tape.constant(x));
    tape.backward(sum(u));
    const float v = u.value()(0, 0);
    tape.reset();
    return v;
  }
};

std::string row_key(Index k, int horizon) { return fmt::format("k{}_T{}", k, horizon); }

/// Times fn with Google Benchmark under `name`; milliseconds per call.
template <class F>
double time_ms(const std::string& name, double min_time, F fn) {
  benchmark::RegisterBenchmark(name.c_str(), [fn](benchmark::State& s) mutable {
    for (auto _ : s) benchmark::DoNotOptimize(fn());
  })->Unit(benchmark::kMillisecond);
  const std::map<std::string, Measurement> res = bench::run_registered("^" + name + "$", min_time);
  auto it = res.find(name);
  return it == res.end() ? std::numeric_limits<double>::quiet_NaN() : it->second.ns / 1e6;
}

/// One row of the table: a Koopman case and the MPC times at its horizon.
struct Row {
  Index k = 0;
  int horizon = 0;
  double koopman = NAN, koopman_grad = NAN, mpc32 = NAN, mpc128 = NAN;
};

/// Fig. 2 (c): one panel per horizon, milliseconds per action (log scale) over k for the Koopman policy (with and
/// without its backward pass) and MPC at 32 and 128 iterations.
void draw_fig2c(const std::string& path, const std::vector<Row>& rows) {
  std::vector<int> horizons;
  for (const Row& r : rows)
    if (std::find(horizons.begin(), horizons.end(), r.horizon) == horizons.end()) horizons.push_back(r.horizon);
  const int panel_w = 420, height = 440, width = panel_w * static_cast<int>(horizons.size());
  draw::write_picture(path, width, height, [&](cairo_t* cr) {
    for (std::size_t p = 0; p < horizons.size(); ++p) {
      draw::Figure f;
      f.title = fmt::format("T = {}", horizons[p]);
      f.x_label = "embedding size k";
      f.y_label = p == 0 ? "ms per action (log scale)" : "";
      f.y_style = draw::TickStyle::Log10;
      const char* labels[] = {"Koopman", "Koopman + grad", "MPC, 32 iterations", "MPC, 128 iterations"};
      for (int c = 0; c < 4; ++c) {
        draw::Series s;
        s.label = labels[c];
        s.colour = draw::palette_colour(static_cast<std::size_t>(c));
        for (const Row& r : rows) {
          if (r.horizon != horizons[p]) continue;
          const double ms[] = {r.koopman, r.koopman_grad, r.mpc32, r.mpc128};
          if (!(ms[c] > 0)) continue;
          s.x.push_back(static_cast<double>(r.k));
          s.y.push_back(std::log10(ms[c]));
        }
        f.series.push_back(std::move(s));
      }
      cairo_save(cr);
      cairo_translate(cr, static_cast<double>(p) * panel_w, 0);
      cairo_rectangle(cr, 0, 0, panel_w, height);  // draw_figure paints its background over all it may
      cairo_clip(cr);
      draw::draw_figure(cr, panel_w, height, f);
      cairo_restore(cr);
    }
  });
}

}  // namespace

int run_bench_mpc(const bench::SuiteOptions& o, const std::string& plot_path) {
  if (!plot_path.empty()) draw::picture_format(plot_path);  // a bad extension fails before minutes of timing
  const std::regex filter = bench::case_filter(o, "mpc");
  std::vector<std::pair<Index, int>> rows;
  std::map<int, bool> horizons;
  for (int horizon : kHorizons)
    for (Index k : kLatents)
      if (std::regex_search(row_key(k, horizon), filter)) {
        rows.emplace_back(k, horizon);
        horizons[horizon] = true;
      }
  if (rows.empty()) {
    std::cerr << "koop bench mpc: no row k{4,8,16,32,64}_T{5,10,20,50} matches '" << o.filter << "'\n";
    return 2;
  }

  Rng rng(11);
  nn::Mlp<float> net("dynamics", nn::Mlp<float>::Def::layers(kState + kAction, {kHidden, kHidden}, kState,
                                                             nn::Activation::Tanh, 0.1), rng);
  const auto [fit_mse, still_mse] = fit_dynamics(net);
  std::cout << fmt::format(
      "MpcPendulum sizes (n {}, m {}, |u| <= {}), float, one action for theta {}, theta_dot {}, batch 1\n"
      "Koopman: phi {}-{}-{}-k (tanh), Riccati over T, on a tape, nothing cached\n"
      "MPC: box iLQR, dynamics x + net([x u]) with net {}-{}-{}-{} (tanh) fitted to 4000 random-torque transitions "
      "(MSE {:.2e}; x' = x: {:.2e}), cold start u = 0, line search 0.2^i (10 tries)\n",
      kState, kAction, kBound, kTheta, kThetaDot, kState, kHidden, kHidden, kState + kAction, kHidden, kHidden,
      kState, fit_mse, still_mse);

  // The MPC side, once per horizon and iteration count.
  struct MpcTimes {
    double fwd = NAN, grad = NAN, early = NAN;  // early: the same solve leaving at the first converged iteration
    il::IlqrSolution<float> sol;
  };
  std::map<std::pair<int, int>, MpcTimes> mpc;
  // The registered benchmarks point at these; they live until the suite ends and its registrations are cleared.
  std::vector<std::unique_ptr<MpcCase>> mpc_cases;
  std::vector<std::unique_ptr<KoopCase>> koop_cases;
  for (const auto& [horizon, unused] : horizons) {
    (void)unused;
    for (int iters : kIterations) {
      auto c = std::make_unique<MpcCase>(net, horizon, iters);
      MpcTimes& m = mpc[{horizon, iters}];
      const std::string name = fmt::format("mpc/ilqr_T{}_it{}", horizon, iters);
      m.fwd = time_ms(name, o.min_time, [p = c.get()] { return p->act(); });
      m.grad = time_ms(name + "_grad", o.min_time, [p = c.get()] { return p->act_and_grad(); });
      m.sol = c->last;
      mpc_cases.push_back(std::move(c));
      auto e = std::make_unique<MpcCase>(net, horizon, iters, true);
      m.early = time_ms(name + "_early", o.min_time, [p = e.get()] { return p->act(); });
      mpc_cases.push_back(std::move(e));
    }
  }

  std::cout << fmt::format("\n{:>4} {:>4} | {:>10} {:>9} | {:>9} {:>9} | {:>9} {:>9} | {:>10} {:>11}\n", "k", "T",
                           "koopman ms", "+grad ms", "mpc32 ms", "+grad ms", "mpc128 ms", "+grad ms", "mpc32/koop",
                           "mpc128/koop");
  std::vector<std::vector<bench::JsonField>> records;
  std::vector<Row> drawn;
  for (const auto& [k, horizon] : rows) {
    Rng prng(static_cast<std::uint64_t>(100 * k + horizon));
    auto c = std::make_unique<KoopCase>(k, horizon, prng);
    const std::string name = "mpc/koopman_" + row_key(k, horizon);
    const double fwd = time_ms(name, o.min_time, [p = c.get()] { return p->act(); });
    const double grad = time_ms(name + "_grad", o.min_time, [p = c.get()] { return p->act_and_grad(); });
    koop_cases.push_back(std::move(c));
    const MpcTimes& m32 = mpc[{horizon, 32}];
    const MpcTimes& m128 = mpc[{horizon, 128}];
    std::cout << fmt::format("{:>4} {:>4} | {:>10.4f} {:>9.4f} | {:>9.3f} {:>9.3f} | {:>9.3f} {:>9.3f} | {:>10.0f} {:>11.0f}\n",
                             k, horizon, fwd, grad, m32.fwd, m32.grad, m128.fwd, m128.grad, m32.fwd / fwd,
                             m128.fwd / fwd)
              << std::flush;
    drawn.push_back({k, horizon, fwd, grad, m32.fwd, m128.fwd});
    records.push_back({bench::str("case", "koopman_" + row_key(k, horizon)), bench::num("k", static_cast<double>(k)), bench::num("T", horizon), bench::num("koopman_ms", fwd),
                       bench::num("koopman_grad_ms", grad), bench::num("mpc32_ms", m32.fwd),
                       bench::num("mpc32_grad_ms", m32.grad), bench::num("mpc128_ms", m128.fwd),
                       bench::num("mpc128_grad_ms", m128.grad), bench::num("ratio32", m32.fwd / fwd),
                       bench::num("ratio128", m128.fwd / fwd)});
  }

  std::cout << fmt::format("\nMPC solves (the same every call)\n{:>4} {:>6} {:>10} {:>8} {:>9} {:>9} {:>11} {:>11} {:>14}\n",
                           "T", "iters", "converged", "stalled", "accepted", "rollouts", "cost u=0", "cost after",
                           "early-exit ms");
  auto at = [](int it) { return it < 0 ? std::string("no") : fmt::format("at {}", it); };
  for (const auto& [key, m] : mpc) {
    std::cout << fmt::format("{:>4} {:>6} {:>10} {:>8} {:>9} {:>9} {:>11.4f} {:>11.4f} {:>14.3f}\n", key.first,
                             key.second, at(m.sol.converged_at), at(m.sol.stalled_at), m.sol.accepted, m.sol.rollouts,
                             m.sol.costs.front(), m.sol.costs.back(), m.early);
    records.push_back({bench::str("case", fmt::format("mpc_T{}_it{}", key.first, key.second)),
                       bench::num("T", key.first), bench::num("iterations", key.second), bench::num("ms", m.fwd),
                       bench::num("grad_ms", m.grad), bench::num("early_exit_ms", m.early),
                       bench::num("converged_at", m.sol.converged_at), bench::num("stalled_at", m.sol.stalled_at),
                       bench::num("accepted", m.sol.accepted), bench::num("rollouts", m.sol.rollouts),
                       bench::num("cost_before", m.sol.costs.front()), bench::num("cost_after", m.sol.costs.back())});
  }
  benchmark::ClearRegisteredBenchmarks();
  if (!o.json_path.empty()) bench::write_json(o.json_path, records);
  if (!plot_path.empty()) {
    draw_fig2c(plot_path, drawn);
    std::cout << fmt::format("wrote {}\n", plot_path);
  }
  return 0;
}

}  // namespace koop::cli
