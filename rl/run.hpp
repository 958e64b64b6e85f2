#pragma once
// A training run's objects built from its config, and its checkpoints: one archive with the config, the policy,
// the learner state and the envs' state, so a resumed run continues exactly where it stopped.

#include <memory>
#include <string>

#include "koop/rl/config.hpp"
#include "koop/rl/learner.hpp"
#include "koop/rl/ppo.hpp"
#include "koop/rl/sac.hpp"

namespace koop::rl {

/// Everything a run is made of.
struct Run {
  TrainConfig config;
  std::unique_ptr<envs::VecEnv> env;
  std::unique_ptr<ActorCritic<float>> policy;
  std::unique_ptr<Learner> learner;  ///< Ppo or Sac, after train.algo
};

/// Builds the envs, the policy and the learner (PPO or SAC) for a config. Throws koop::Error (or envs::EnvError) on bad settings.
std::unique_ptr<Run> make_run(const TrainConfig& config);

/// The bytes a full replay buffer adds to each checkpoint of a SAC run on an env of `spec`'s sizes (0 for PPO, or
/// when sac.save_replay_buffer is false): what the run says when it starts.
double replay_checkpoint_bytes(const TrainConfig& config, const envs::EnvSpec& spec);

/// Bookkeeping of the trainer stored alongside the learner.
struct TrainerState {
  double elapsed_seconds = 0;
  double best_return = -INFINITY;
  std::vector<double> recent_returns;  ///< the window the progress display and "best" use
};

/// A checkpoint of the run as it is now: the config, the policy, the learner, the envs and `state`; `compact`
/// leaves out what only an exact resume needs and is large (SAC's replay buffer contents).
nn::Archive checkpoint_archive(Run& run, const TrainerState& state, bool compact = false);
/// Writes a checkpoint atomically.
void save_checkpoint(const std::string& path, Run& run, const TrainerState& state);
/// Restores a checkpoint into a run built from the same config (only the total steps and train.threads may
/// differ); throws koop::Error if it belongs to another env, policy or config, or holds a value no run writes
/// (a non-finite number, an iteration outside the run) — nothing is changed then.
TrainerState load_checkpoint(const std::string& path, Run& run);

/// Why `policy` cannot be used — its first non-finite parameter, or a non-finite action, std or value on probe
/// observations — or "" if it acts finitely.
std::string divergence_cause(ActorCritic<float>& policy);

/// A trained policy for evaluation or rendering: its config, the policy and the frozen observation statistics.
struct LoadedPolicy {
  TrainConfig config;
  envs::EnvSpec spec;
  std::unique_ptr<ActorCritic<float>> policy;
  std::unique_ptr<ObsNormalizer> obs_norm;
};

/// Reads a checkpoint's policy; throws koop::Error naming the file if it is not a koop checkpoint or its policy
/// does not act finitely.
LoadedPolicy load_policy(const std::string& path);

}  // namespace koop::rl
