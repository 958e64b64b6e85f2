#pragma once
// The Gymnasium-style environment interface (docs/design.md §8). An env has a spec, reset(seed) and step(action);
// the time limit sets `truncated`, the task sets `terminated`. The base class does everything every env needs —
// validating and clipping actions, counting steps, catching physics blow-ups — so a concrete env only writes its
// dynamics in on_reset/on_step.

#include <cstdint>
#include <optional>
#include <string>

#include "koop/core/eigen.hpp"
#include "koop/core/error.hpp"
#include "koop/envs/rng.hpp"
#include "koop/envs/scene.hpp"

namespace koop::envs {

/// Every bad-input failure in envs/: wrong action size, NaN actions, unknown names or options, misuse. A koop::Error,
/// so one handler catches what any layer throws.
class EnvError : public Error {
 public:
  using Error::Error;
};

/// The longest time limit an env accepts: a million steps (hours of simulated time), so that an evaluation always
/// ends.
inline constexpr int kMaxEpisodeSteps = 1'000'000;

/// What an env looks like from outside.
struct EnvSpec {
  std::string name;
  int obs_dim = 0;
  int act_dim = 0;
  Eigen::VectorXd obs_low, obs_high;  ///< declared observation bounds (may be infinite)
  Eigen::VectorXd act_low, act_high;  ///< actions are clipped into these inside step()
  int max_episode_steps = 0;          ///< the time limit; reaching it sets truncated
  double dt = 0;                      ///< simulated seconds per step (real-time playback, controllers)
};

/// The outcome of one step, without the observation.
struct StepInfo {
  double reward = 0;
  bool terminated = false;     ///< the task ended the episode (fall, goal, physics error)
  bool truncated = false;      ///< the time limit ended the episode
  bool physics_error = false;  ///< the simulation produced a non-finite or runaway state; terminated is set too
  /// True when the episode is over and the env needs reset().
  bool done() const { return terminated || truncated; }
};

/// The outcome of one step with its observation.
struct StepResult : StepInfo {
  Eigen::VectorXd observation;
};

class Env {
 public:
  virtual ~Env() = default;
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  /// Sizes, bounds, time limit and name.
  const EnvSpec& spec() const { return spec_; }

  /// Reseeds the env's random stream with `seed` and starts an episode; returns the first observation.
  Eigen::VectorXd reset(std::uint64_t seed);
  /// Starts an episode continuing the env's random stream (what automatic resets use).
  Eigen::VectorXd reset();
  /// reset(seed) writing the observation into `obs` (size obs_dim) instead of allocating.
  void reset_into(std::uint64_t seed, Eigen::Ref<Eigen::VectorXd> obs);
  /// reset() writing the observation into `obs` (size obs_dim).
  void reset_into(Eigen::Ref<Eigen::VectorXd> obs);

  /// Advances one step. The action is clipped into [act_low, act_high]; a wrong size or a NaN/Inf entry throws
  /// EnvError and leaves the env untouched. Stepping a finished episode throws EnvError: call reset() first.
  StepResult step(const Eigen::Ref<const Eigen::VectorXd>& action);
  /// step() writing the observation into `obs` (size obs_dim); allocates nothing.
  StepInfo step_into(const Eigen::Ref<const Eigen::VectorXd>& action, Eigen::Ref<Eigen::VectorXd> obs);

  /// Steps in the current episode so far.
  int elapsed_steps() const { return steps_; }
  /// True before the first reset and after an episode ended.
  bool needs_reset() const { return needs_reset_; }
  /// Changes the time limit (1 to kMaxEpisodeSteps); takes effect from the current step count on.
  void set_max_episode_steps(int steps);

  /// The random stream's state, for checkpoints: reset() after set_rng_state(s) starts the same episode as the
  /// reset() that followed rng_state() == s.
  std::uint64_t rng_state() const { return rng_.state(); }
  /// Sets the random stream's state (see rng_state()).
  void set_rng_state(std::uint64_t s) { rng_.set_state(s); }

  /// The current scene as shapes, for rendering.
  virtual Scene scene() const = 0;

  /// Whether the episode so far meets the task's own success criterion (Pivoting: pivoted and held; Block2D:
  /// inserted); nullopt for tasks that define none and are judged by their return alone.
  virtual std::optional<bool> success() const { return std::nullopt; }

  /// Applies `action` (already valid and clipped, size act_dim) and advances the simulation only: no observation,
  /// reward, checks or bookkeeping. For measuring how much the rest of step() costs; not for training.
  virtual void step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) = 0;

 protected:
  /// What a concrete env reports from one step; the base class adds time limits and blow-up handling.
  struct Transition {
    double reward = 0;
    bool terminated = false;
    bool physics_error = false;  ///< set when the simulation state is non-finite or runs away
  };

  /// Checks the spec's sizes and bounds (EnvError if inconsistent); the env needs reset() before its first step.
  explicit Env(EnvSpec spec);

  /// Starts an episode drawing from rng(); writes the first observation.
  virtual void on_reset(Eigen::Ref<Eigen::VectorXd> obs) = 0;
  /// Advances one step with a valid, clipped action; writes the observation.
  virtual Transition on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) = 0;

  /// The env's random stream.
  EnvRng& rng() { return rng_; }
  /// The action as the caller passed it to the step in progress, before clipping (pybullet's locomotion rewards
  /// charge the raw action).
  const Eigen::VectorXd& unclipped_action() const { return unclipped_; }

 private:
  void check_action(const Eigen::Ref<const Eigen::VectorXd>& action) const;
  void check_obs_size(Eigen::Index size, const char* what) const;

  EnvSpec spec_;
  EnvRng rng_;
  Eigen::VectorXd clipped_, unclipped_;
  int steps_ = 0;
  bool needs_reset_ = true;
};

/// A bound vector with the same value in every entry.
Eigen::VectorXd constant_bounds(int size, double value);

}  // namespace koop::envs
