#pragma once
// Behaviour cloning of an expert into any of rl's policy kinds (paper section V-A): an expert dataset of whole
// rollouts, and minibatch training of the policy mean by the mean-square error to the expert's action plus, for
// the Koopman kinds, the auxiliary losses of Eq. 20 on the dataset's transitions.

#include <cstdint>
#include <functional>
#include <vector>

#include "koop/envs/env.hpp"
#include "koop/rl/actor_critic.hpp"

namespace koop::il {

/// An expert: the action for an observation.
using Expert = std::function<void(const Eigen::VectorXd& obs, Eigen::VectorXd& action)>;

/// Transitions of expert rollouts, one row each: what the expert saw, did, and where that led.
struct ExpertDataset {
  Eigen::MatrixXd obs, actions, next_obs;
  std::vector<double> returns;  ///< of each rollout
};

/// Runs `rollouts` episodes of at most `steps` steps each (fewer if the env ends one first), rollout i reset with
/// the i-th draw of Rng(seed) as rl::evaluate seeds its episodes. Throws koop::Error on non-positive counts.
ExpertDataset collect_expert(envs::Env& env, const Expert& expert, int rollouts, int steps, std::uint64_t seed);

/// Whole-episode returns of an expert under rl::evaluate's seeding, so they compare episode by episode.
std::vector<double> evaluate_expert(envs::Env& env, const Expert& expert, int episodes, std::uint64_t seed);

struct CloneDef {
  int iterations = 4000;       ///< minibatch steps
  Index batch_size = 256;
  double learning_rate = 1e-3;  ///< networks
  double koopman_lr = 1e-2;     ///< A, B, Q, R and the goal (the paper's 0.01)
  double fit_coef = 1;          ///< λ_fit
  double recons_coef = 1;       ///< λ_recons (used when the policy has a decoder)
  double matrix_norm_coef = 0.01;  ///< λ_reg
  bool anneal_lr = true;        ///< both learning rates fall linearly to 0 over the iterations (the minibatch noise
                                ///< otherwise leaves the expert's switching surfaces blurred)
  std::uint64_t seed = 1;       ///< minibatch order
  int log_every = 0;            ///< report every this many iterations through `progress` (0: never)
};

/// One report of the training loop.
struct CloneProgress {
  int iteration = 0;
  double loss = 0;     ///< the whole objective
  double bc_loss = 0;  ///< MSE to the expert's action
  double fit_loss = 0, recons_loss = 0;
};

struct CloneResult {
  std::vector<CloneProgress> log;  ///< every log_every iterations, and the last
  double final_bc_loss = 0;        ///< MSE to the expert's action over the whole dataset after training
  double seconds = 0;
};

/// Trains `policy`'s mean on `data`. Throws koop::Error on a bad Def, a dataset that does not fit the policy, or a
/// non-finite loss.
CloneResult clone(rl::ActorCritic<float>& policy, const ExpertDataset& data, const CloneDef& def,
                  const std::function<void(const CloneProgress&)>& progress = {});

}  // namespace koop::il
