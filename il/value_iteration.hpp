#pragma once
// Value iteration for a pendulum-like task over a (θ, θ̇) grid and a discrete torque set (paper section V-A):
// V(x) = min_u c(x, u) + γ V(f(x, u)), V between grid points by bilinear interpolation, θ periodic. The result
// is the expert of the imitation experiment and the ground-truth cost-to-go map of Fig. 2 (a).

#include <functional>

#include "koop/core/eigen.hpp"
#include "koop/envs/pendulum.hpp"

namespace koop::il {

/// A deterministic task on (θ, θ̇): one step and its cost.
struct GridTask {
  std::function<void(double& theta, double& theta_dot, double u)> step;
  std::function<double(double theta, double theta_dot, double u)> cost;
  double max_torque = 2;
};

/// The pendulum of `def` as a GridTask (its pendulum_step and pendulum_cost).
GridTask pendulum_task(const envs::PendulumDef& def);
/// The settings of `env` if it is a Pendulum (Pendulum, MpcPendulum); throws koop::Error naming it otherwise.
const envs::PendulumDef& pendulum_def_of(const envs::Env& env);

struct ValueIterationDef {
  int angle_points = 200;    ///< θ grid over [−π, π), periodic (even: θ = 0 is a grid point)
  int speed_points = 201;    ///< θ̇ grid over [−max_speed, max_speed], ends included (odd: θ̇ = 0 is one)
  double max_speed = 8;      ///< speeds beyond it are read at the edge of the grid
  int torque_levels = 21;    ///< evenly spaced over [−max_torque, max_torque]
  double gamma = 0.99;
  double tolerance = 1e-6;   ///< stop when the sup-norm change of a sweep is below it
  int max_sweeps = 100000;
};

/// Defaults with `points` speeds rounded up to an odd count and angles down to an even one, so that upright and
/// at rest (θ = 0, θ̇ = 0) is a grid point; `torques` torque levels.
ValueIterationDef grid_def(int points, int torques);

/// A converged value function and the greedy policy it defines.
class ValueFunction {
 public:
  /// Runs value iteration to `def.tolerance`; throws koop::Error on a bad Def, or if max_sweeps is reached first.
  ValueFunction(const GridTask& task, const ValueIterationDef& def = {});

  /// V at any state: bilinear between grid points, θ wrapped, θ̇ clamped to the grid.
  double value(double theta, double theta_dot) const;
  /// The greedy torque argmin_u c(x, u) + γ V(f(x, u)) over the torque set.
  double action(double theta, double theta_dot) const;
  /// The greedy torque for an observation [cos θ, sin θ, θ̇].
  double action_from_obs(const Eigen::Ref<const Eigen::VectorXd>& obs) const;

  /// The values on the grid: angle_points x speed_points, row i at θ_i = −π + 2πi/angle_points.
  const Eigen::MatrixXd& grid() const { return v_; }
  /// θ of grid row i and θ̇ of grid column j.
  double grid_angle(int i) const;
  double grid_speed(int j) const;
  /// Sweeps run, the sup-norm change of the last one, and the wall time of the whole iteration.
  int sweeps() const { return sweeps_; }
  double last_change() const { return last_change_; }
  double seconds() const { return seconds_; }
  const ValueIterationDef& def() const { return def_; }

 private:
  /// Where (θ, θ̇) falls on the grid: the four neighbours' flat indices and weights.
  void stencil(double theta, double theta_dot, int idx[4], double w[4]) const;

  GridTask task_;
  ValueIterationDef def_;
  Eigen::MatrixXd v_;
  int sweeps_ = 0;
  double last_change_ = 0, seconds_ = 0;
};

}  // namespace koop::il
