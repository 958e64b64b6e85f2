// `koop cost-to-go`: the paper's Fig. 2 (a, b). A Koopman checkpoint's learned cost-to-go
// J(θ, θ̇) = φᵀS₀φ − 2φᵀs₀ beside the value-iteration ground truth of its pendulum env, each scaled to [0, 1] so
// the layouts compare, with the rank correlation of the two maps.

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <numbers>
#include <numeric>

#include <fmt/format.h>

#include "koop/envs/registry.hpp"
#include "koop/il/behaviour_cloning.hpp"
#include "koop/il/value_iteration.hpp"
#include "koop/rl/run.hpp"
#include "tools/bench/harness.hpp"
#include "tools/draw/heatmap.hpp"
#include "tools/draw/picture.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"

namespace koop::cli {

namespace {

struct CostArgs {
  std::string checkpoint, out = "cost_to_go.png", size = "1000x420", json;
  int resolution = 101, grid = 201, torques = 21;
  double max_speed = 8;
  int seed = 1, rollouts = 60, steps = 100;  // the expert dataset koop imitate trains on, by default
};

/// Values scaled onto [0, 1] (a constant map becomes 0).
Eigen::MatrixXd unit_range(const Eigen::MatrixXd& v) {
  const double lo = v.minCoeff(), hi = v.maxCoeff();
  return hi > lo ? Eigen::MatrixXd((v.array() - lo) / (hi - lo)) : Eigen::MatrixXd::Zero(v.rows(), v.cols());
}

/// Ranks of the entries (0 = smallest), ties in index order: enough for a rank correlation of smooth maps.
Eigen::VectorXd ranks(const Eigen::MatrixXd& v) {
  std::vector<Index> order(static_cast<std::size_t>(v.size()));
  std::iota(order.begin(), order.end(), Index{0});
  std::sort(order.begin(), order.end(), [&v](Index a, Index b) { return v.data()[a] < v.data()[b]; });
  Eigen::VectorXd r(v.size());
  for (std::size_t i = 0; i < order.size(); ++i) r[order[i]] = static_cast<double>(i);
  return r;
}

double pearson(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const Eigen::ArrayXd x = a.array() - a.mean(), y = b.array() - b.mean();
  return (x * y).sum() / std::sqrt((x * x).sum() * (y * y).sum());
}

/// The entries of `v` where `keep` is set, as one column.
Eigen::MatrixXd kept(const Eigen::MatrixXd& v, const std::vector<char>& keep) {
  Eigen::MatrixXd out(static_cast<Index>(std::count(keep.begin(), keep.end(), 1)), 1);
  Index r = 0;
  for (Index i = 0; i < v.size(); ++i)
    if (keep[static_cast<std::size_t>(i)]) out(r++, 0) = v.data()[i];
  return out;
}

int run_cost_to_go(const CostArgs& a) {
  const draw::PictureSize size = draw::parse_size(a.size);
  draw::picture_format(a.out);  // a bad extension fails before any work
  rl::LoadedPolicy p = rl::load_policy(a.checkpoint);
  koopman::KoopmanLqr<float>* km = p.policy->koopman();
  if (!km)
    throw Error(fmt::format("cost-to-go: {} holds a {} policy; only Koopman policies have a cost-to-go", a.checkpoint,
                            rl::policy_kind_name(p.config.policy.kind)));
  std::unique_ptr<envs::Env> env = envs::make_env(p.config.env, p.config.env_options);
  const envs::PendulumDef& pd = il::pendulum_def_of(*env);
  il::ValueIterationDef vd = il::grid_def(a.grid, a.torques);
  vd.max_speed = a.max_speed;
  const il::ValueFunction vf(il::pendulum_task(pd), vd);

  // Cell centres of a resolution x resolution map over θ in [−π, π], θ̇ in [−max_speed, max_speed].
  const int n = a.resolution;
  const double pi = std::numbers::pi;
  auto cell = [n](int i, double lo, double hi) { return lo + (hi - lo) * (i + 0.5) / n; };
  Eigen::MatrixXd truth(n, n), raw_obs(n * n, 3);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double th = cell(i, -pi, pi), thd = cell(j, -a.max_speed, a.max_speed);
      truth(i, j) = vf.value(th, thd);
      raw_obs.row(j * n + i) << std::cos(th), std::sin(th), thd;
    }
  Eigen::MatrixXf obs(n * n, 3);
  p.obs_norm->normalize(raw_obs, obs);
  Tape<float> t;
  const Var<float> j_var = km->cost_to_go(km->forward(t, t.constant(obs)));
  Eigen::MatrixXd learned(n, n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) learned(i, j) = static_cast<double>(j_var.value()(j * n + i, 0));
  if (!learned.allFinite()) throw Error(fmt::format("cost-to-go: {}: the learned cost-to-go is not finite", a.checkpoint));

