#include "koop/envs/env.hpp"

#include <cmath>
#include <string>

namespace koop::envs {

Env::Env(EnvSpec spec) : spec_(std::move(spec)), clipped_(spec_.act_dim), unclipped_(spec_.act_dim) {
  if (spec_.obs_dim <= 0 || spec_.act_dim <= 0 || spec_.max_episode_steps <= 0)
    throw EnvError("env '" + spec_.name + "': sizes and time limit must be positive");
  if (spec_.obs_low.size() != spec_.obs_dim || spec_.obs_high.size() != spec_.obs_dim ||
      spec_.act_low.size() != spec_.act_dim || spec_.act_high.size() != spec_.act_dim)
    throw EnvError("env '" + spec_.name + "': bound vectors do not match the sizes");
}

void Env::set_max_episode_steps(int steps) {
  if (steps <= 0 || steps > kMaxEpisodeSteps)
    throw EnvError("env '" + spec_.name + "': max_episode_steps must be in [1, " + std::to_string(kMaxEpisodeSteps) +
                   "], got " + std::to_string(steps));
  spec_.max_episode_steps = steps;
}

Eigen::VectorXd Env::reset(std::uint64_t seed) {
  Eigen::VectorXd obs(spec_.obs_dim);
  reset_into(seed, obs);
  return obs;
}

Eigen::VectorXd Env::reset() {
  Eigen::VectorXd obs(spec_.obs_dim);
  reset_into(obs);
  return obs;
}

void Env::reset_into(std::uint64_t seed, Eigen::Ref<Eigen::VectorXd> obs) {
  check_obs_size(obs.size(), "reset");
  rng_.reseed(seed);
  reset_into(obs);
}

void Env::reset_into(Eigen::Ref<Eigen::VectorXd> obs) {
  check_obs_size(obs.size(), "reset");
  on_reset(obs);
  steps_ = 0;
  needs_reset_ = false;
}

StepResult Env::step(const Eigen::Ref<const Eigen::VectorXd>& action) {
  StepResult r;
  r.observation.resize(spec_.obs_dim);
  static_cast<StepInfo&>(r) = step_into(action, r.observation);
  return r;
}

StepInfo Env::step_into(const Eigen::Ref<const Eigen::VectorXd>& action, Eigen::Ref<Eigen::VectorXd> obs) {
  check_action(action);
  check_obs_size(obs.size(), "step");
  if (needs_reset_)
    throw EnvError("env '" + spec_.name + "': step() before reset() or after the episode ended; call reset()");
  unclipped_ = action;
  clipped_ = action.cwiseMax(spec_.act_low).cwiseMin(spec_.act_high);
  const Transition t = on_step(clipped_, obs);
  ++steps_;
  StepInfo info;
  info.reward = t.reward;
  info.terminated = t.terminated;
  info.physics_error = t.physics_error || !std::isfinite(t.reward) || !obs.allFinite();
  if (info.physics_error) {
    // A blown-up simulation must not leak NaN/Inf into a trainer: zero what is not finite and end the episode.
    if (!std::isfinite(info.reward)) info.reward = 0;
    obs = obs.unaryExpr([](double v) { return std::isfinite(v) ? v : 0.0; });
    info.terminated = true;
  }
  info.truncated = steps_ >= spec_.max_episode_steps;
  needs_reset_ = info.done();
  return info;
}

void Env::check_action(const Eigen::Ref<const Eigen::VectorXd>& action) const {
  if (action.size() != spec_.act_dim)
    throw EnvError("env '" + spec_.name + "': action has " + std::to_string(action.size()) + " entries, expected " +
                   std::to_string(spec_.act_dim));
  for (Eigen::Index i = 0; i < action.size(); ++i)
    if (!std::isfinite(action[i]))
      throw EnvError("env '" + spec_.name + "': action entry " + std::to_string(i) + " is not finite");
}

void Env::check_obs_size(Eigen::Index size, const char* what) const {
  if (size != spec_.obs_dim)
    throw EnvError("env '" + spec_.name + "': " + what + " got an observation buffer of " + std::to_string(size) +
                   " entries, expected " + std::to_string(spec_.obs_dim));
}

Eigen::VectorXd constant_bounds(int size, double value) { return Eigen::VectorXd::Constant(size, value); }

}  // namespace koop::envs
