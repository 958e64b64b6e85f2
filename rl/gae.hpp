#pragma once
// Generalised advantage estimation over a rollout of T steps of N envs (matrices are T x N, step-major).

#include "koop/core/eigen.hpp"

namespace koop::rl {

/// What one rollout holds for the advantage computation.
struct GaeInput {
  Eigen::MatrixXd rewards;           ///< r_t (already scaled if reward scaling is on)
  Eigen::MatrixXd values;            ///< V(s_t)
  Eigen::MatrixXd terminated;        ///< 1 where the task ended the episode at step t
  Eigen::MatrixXd truncated;         ///< 1 where the time limit ended it
  Eigen::MatrixXd truncated_values;  ///< V(final observation) where truncated, for bootstrapping
  Eigen::VectorXd last_values;       ///< V(s_T), the observations after the rollout (N)
};

/// Advantages and returns (advantage + value).
struct GaeOutput {
  Eigen::MatrixXd advantages, returns;
};

/// delta_t = r_t + gamma V_next - V(s_t) with V_next = 0 after termination, V(final obs) after truncation (or 0
/// when bootstrap_truncation is off), V(s_{t+1}) otherwise; A_t = delta_t + gamma lambda A_{t+1} within an episode.
GaeOutput gae(const GaeInput& in, double gamma, double lambda, bool bootstrap_truncation = true);

}  // namespace koop::rl
