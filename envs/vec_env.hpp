#pragma once
// N copies of an env stepped together on a fixed pool of threads, with automatic reset. Batches are N × dim
// Eigen matrices with one row per env (column-major, like the tape's matrices). Env i of a VecEnv reset with seed s
// is seeded stream_seed(s, i) and later episodes continue its own stream, so every result is the same for any
// thread count.

#include "koop/core/eigen.hpp"

#include <memory>
#include <vector>

#include "koop/envs/registry.hpp"
#include "koop/envs/worker_pool.hpp"

namespace koop::envs {

/// How to build a VecEnv from the registry.
struct VecEnvDef {
  std::string name;
  EnvOptions options;
  int num_envs = 1;
  int num_threads = 1;  ///< workers including the caller; 1 = no threads
};

/// One finished episode.
struct EpisodeRecord {
  int env_index = 0;
  double episode_return = 0;  ///< undiscounted sum of rewards
  int length = 0;             ///< steps
  bool terminated = false, truncated = false, physics_error = false;
};

/// What VecEnv::step writes; owned by the VecEnv and overwritten by the next step.
struct VecStep {
  Eigen::MatrixXd observations;        ///< N × obs_dim; rows of finished envs already show their next episode
  Eigen::VectorXd rewards;             ///< N
  Eigen::Array<bool, Eigen::Dynamic, 1> terminated, truncated, physics_error;  ///< N each
  Eigen::MatrixXd final_observations;  ///< N × obs_dim; row i is the last observation of the episode env i just
                                       ///< finished — valid only where terminated(i) || truncated(i), for bootstrapping
  std::vector<EpisodeRecord> finished;  ///< episodes that ended in this step, by env index
};

/// Where one env is in its current episode: the random state its episode started from and every action applied
/// since (act_dim values per step). Physics is deterministic, so replaying them recreates the env exactly.
struct EpisodeState {
  std::uint64_t rng_at_reset = 0;
  std::vector<double> actions;
};

/// The state of every env of a VecEnv, for checkpoints.
struct VecEnvState {
  std::vector<EpisodeState> envs;
};

class VecEnv {
 public:
  /// `def.num_envs` copies of a registered env.
  explicit VecEnv(const VecEnvDef& def);
  /// Takes ownership of ready-made envs (all with the same spec).
  VecEnv(std::vector<std::unique_ptr<Env>> envs, int num_threads);

  /// The spec shared by all copies.
  const EnvSpec& spec() const { return envs_.front()->spec(); }
  /// N, the number of copies.
  int num_envs() const { return static_cast<int>(envs_.size()); }
  /// Workers stepping the copies, the calling thread included (at most num_envs()).
  int num_threads() const { return pool_.size(); }
  /// Copy i (for scenes or inspection; stepping it directly desynchronises the batch). Throws EnvError if out of range.
  Env& env(int i);

  /// Seeds env i with stream_seed(seed, i), resets all, returns the N × obs_dim observations.
  const Eigen::MatrixXd& reset(std::uint64_t seed);
  /// Steps every env with its row of `actions` (N × act_dim), resetting those that finish. Actions are clipped
  /// to the bounds inside each env; a wrong shape or a non-finite entry throws EnvError before any env moves.
  const VecStep& step(const Eigen::Ref<const Eigen::MatrixXd>& actions);
  /// The last step's (or reset's) results.
  const VecStep& last() const { return out_; }

  /// Each env's current episode as its starting random state and its actions so far.
  VecEnvState state() const;
  /// Recreates the envs from state(): each env restarts its episode from the stored random state and replays the
  /// actions, so observations, episode returns and lengths and every later step match the original run. Throws
  /// EnvError on a state for another number of envs or action size, or one whose replay ends an episode.
  void restore(const VecEnvState& state);

 private:
  /// Per-env buffers, written only by the worker that owns the env. Each starts on its own cache line, so the two
  /// workers' slots at a block boundary never share one (a write there would stall the other core).
  struct alignas(64) Slot {
    Eigen::VectorXd action, obs, final_obs;
    StepInfo info;
    double episode_return = 0;
    int episode_length = 0;
    std::uint64_t rng_at_reset = 0;  // the env's random state before its current episode's reset
    std::vector<double> actions;     // applied in the current episode, act_dim per step (capacity kept)
  };
  void reset_slot(int i);
  void init();
  void step_slot(int i);

  std::vector<std::unique_ptr<Env>> envs_;
  std::vector<Slot> slots_;
  WorkerPool pool_;
  VecStep out_;
  std::uint64_t reset_seed_ = 0;
  bool started_ = false;
};

}  // namespace koop::envs
