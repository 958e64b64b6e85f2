#include "koop/envs/vec_env.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace koop::envs {

namespace {

std::vector<std::unique_ptr<Env>> make_copies(const VecEnvDef& def) {
  if (def.num_envs < 1 || def.num_envs > 65535)
    throw EnvError("VecEnv: num_envs must be in [1, 65535], got " + std::to_string(def.num_envs));
  std::vector<std::unique_ptr<Env>> envs;
  for (int i = 0; i < def.num_envs; ++i) envs.push_back(make_env(def.name, def.options));
  return envs;
}

/// Workers for `num_threads` over `num_envs` envs: more threads than envs would only idle.
int pool_size(int num_threads, std::size_t num_envs) {
  if (num_threads < 1) throw EnvError("VecEnv: num_threads must be at least 1, got " + std::to_string(num_threads));
  return std::max(1, std::min(num_threads, static_cast<int>(num_envs)));
}

}  // namespace

VecEnv::VecEnv(const VecEnvDef& def) : VecEnv(make_copies(def), def.num_threads) {}

VecEnv::VecEnv(std::vector<std::unique_ptr<Env>> envs, int num_threads)
    : envs_(std::move(envs)), pool_(pool_size(num_threads, envs_.size())) {
  init();
}

void VecEnv::init() {
  if (envs_.empty()) throw EnvError("VecEnv: no envs");
  for (const auto& e : envs_) {
    if (!e) throw EnvError("VecEnv: null env");
    const EnvSpec& s = e->spec();
    if (s.name != spec().name || s.obs_dim != spec().obs_dim || s.act_dim != spec().act_dim)
      throw EnvError("VecEnv: all envs must share one spec ('" + spec().name + "' vs '" + s.name + "')");
  }
  const int n = num_envs(), od = spec().obs_dim, ad = spec().act_dim;
  slots_.resize(static_cast<std::size_t>(n));
  for (Slot& s : slots_) {
    s.action.resize(ad);
    s.obs.resize(od);
    s.final_obs.resize(od);
    s.actions.reserve(static_cast<std::size_t>(spec().max_episode_steps) * static_cast<std::size_t>(ad));
  }
  out_.observations.setZero(n, od);
  out_.final_observations.setZero(n, od);
  out_.rewards.setZero(n);
  out_.terminated.setConstant(n, false);
  out_.truncated.setConstant(n, false);
  out_.physics_error.setConstant(n, false);
  out_.finished.reserve(static_cast<std::size_t>(n));
}

Env& VecEnv::env(int i) {
  if (i < 0 || i >= num_envs())
    throw EnvError("VecEnv: env index " + std::to_string(i) + " out of range [0, " + std::to_string(num_envs()) + ")");
  return *envs_[static_cast<std::size_t>(i)];
}

const Eigen::MatrixXd& VecEnv::reset(std::uint64_t seed) {
  reset_seed_ = seed;
  // Workers claim envs one at a time; which thread runs an env never changes its results, only the wall time.
  auto task = [this](int i) {
    const EnvRng stream(stream_seed(reset_seed_, static_cast<std::uint64_t>(i)));
    envs_[static_cast<std::size_t>(i)]->set_rng_state(stream.state());
    reset_slot(i);
  };
  pool_.for_each(num_envs(), task);
  for (int i = 0; i < num_envs(); ++i) {
    const Slot& s = slots_[static_cast<std::size_t>(i)];
    out_.observations.row(i) = s.obs.transpose();
  }
  out_.rewards.setZero();
  out_.terminated.setConstant(false);
  out_.truncated.setConstant(false);
  out_.physics_error.setConstant(false);
  out_.finished.clear();
  started_ = true;
  return out_.observations;
}

void VecEnv::reset_slot(int i) {
  Slot& s = slots_[static_cast<std::size_t>(i)];
  Env& env = *envs_[static_cast<std::size_t>(i)];
  s.rng_at_reset = env.rng_state();
  env.reset_into(s.obs);
  s.episode_return = 0;
  s.episode_length = 0;
  s.actions.clear();
}

