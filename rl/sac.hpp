#pragma once
// Soft Actor-Critic for continuous actions (the garage SAC the paper trained its locomotion
// tasks with), with the Koopman auxiliary losses in the actor's objective on the replay batch. Read sac.cpp top to
// bottom: collect, then critic, actor, entropy coefficient and target updates, every detail in view.

#include <cstdint>
#include <vector>

#include "koop/envs/vec_env.hpp"
#include "koop/envs/worker_pool.hpp"
#include "koop/nn/linear.hpp"
#include "koop/nn/optim.hpp"
#include "koop/rl/actor_critic.hpp"
#include "koop/rl/learner.hpp"
#include "koop/rl/replay_buffer.hpp"

namespace koop::rl {

/// Every SAC setting; the defaults are garage's as the paper used them.
struct SacConfig {
  int num_envs = 1;
  std::int64_t total_steps = 1000000;
  int steps_per_iteration = 1000;     ///< env steps per iteration (one metrics row; garage's epoch)
  std::vector<Index> actor_hidden = {256, 256};   ///< the mlp actor (and the residual of koopman-residual)
  std::vector<Index> critic_hidden = {256, 256};  ///< each Q network
  nn::Activation activation = nn::Activation::Relu;
  std::int64_t buffer_size = 1000000;
  int batch_size = 256;
  std::int64_t learning_starts = 10000;  ///< env steps before the first update (garage's min_buffer_size)
  bool random_start = true;    ///< uniform random actions before learning_starts (SB3, CleanRL) instead of the policy's
  int train_freq = 1;          ///< steps of the vector env between update rounds
  int gradient_steps = 1;      ///< gradient steps per round
  double gamma = 0.99;
  double tau = 0.005;          ///< Polyak averaging of the target critics
  double policy_lr = 3e-4;     ///< actor networks (phi, decoder, mlp, log-std)
  double q_lr = 3e-4;
  double alpha_lr = 3e-4;
  double koopman_lr = 0.01;    ///< A, B, Q, R and the goal (the paper's koopman_nonnn_lr)
  double residual_weight_decay = 0.05;
  double adam_eps = 1e-8;
  bool autotune = true;        ///< learn the entropy coefficient toward the target entropy
  double alpha_init = 1.0;     ///< the entropy coefficient at the start (fixed when not autotuned)
  bool auto_target_entropy = true;  ///< target entropy -dim(A); otherwise target_entropy
  double target_entropy = 0;
  double fit_coef = 1.0;       ///< Koopman kinds: the paper's losses on the replay batch
  double recons_coef = 1.0;
  double matrix_norm_coef = 0.0;
  bool save_replay_buffer = true;  ///< false: checkpoints leave the buffer out (small files; a resume is inexact)
  int update_threads = 2;      ///< threads for an update's critics and mlp actor passes (1 or 2; results do not change)
};

class Sac final : public Learner {
 public:
  /// Resets the envs with `seed`, builds the critics and their targets (seeded from `seed`), the optimisers and the
  /// replay buffer. `policy` must be squashed (ActorCriticDef::squashed).
  Sac(envs::VecEnv& env, ActorCritic<float>& policy, const SacConfig& config, std::uint64_t seed);

  IterationStats iterate() override;
  int iteration() const override { return iteration_; }
  /// total_steps / steps_per_iteration, at least 1.
  int num_iterations() const override;
  std::int64_t steps_per_iteration() const override { return config_.steps_per_iteration; }
  /// SAC acts on raw observations: an identity normaliser.
  const ObsNormalizer& obs_normalizer() const override { return obs_norm_; }
  std::string archive_prefix() const override { return "sac/"; }
  /// Writes everything, the replay buffer's contents unless sac.save_replay_buffer is false.
  void save(nn::Archive& a) const override;
  /// Writes everything but the replay buffer's contents.
  void save_compact(nn::Archive& a) const override { save(a, false); }
  void load(const nn::Archive& a) override;

  /// One gradient step (critic, actor, entropy coefficient, targets) on a batch; false if it was skipped for a
  /// non-finite loss or gradient. Public for tests and benchmarks.
  bool update(const ReplayBatch& batch, IterationStats& s);
  /// The entropy coefficient alpha = exp(log alpha).
  double alpha() const;
  /// The target entropy the coefficient is tuned toward.
  double target_entropy() const { return target_entropy_; }
  ReplayBuffer& replay() { return replay_; }
  /// The twin critics and their targets, for tests.
  nn::Mlp<float>& q1() { return q1_; }
  nn::Mlp<float>& q1_target() { return q1_target_; }
  /// Every critic parameter (Q1 then Q2), and the targets in the same order.
  const nn::ParamList<float>& critic_params() const { return critic_params_; }
  const nn::ParamList<float>& target_params() const { return target_params_; }

 private:
  void collect(IterationStats& s);
  void save(nn::Archive& a, bool with_replay) const;

  envs::VecEnv& env_;
  ActorCritic<float>& policy_;
  SacConfig config_;
  Rng rng_;
  nn::Mlp<float> q1_, q2_, q1_target_, q2_target_;
  nn::ParamList<float> critic_params_, target_params_, actor_params_;
  Param<float> log_alpha_;
  nn::Adam<float> actor_opt_, critic_opt_, alpha_opt_;
  ReplayBuffer replay_;
  ObsNormalizer obs_norm_;
  Tape<float> tape_;       // the actor's
  Tape<float> next_tape_;  // the actor's pass on s', for the targets
  // The critics' work of an update runs on one tape and one workspace per critic, one critic per worker.
  envs::WorkerPool pool_;
  Tape<float> q_tapes_[2];
  typename nn::Mlp<float>::Workspace target_ws_[2];
  nn::ParamList<float> q_params_[2];
  Eigen::MatrixXf sa_, sa_next_, y_, q_next_[2], q_new_[2], dq_da_[2], dq_da_min_, q_min_;
  double q_loss_[2] = {0, 0}, q_mean_[2] = {0, 0};
  bool q_finite_[2] = {true, true};
  double target_entropy_ = 0;
  int iteration_ = 0;
  std::int64_t env_steps_ = 0;

  Eigen::MatrixXd obs_raw_, actions_env_;
  Eigen::MatrixXf obs_, mean_, log_std_, u_, squashed_;
  ReplayBatch batch_;
  Eigen::MatrixXf noise_, noise_next_;
  Eigen::RowVectorXf next_row_;
};

}  // namespace koop::rl
