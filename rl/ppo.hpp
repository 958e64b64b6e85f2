#pragma once
// Proximal policy optimisation for continuous actions, with the Koopman auxiliary losses (paper Eq. 20) in the
// objective. Read ppo.cpp top to bottom: rollout, advantages, update, with every detail in view.

#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

#include "koop/envs/vec_env.hpp"
#include "koop/nn/optim.hpp"
#include "koop/rl/actor_critic.hpp"
#include "koop/rl/learner.hpp"
#include "koop/rl/normalize.hpp"

namespace koop::rl {

/// Every PPO setting; the defaults are the CleanRL continuous-action ones (ppo_continuous_action.py).
struct PpoConfig {
  int num_envs = 1;
  int num_steps = 2048;            ///< rollout length per env
  std::int64_t total_steps = 1000000;
  double learning_rate = 3e-4;     ///< networks and log-std
  double koopman_lr = 0.01;        ///< A, B, Q, R and the goal (the paper's koopman_nonnn_lr)
  double residual_weight_decay = 0.05;
  double adam_eps = 1e-5;
  bool anneal_lr = true;           ///< linear to 0 over the run
  double gamma = 0.99;
  double gae_lambda = 0.95;
  int num_minibatches = 32;
  int update_epochs = 10;
  bool norm_adv = true;            ///< per minibatch
  double clip_coef = 0.2;
  bool clip_vloss = true;
  double ent_coef = 0.0;
  double vf_coef = 0.5;
  double max_grad_norm = 0.5;      ///< <= 0 turns clipping off
  bool clip_per_group = false;     ///< clip actor, critic, Koopman matrices and residual each to max_grad_norm
  double target_kl = 0.0;          ///< > 0 stops the epochs of an iteration once approx KL exceeds it
  bool normalize_obs = true;
  double obs_clip = 10.0;
  bool scale_reward = true;
  double reward_clip = 10.0;
  bool bootstrap_truncation = true;  ///< V(final obs) after a time-limit end, instead of treating it as terminal
  double fit_coef = 1.0;           ///< Koopman kinds only
  /// The official code's fit pairs, a switch to test whether its curves depended on them (off: koop fits real
  /// transitions, as the paper's text says): each row of a shuffled minibatch paired with the next row's
  /// observation instead of its own successor, as garage's minibatches reach the official fit loss.
  bool fit_shuffled_pairs = false;
  double recons_coef = 1.0;
  /// The paper's lambda_reg is 0.01; koop's default is 0: with the unsquared norm (a gradient of constant size)
  /// and Adam at koopman_lr, it drove A to a spectral radius of 0.005 on the swing-up, so K0 = 0 and the policy
  /// lost its feedback (docs/results.md). configs/paper/ keep 0.01.
  double matrix_norm_coef = 0.0;
};

/// ppo.fit_shuffled_pairs: `next` := the following row of `obs` (the minibatch's order), and the last row, which
/// has none, masked out of the fit (`mask` 0 there, 1 elsewhere).
void use_shuffled_fit_pairs(const Eigen::MatrixXf& obs, Eigen::MatrixXf& next, Eigen::MatrixXf& mask);

class Ppo final : public Learner {
 public:
  /// Resets the envs with `seed` and sets up the optimiser over the policy's parameter groups.
  Ppo(envs::VecEnv& env, ActorCritic<float>& policy, const PpoConfig& config, std::uint64_t seed);

  /// One iteration: num_steps of every env, advantages, then the update epochs.
  IterationStats iterate() override;
  /// Iterations done so far.
  int iteration() const override { return iteration_; }
  /// Iterations the whole run takes: total_steps / (num_envs * num_steps), at least 1.
  int num_iterations() const override;
  /// Env steps per iteration.
  std::int64_t steps_per_iteration() const override { return std::int64_t{config_.num_envs} * config_.num_steps; }
  const ObsNormalizer& obs_normalizer() const override { return obs_norm_; }
  std::string archive_prefix() const override { return "ppo/"; }
  /// Calls `hook` after each minibatch's backward pass, before the gradients are checked, clipped and applied: it
  /// may read or change the parameters' gradients and the tape's guard counters (logging, custom clipping).
  void set_gradient_hook(std::function<void(Tape<float>&)> hook) { gradient_hook_ = std::move(hook); }

  /// Writes the learner state (optimiser, normalisers, random stream, counters, current observations).
  void save(nn::Archive& a) const override;
  /// Reads what save() wrote.
  void load(const nn::Archive& a) override;

 private:
  void rollout(IterationStats& s);
  void update(IterationStats& s);

  envs::VecEnv& env_;
  ActorCritic<float>& policy_;
  PpoConfig config_;
  nn::Adam<float> optimizer_;
  nn::ParamList<float> params_;
  std::vector<nn::ParamList<float>> clip_groups_;  // actor, critic, koopman, residual (empty ones kept)
  ObsNormalizer obs_norm_;
  RewardScaler reward_scaler_;
  Rng rng_;
  Tape<float> tape_;
  std::function<void(Tape<float>&)> gradient_hook_;
  int iteration_ = 0;

  // The current observations (raw and normalised) and the rollout buffers, row t * num_envs + env.
  Eigen::MatrixXd obs_raw_;
  Eigen::MatrixXf obs_;
  Eigen::MatrixXf buf_obs_, buf_next_obs_, buf_actions_, buf_clipped_;
  Eigen::VectorXf buf_logprob_;
  Eigen::VectorXf buf_fit_mask_;  // 0 where x' is not the real successor (the env flagged a physics error)
  Eigen::MatrixXd buf_rewards_, buf_values_, buf_terminated_, buf_truncated_, buf_truncated_values_;
  Eigen::VectorXf buf_advantages_, buf_returns_, buf_old_values_;
};

}  // namespace koop::rl