  const double rho = pearson(ranks(truth), ranks(learned));
  // The same over the cells the expert's dataset visits: behaviour cloning sees only those states, so the rest of
  // the learned map is extrapolation.
  const il::Expert expert = [&vf](const Eigen::VectorXd& x, Eigen::VectorXd& u) { u[0] = vf.action_from_obs(x); };
  const il::ExpertDataset data = il::collect_expert(*env, expert, a.rollouts, a.steps, static_cast<std::uint64_t>(a.seed));
  std::vector<char> visited(static_cast<std::size_t>(n * n), 0);
  for (Index r = 0; r < data.obs.rows(); ++r) {
    const double th = std::atan2(data.obs(r, 1), data.obs(r, 0)), thd = data.obs(r, 2);
    if (std::abs(thd) > a.max_speed) continue;  // off the map
    // A state on the map's edge (the pendulum's speed clip is often exactly max_speed) goes to the edge cell.
    const int i = std::clamp(static_cast<int>(std::floor((th + pi) / (2 * pi) * n)), 0, n - 1),
              j = std::clamp(static_cast<int>(std::floor((thd + a.max_speed) / (2 * a.max_speed) * n)), 0, n - 1);
    visited[static_cast<std::size_t>(j * n + i)] = 1;
  }
  const auto cells = std::count(visited.begin(), visited.end(), 1);
  const double rho_data = cells > 1 ? pearson(ranks(kept(truth, visited)), ranks(kept(learned, visited))) : 0.0;
  draw::HeatmapFigure f;
  f.x_label = "angle θ (rad, 0 upright)";
  f.y_label = "angular velocity dθ/dt (rad/s)";
  const auto& kd = km->def();
  f.maps.push_back({"(a) value iteration V(θ, dθ/dt)", unit_range(truth), -pi, pi, -a.max_speed, a.max_speed, "scaled"});
  f.maps.push_back({fmt::format("(b) Koopman J = φᵀS₀φ − 2φᵀs₀ (k {}, T {})", kd.latent_dim, kd.horizon),
                    unit_range(learned), -pi, pi, -a.max_speed, a.max_speed, "scaled"});
  draw::write_picture(a.out, size.width, size.height,
                      [&](cairo_t* cr) { draw::draw_heatmaps(cr, size.width, size.height, f); });
  std::cout << fmt::format("{}: ground truth {:.2f} to {:.2f}, learned {:.3g} to {:.3g}, rank correlation {:.3f}; "
                           "{:.3f} over the {} of {} cells the expert's {} rollouts visit\n",
                           p.config.env, truth.minCoeff(), truth.maxCoeff(), learned.minCoeff(), learned.maxCoeff(), rho,
                           rho_data, cells, n * n, a.rollouts);
  std::cout << "wrote " << a.out << "\n";
  if (!a.json.empty())
    bench::write_json(a.json, {{bench::str("env", p.config.env), bench::num("rank_correlation", rho),
                                bench::num("rank_correlation_visited", rho_data),
                                bench::num("visited_cells", static_cast<double>(cells)),
                                bench::num("vi_seconds", vf.seconds()), bench::num("vi_sweeps", vf.sweeps())}});
  return 0;
}

}  // namespace

void add_cost_to_go(CLI::App& app, Runner& run) {
  auto a = std::make_shared<CostArgs>();
  CLI::App* sub = app.add_subcommand(
      "cost-to-go", "draw a Koopman pendulum policy's cost-to-go beside the value-iteration ground truth (Fig. 2 a, b)");
  sub->add_option("CHECKPOINT", a->checkpoint, "a Koopman checkpoint on Pendulum or MpcPendulum")->required();
  sub->add_option("-o,--out", a->out, "output FILE.png or FILE.svg (default cost_to_go.png)");
  sub->add_option("--size", a->size, "picture size WIDTHxHEIGHT in pixels (default 1000x420)");
  add_number(sub, "--resolution", a->resolution, {2, 2000}, "map cells per axis (default 101)");
  add_number(sub, "--grid", a->grid, {4, 2001},
             "value-iteration grid: 201 gives 200 angles x 201 speeds (the default)");
  add_number(sub, "--torques", a->torques, {2, 1001}, "value-iteration torque levels (default 21)");
  add_number(sub, "--max-speed", a->max_speed, {0.1, 100.0}, "the map's and the grid's speed range (default 8 rad/s)");
  sub->add_option("--json", a->json, "also write the rank correlation to FILE");
  add_number(sub, "--seed", a->seed, 0,
             "seed of the expert dataset whose cells the second correlation keeps: the one koop imitate --seed N "
             "collects with the same grid, torques and speed range (default 1)");
  add_number(sub, "--rollouts", a->rollouts, {1, 100000}, "expert rollouts of that dataset (default 60)");
  add_number(sub, "--steps", a->steps, {1, 100000}, "steps per rollout (default 100)");
  sub->callback([a, &run] { run = [a] { return run_cost_to_go(*a); }; });
}

}  // namespace koop::cli
