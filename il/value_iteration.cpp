#include "koop/il/value_iteration.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <vector>

#include <fmt/format.h>

#include "koop/core/error.hpp"

namespace koop::il {

namespace {

constexpr double kPi = std::numbers::pi;

void check_def(const GridTask& task, const ValueIterationDef& d) {
  if (!task.step || !task.cost) throw Error("ValueFunction: task needs a step and a cost");
  if (!(task.max_torque > 0 && std::isfinite(task.max_torque)))
    throw Error(fmt::format("ValueFunction: task.max_torque must be positive and finite, got {}", task.max_torque));
  if (d.angle_points < 4 || d.speed_points < 2)
    throw Error(fmt::format("ValueFunction: angle_points must be at least 4 and speed_points at least 2, got {} and {}",
                            d.angle_points, d.speed_points));
  if (d.torque_levels < 1) throw Error(fmt::format("ValueFunction: torque_levels must be positive, got {}", d.torque_levels));
  if (!(d.max_speed > 0 && std::isfinite(d.max_speed)))
    throw Error(fmt::format("ValueFunction: max_speed must be positive and finite, got {}", d.max_speed));
  if (!(d.gamma > 0 && d.gamma < 1)) throw Error(fmt::format("ValueFunction: gamma must be in (0, 1), got {}", d.gamma));
  if (!(d.tolerance > 0)) throw Error(fmt::format("ValueFunction: tolerance must be positive, got {}", d.tolerance));
  if (d.max_sweeps < 1) throw Error(fmt::format("ValueFunction: max_sweeps must be positive, got {}", d.max_sweeps));
}

double torque_level(const GridTask& task, const ValueIterationDef& d, int a) {
  return d.torque_levels == 1 ? 0.0 : -task.max_torque + 2 * task.max_torque * a / (d.torque_levels - 1);
}

}  // namespace

GridTask pendulum_task(const envs::PendulumDef& def) {
  GridTask t;
  t.step = [def](double& th, double& thd, double u) { envs::pendulum_step(def, th, thd, u); };
  t.cost = [def](double th, double thd, double u) { return envs::pendulum_cost(def, th, thd, u); };
  t.max_torque = def.max_torque;
  return t;
}

ValueIterationDef grid_def(int points, int torques) {
  ValueIterationDef d;
  d.angle_points = points - points % 2;
  d.speed_points = points | 1;
  d.torque_levels = torques;
  return d;
}

const envs::PendulumDef& pendulum_def_of(const envs::Env& env) {
  const auto* p = dynamic_cast<const envs::Pendulum*>(&env);
  if (!p)
    throw Error(fmt::format("value iteration needs a pendulum env (Pendulum, MpcPendulum), not {}", env.spec().name));
  return p->def();
}

double ValueFunction::grid_angle(int i) const { return -kPi + 2 * kPi * i / def_.angle_points; }
double ValueFunction::grid_speed(int j) const {
  return -def_.max_speed + 2 * def_.max_speed * j / (def_.speed_points - 1);
}

void ValueFunction::stencil(double theta, double theta_dot, int idx[4], double w[4]) const {
  const int na = def_.angle_points, ns = def_.speed_points;
  const double fa = (envs::wrap_angle(theta) + kPi) / (2 * kPi) * na;
  const double fs = (std::clamp(theta_dot, -def_.max_speed, def_.max_speed) + def_.max_speed) /
                    (2 * def_.max_speed) * (ns - 1);
  int ia = std::min(static_cast<int>(fa), na - 1), is = std::min(static_cast<int>(fs), ns - 2);
  const double ta = fa - ia, ts = fs - is;
  const int ia1 = (ia + 1) % na;  // θ wraps: the cell after the last row is the first
  // Column-major flat indices into v_ (angle_points x speed_points).
  idx[0] = ia + is * na;
  idx[1] = ia1 + is * na;
  idx[2] = ia + (is + 1) * na;
  idx[3] = ia1 + (is + 1) * na;
  w[0] = (1 - ta) * (1 - ts);
  w[1] = ta * (1 - ts);
  w[2] = (1 - ta) * ts;
  w[3] = ta * ts;
}

ValueFunction::ValueFunction(const GridTask& task, const ValueIterationDef& def) : task_(task), def_(def) {
  check_def(task, def);
  const auto t0 = std::chrono::steady_clock::now();
  const int na = def.angle_points, ns = def.speed_points, nu = def.torque_levels;
  const std::size_t states = static_cast<std::size_t>(na) * ns, pairs = states * nu;
  // The dynamics never change between sweeps: each (state, torque) pair's stencil and cost are computed once,
  // and a sweep is then gathers and multiply-adds.
  std::vector<int> idx(pairs * 4);
  std::vector<float> weight(pairs * 4);
  std::vector<double> cost(pairs);
  for (int j = 0; j < ns; ++j)
    for (int i = 0; i < na; ++i)
      for (int a = 0; a < nu; ++a) {
        const std::size_t p = (static_cast<std::size_t>(j) * na + i) * nu + a;
        double th = grid_angle(i), thd = grid_speed(j);
        const double u = torque_level(task, def, a);
        cost[p] = task.cost(th, thd, u);
        task.step(th, thd, u);
        double w[4];
        stencil(th, thd, &idx[p * 4], w);
        for (int c = 0; c < 4; ++c) weight[p * 4 + c] = static_cast<float>(w[c]);
      }
  v_ = Eigen::MatrixXd::Zero(na, ns);
  double* v = v_.data();
  const double gamma = def.gamma;
  for (sweeps_ = 1; sweeps_ <= def.max_sweeps; ++sweeps_) {
    // Gauss-Seidel: each state reads the newest values of its neighbours, which converges in fewer sweeps than
    // Jacobi to the same fixed point.
    double change = 0;
    for (std::size_t s = 0; s < states; ++s) {
      double best = INFINITY;
      for (int a = 0; a < nu; ++a) {
        const std::size_t p = s * nu + a;
        const int* k = &idx[p * 4];
        const float* w = &weight[p * 4];
        const double next = w[0] * v[k[0]] + w[1] * v[k[1]] + w[2] * v[k[2]] + w[3] * v[k[3]];
        best = std::min(best, cost[p] + gamma * next);
      }
      change = std::max(change, std::abs(best - v[s]));
      v[s] = best;
    }
    last_change_ = change;
    if (change < def.tolerance) break;
  }
  if (sweeps_ > def.max_sweeps)
    throw Error(fmt::format("ValueFunction: no convergence to {} in {} sweeps (last change {})", def.tolerance,
                            def.max_sweeps, last_change_));
  seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double ValueFunction::value(double theta, double theta_dot) const {
  int idx[4];
  double w[4];
  stencil(theta, theta_dot, idx, w);
  const double* v = v_.data();
  return w[0] * v[idx[0]] + w[1] * v[idx[1]] + w[2] * v[idx[2]] + w[3] * v[idx[3]];
}

double ValueFunction::action(double theta, double theta_dot) const {
  double best = INFINITY, best_u = 0;
  for (int a = 0; a < def_.torque_levels; ++a) {
    const double u = torque_level(task_, def_, a);
    double th = theta, thd = theta_dot;
    const double c = task_.cost(th, thd, u);
    task_.step(th, thd, u);
    const double q = c + def_.gamma * value(th, thd);
    if (q < best) {
      best = q;
      best_u = u;
    }
  }
  return best_u;
}

double ValueFunction::action_from_obs(const Eigen::Ref<const Eigen::VectorXd>& obs) const {
  if (obs.size() != 3)
    throw Error(fmt::format("ValueFunction::action_from_obs: obs must be [cos, sin, speed], got {} entries", obs.size()));
  return action(std::atan2(obs[1], obs[0]), obs[2]);
}

}  // namespace koop::il