const VecStep& VecEnv::step(const Eigen::Ref<const Eigen::MatrixXd>& actions) {
  if (!started_) throw EnvError("VecEnv '" + spec().name + "': step() before reset()");
  if (actions.rows() != num_envs() || actions.cols() != spec().act_dim)
    throw EnvError("VecEnv '" + spec().name + "': actions are " + std::to_string(actions.rows()) + " x " +
                   std::to_string(actions.cols()) + ", expected " + std::to_string(num_envs()) + " x " +
                   std::to_string(spec().act_dim));
  for (Eigen::Index j = 0; j < actions.cols(); ++j)
    for (Eigen::Index i = 0; i < actions.rows(); ++i)
      if (!std::isfinite(actions(i, j)))
        throw EnvError("VecEnv '" + spec().name + "': action (" + std::to_string(i) + ", " + std::to_string(j) +
                       ") is not finite; no env was stepped");
  for (int i = 0; i < num_envs(); ++i) slots_[static_cast<std::size_t>(i)].action = actions.row(i).transpose();

  auto task = [this](int i) { step_slot(i); };
  pool_.for_each(num_envs(), task);

  // Gather on the calling thread, in env order, so the output never depends on the threads.
  out_.finished.clear();
  for (int i = 0; i < num_envs(); ++i) {
    Slot& s = slots_[static_cast<std::size_t>(i)];
    out_.observations.row(i) = s.obs.transpose();
    out_.rewards[i] = s.info.reward;
    out_.terminated[i] = s.info.terminated;
    out_.truncated[i] = s.info.truncated;
    out_.physics_error[i] = s.info.physics_error;
    if (s.info.done()) {
      out_.final_observations.row(i) = s.final_obs.transpose();
      out_.finished.push_back({i, s.episode_return, s.episode_length, s.info.terminated, s.info.truncated,
                               s.info.physics_error});
      s.episode_return = 0;
      s.episode_length = 0;
    }
  }
  return out_;
}

void VecEnv::step_slot(int i) {
  Slot& s = slots_[static_cast<std::size_t>(i)];
  Env& env = *envs_[static_cast<std::size_t>(i)];
  s.info = env.step_into(s.action, s.obs);
  s.actions.insert(s.actions.end(), s.action.data(), s.action.data() + s.action.size());
  s.episode_return += s.info.reward;
  ++s.episode_length;
  if (s.info.done()) {
    s.final_obs = s.obs;
    const double episode_return = s.episode_return;
    const int episode_length = s.episode_length;
    reset_slot(i);  // continues the env's own stream: the next episode depends only on the seed
    s.episode_return = episode_return;  // handed to the caller by step(), then cleared there
    s.episode_length = episode_length;
  }
}

VecEnvState VecEnv::state() const {
  if (!started_) throw EnvError("VecEnv '" + spec().name + "': state() before reset()");
  VecEnvState st;
  for (const Slot& s : slots_) st.envs.push_back({s.rng_at_reset, s.actions});
  return st;
}

void VecEnv::restore(const VecEnvState& state) {
  const int ad = spec().act_dim;
  if (static_cast<int>(state.envs.size()) != num_envs())
    throw EnvError("VecEnv '" + spec().name + "': state holds " + std::to_string(state.envs.size()) +
                   " envs, this one has " + std::to_string(num_envs()));
  for (const EpisodeState& e : state.envs)
    if (e.actions.size() % static_cast<std::size_t>(ad) != 0)
      throw EnvError("VecEnv '" + spec().name + "': stored actions do not divide into actions of size " +
                     std::to_string(ad));
  for (int i = 0; i < num_envs(); ++i) {
    const EpisodeState& e = state.envs[static_cast<std::size_t>(i)];
    Slot& s = slots_[static_cast<std::size_t>(i)];
    Env& env = *envs_[static_cast<std::size_t>(i)];
    env.set_rng_state(e.rng_at_reset);
    reset_slot(i);
    const std::size_t steps = e.actions.size() / static_cast<std::size_t>(ad);
    for (std::size_t k = 0; k < steps; ++k) {
      s.action = Eigen::Map<const Eigen::VectorXd>(e.actions.data() + k * static_cast<std::size_t>(ad), ad);
      const StepInfo info = env.step_into(s.action, s.obs);
      if (info.done()) throw EnvError("VecEnv '" + spec().name + "': replaying env " + std::to_string(i) +
                                      " ended its episode early (the state is not from this env)");
      s.actions.insert(s.actions.end(), s.action.data(), s.action.data() + ad);
      s.episode_return += info.reward;
      ++s.episode_length;
    }
    out_.observations.row(i) = s.obs.transpose();
  }
  out_.finished.clear();
  started_ = true;
}

}  // namespace koop::envs
