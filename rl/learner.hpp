#pragma once
// What the trainer drives: a learner (PPO or SAC) that runs one iteration at a time over its envs and policy,
// reports what the iteration did, and saves and restores its whole state for exact resume.

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "koop/core/clock.hpp"
#include "koop/nn/archive.hpp"
#include "koop/rl/normalize.hpp"

namespace koop::rl {

/// What one iteration did, for the metrics file.
struct IterationStats {
  int iteration = 0;
  std::int64_t env_steps = 0;  ///< total so far
  double lr_scale = 1;
  std::vector<double> episode_returns;  ///< episodes finished during this iteration's rollout (raw rewards)
  std::vector<double> episode_lengths;
  double policy_loss = 0, value_loss = 0, entropy = 0,  // SAC: actor loss, critic loss, -mean log pi
         approx_kl = 0, clip_fraction = 0, explained_variance = 0;
  double fit_loss = 0, recons_loss = 0, matrix_norm_loss = 0;
  double grad_norm = 0;  ///< global norm before clipping, mean over the minibatches
  double grad_norm_actor = 0, grad_norm_critic = 0, grad_norm_koopman = NAN, grad_norm_residual = NAN;  ///< per group
  double grad_clipped_fraction = 0;  ///< minibatches whose gradient the clip scaled down
  double spectral_radius_a = NAN, s0_norm = NAN;  ///< Koopman kinds: of A and S0 after the update
  std::uint64_t guard_events = 0;
  std::uint64_t non_finite_events = 0;  ///< guard events of those: non-finite values or adjoints met
  int skipped_updates = 0;  ///< minibatches not applied: a non-finite loss or gradient, or a guard met a non-finite
                            ///< value in the forward or backward pass (its gradient would be partial)
  int masked_transitions = 0;  ///< rollout transitions left out of the Koopman fit loss (physics errors)
  int physics_errors = 0;   ///< episodes ended by a physics blow-up
  double rollout_seconds = 0, update_seconds = 0;
  int updates = 0;                  ///< gradient steps applied
  double updates_per_second = NAN;  ///< over update_seconds
  double q_mean = NAN;              ///< SAC: mean Q of the replay batches' (s, a)
  double alpha = NAN;               ///< SAC: the entropy coefficient after the iteration
  double alpha_loss = NAN;          ///< SAC: the entropy coefficient's loss
};

/// A learning algorithm as the trainer sees it.
class Learner {
 public:
  virtual ~Learner() = default;
  /// One iteration: its env steps and its updates.
  virtual IterationStats iterate() = 0;
  /// Iterations done so far.
  virtual int iteration() const = 0;
  /// Iterations the whole run takes (at least 1).
  virtual int num_iterations() const = 0;
  /// Env steps per iteration.
  virtual std::int64_t steps_per_iteration() const = 0;
  /// The observation statistics the policy acts with (frozen for evaluation).
  virtual const ObsNormalizer& obs_normalizer() const = 0;
  /// Where save() writes its entries: "ppo/" or "sac/" ("iteration" and "rng/0".."rng/5" below it).
  virtual std::string archive_prefix() const = 0;
  /// Writes the learner state.
  virtual void save(nn::Archive& a) const = 0;
  /// Writes the state without what only an exact resume needs and is large (SAC's replay buffer contents).
  virtual void save_compact(nn::Archive& a) const { save(a); }
  /// Reads what save() wrote.
  virtual void load(const nn::Archive& a) = 0;
};

}  // namespace koop::rl
