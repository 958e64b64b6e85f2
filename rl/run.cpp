#include "koop/rl/run.hpp"

#include <unistd.h>

#include <cmath>
#include <cstring>

#include <fmt/format.h>

#include "koop/nn/archive.hpp"
#include "koop/nn/params.hpp"

namespace koop::rl {

namespace {

ActorCriticDef policy_def(const TrainConfig& c, const envs::EnvSpec& spec) {
  ActorCriticDef d = c.policy;
  d.obs_dim = spec.obs_dim;
  d.act_dim = spec.act_dim;
  if (c.algo == "sac") {  // SAC's actor: tanh-squashed onto the env's bounds, with its own network sizes
    d.squashed = true;
    d.actor_hidden = c.sac.actor_hidden;
    d.activation = c.sac.activation;
    d.action_low = spec.act_low;
    d.action_high = spec.act_high;
  }
  return d;
}

/// The observation normaliser a run's policy acts with: PPO's running statistics, or none for SAC.
std::unique_ptr<ObsNormalizer> make_obs_normalizer(const TrainConfig& c, const envs::EnvSpec& spec) {
  const bool sac = c.algo == "sac";
  return std::make_unique<ObsNormalizer>(spec.obs_dim, c.ppo.obs_clip, !sac && c.ppo.normalize_obs);
}

std::unique_ptr<ActorCritic<float>> make_policy(const TrainConfig& c, const envs::EnvSpec& spec) {
  Rng rng(c.seed);
  return std::make_unique<ActorCritic<float>>(policy_def(c, spec), rng);
}

/// Checks that an archive is a koop training checkpoint with its meta entries.
void check_format(const nn::Archive& a, const std::string& path) {
  for (const char* text : {"meta/format", "meta/env", "meta/policy", "meta/config"})
    if (!a.has(text)) throw Error(fmt::format("{}: not a koop training checkpoint (no {})", path, text));
  if (a.get_text("meta/format") != "koop-checkpoint") throw Error(fmt::format("{}: not a koop training checkpoint", path));
}

/// The config a checkpoint was written with.
TrainConfig stored_config(const nn::Archive& a, const std::string& path) {
  TrainConfig c;
  apply_toml(c, a.get_text("meta/config"), path + " (stored config)");
  try {
    validate(c);
  } catch (const Error& e) {
    throw Error(fmt::format("{} (stored config): {}", path, e.what()));
  }
  return c;
}

/// Checks that a checkpoint was written for this env, policy kind and config before anything is loaded.
void check_meta(const nn::Archive& a, const std::string& path, const TrainConfig& c) {
  check_format(a, path);
  const std::string env = a.get_text("meta/env"), policy = a.get_text("meta/policy");
  if (env != c.env) throw Error(fmt::format("{}: checkpoint is for env {}, this run is {}", path, env, c.env));
  if (policy != policy_kind_name(c.policy.kind))
    throw Error(fmt::format("{}: checkpoint holds a {} policy, this run uses {}", path, policy,
                            policy_kind_name(c.policy.kind)));
  TrainConfig stored = stored_config(a, path);
  stored.ppo.total_steps = c.ppo.total_steps;  // the settings a resume may change
  stored.sac.total_steps = c.sac.total_steps;
  stored.threads = c.threads;
  const std::vector<std::string> diff = differing_keys(stored, c);
  if (!diff.empty())
    throw Error(fmt::format("{}: checkpoint was written with another {} than this run's", path, diff.front()));
}

/// Every number a run stores is finite, except a best return that was never set (-inf).
void check_finite(const nn::Archive& a) {
  for (const std::string& name : a.names()) {
    bool finite = true;
    if (a.has_matrix<float>(name)) finite = a.get<float>(name).allFinite();
    if (a.has_matrix<double>(name)) {
      const Matrix<double>& m = a.get<double>(name);
      finite = name == "trainer/best_return" ? !m.array().isNaN().any() && !(m.array() == INFINITY).any() : m.allFinite();
    }
    if (!finite) throw Error(fmt::format("entry '{}' holds a non-finite number", name));
  }
}

/// A 1x1 double entry, or a clear error.
double scalar(const nn::Archive& a, const std::string& name) {
  const Matrix<double>& m = a.get<double>(name);
  if (m.size() != 1) throw Error(fmt::format("entry '{}' should hold one number, it holds {}x{}", name, m.rows(), m.cols()));
  return m(0, 0);
}

/// Each env's current episode as the random state it started from and the actions applied since, so that a
/// restored env re-simulates to exactly the same state.
void save_env_state(nn::Archive& a, const envs::VecEnv& env) {
  const envs::VecEnvState st = env.state();
  a.put_int("envs/count", static_cast<std::int64_t>(st.envs.size()));
  for (std::size_t i = 0; i < st.envs.size(); ++i) {
    const envs::EpisodeState& e = st.envs[i];
    const std::string p = fmt::format("envs/{}/", i);
    a.put_int(p + "rng", static_cast<std::int64_t>(e.rng_at_reset));
    a.put<double>(p + "actions", Eigen::Map<const Eigen::MatrixXd>(e.actions.data(), static_cast<Index>(e.actions.size()), 1));
  }
}

void load_env_state(const nn::Archive& a, envs::VecEnv& env) {
  envs::VecEnvState st;
  const auto count = a.get_int("envs/count");
  if (count != env.num_envs())
    throw Error(fmt::format("the checkpoint holds {} envs, this run has {}", count, env.num_envs()));
  for (std::int64_t i = 0; i < count; ++i) {
    const std::string p = fmt::format("envs/{}/", i);
    envs::EpisodeState e;
    e.rng_at_reset = static_cast<std::uint64_t>(a.get_int(p + "rng"));
    const Matrix<double>& actions = a.get<double>(p + "actions");
    e.actions.assign(actions.data(), actions.data() + actions.size());
    st.envs.push_back(std::move(e));
  }
  env.restore(st);
}

/// Refuses rollout or replay buffers that cannot fit in this machine's memory, before anything is allocated.
void check_buffer_memory(const TrainConfig& c, const envs::EnvSpec& spec) {
  // A checkpoint koop could not read back is refused now, not discovered at the first resume.
  const double replay = replay_checkpoint_bytes(c, spec);
  if (replay > static_cast<double>(nn::kMaxArchiveBytes - (std::uintmax_t{64} << 20)))
    throw Error(fmt::format("sac.buffer_size = {}: its checkpoints would hold {:.1f} GiB of replay buffer, more than "
                            "the {} GiB koop reads back; lower sac.buffer_size, or set sac.save_replay_buffer = false "
                            "(a resume is then not exact)",
                            c.sac.buffer_size, replay / (1 << 30), nn::kMaxArchiveBytes >> 30));
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page <= 0) return;
  const double memory = static_cast<double>(pages) * static_cast<double>(page);
  if (c.algo == "sac") {
    // Per transition: x, x' and u in float, reward and terminal; a checkpoint's copy of it needs as much again.
    const double bytes = static_cast<double>(c.sac.buffer_size) * ((2.0 * spec.obs_dim + spec.act_dim + 2) * 4);
    if (bytes > memory / 4)
      throw Error(fmt::format("sac.buffer_size = {}: the replay buffer needs {:.1f} GiB, more than a quarter of this "
                              "machine's {:.1f} GiB",
                              c.sac.buffer_size, bytes / (1 << 30), memory / (1 << 30)));
    return;
  }
  const double batch = static_cast<double>(c.ppo.num_envs) * c.ppo.num_steps;
  // Per step: observations and next observations, actions (raw and clipped) and a few scalars in float; rewards,
  // values and episode flags in double.
  const double bytes = batch * ((2.0 * spec.obs_dim + 2.0 * spec.act_dim + 6) * 4 + 5 * 8);
  if (bytes > memory / 2)
    throw Error(fmt::format("ppo.num_envs x ppo.num_steps = {} x {}: the rollout buffers need {:.1f} GiB, more than "
                            "half of this machine's {:.1f} GiB",
                            c.ppo.num_envs, c.ppo.num_steps, bytes / (1 << 30), memory / (1 << 30)));
}

}  // namespace

double replay_checkpoint_bytes(const TrainConfig& c, const envs::EnvSpec& spec) {
  if (c.algo != "sac" || !c.sac.save_replay_buffer) return 0;
  // x, x' and u in float, reward and terminal: the buffer's rows as ReplayBuffer::save writes them.
  return static_cast<double>(c.sac.buffer_size) * ((2.0 * spec.obs_dim + spec.act_dim + 2) * 4);
}

std::unique_ptr<Run> make_run(const TrainConfig& config) {
  validate(config);
  auto run = std::make_unique<Run>();
  run->config = config;
  try {
    const bool sac = config.algo == "sac";
    envs::VecEnvDef vd{config.env, config.env_options, sac ? config.sac.num_envs : config.ppo.num_envs,
                       config.threads};
    run->env = std::make_unique<envs::VecEnv>(vd);
    check_buffer_memory(config, run->env->spec());
    run->policy = make_policy(config, run->env->spec());
    if (sac)
      run->learner = std::make_unique<Sac>(*run->env, *run->policy, config.sac, config.seed);
    else
      run->learner = std::make_unique<Ppo>(*run->env, *run->policy, config.ppo, config.seed);
  } catch (const std::bad_alloc&) {
    throw Error("the run's settings need more memory than this machine can allocate (see ppo.num_envs, "
                "ppo.num_steps, sac.buffer_size and the layer widths)");
  }
  return run;
}

nn::Archive checkpoint_archive(Run& run, const TrainerState& state, bool compact) {
  nn::Archive a;
  a.put_text("meta/format", "koop-checkpoint");
  a.put_text("meta/env", run.config.env);
  a.put_text("meta/policy", policy_kind_name(run.config.policy.kind));
  a.put_text("meta/config", to_toml(run.config));
  nn::save_params(a, run.policy->params());
  if (compact)
    run.learner->save_compact(a);
  else
    run.learner->save(a);
  save_env_state(a, *run.env);
  a.put<double>("trainer/elapsed", Matrix<double>::Constant(1, 1, state.elapsed_seconds));
  a.put<double>("trainer/best_return", Matrix<double>::Constant(1, 1, state.best_return));
  Matrix<double> recent(static_cast<Index>(state.recent_returns.size()), 1);
  for (std::size_t i = 0; i < state.recent_returns.size(); ++i) recent(static_cast<Index>(i), 0) = state.recent_returns[i];
  a.put<double>("trainer/recent_returns", recent);
  return a;
}

void save_checkpoint(const std::string& path, Run& run, const TrainerState& state) {
  checkpoint_archive(run, state).save(path);
}

std::string divergence_cause(ActorCritic<float>& policy) {
  for (const Param<float>* p : policy.params())
    if (!p->value.allFinite()) return fmt::format("parameter {} is not finite", p->name);
  const ActorCriticDef& d = policy.def();
  Matrix<float> obs(3, d.obs_dim), mean(3, d.act_dim), log_std(3, d.act_dim), values = Matrix<float>::Zero(3, 1);
  obs.row(0).setZero();  // the mean observation, and a standard deviation either side of it
  obs.row(1).setOnes();
  obs.row(2).setConstant(-1);
  try {
    policy.distribution_batch(obs, mean, log_std);
    if (policy.has_value()) policy.value_batch(obs, values);
  } catch (const Error& e) {
    return fmt::format("the policy cannot act ({})", e.what());
  }
  if (!mean.allFinite()) return "the policy's action is not finite";
  const Matrix<float> std_dev = log_std.array().exp();
  if (!std_dev.allFinite() || (std_dev.array() <= 0).any()) return "the policy's action std is not a positive finite number";
  if (!values.allFinite()) return "the value function is not finite";
  return "";
}

TrainerState load_checkpoint(const std::string& path, Run& run) {
  const nn::Archive a = nn::Archive::load(path);
  check_meta(a, path, run.config);
  TrainerState s;
  try {
    // Values that pass the checksum can still be absurd (a crafted or buggy file): check them before loading.
    check_finite(a);
    Learner& learner = *run.learner;
    const std::string prefix = learner.archive_prefix();
    const std::int64_t iteration = a.get_int(prefix + "iteration");
    if (iteration < 0 || iteration > learner.num_iterations())
      throw Error(fmt::format("the checkpoint is at iteration {}, outside this run's 0 to {} ({} steps in iterations "
                              "of {}: {} must cover the steps already done)",
                              iteration, learner.num_iterations(), total_steps(run.config),
                              learner.steps_per_iteration(), total_steps_key(run.config)));
    // xoshiro's all-zero state yields only zeros (the normal sampler would never return); the cached normal must
    // be a finite number.
    std::uint64_t words = 0;
    for (int i = 0; i < 4; ++i) words |= static_cast<std::uint64_t>(a.get_int(fmt::format("{}rng/{}", prefix, i)));
    const auto spare_bits = static_cast<std::uint64_t>(a.get_int(prefix + "rng/4"));
    double spare = 0;
    std::memcpy(&spare, &spare_bits, sizeof spare);
    if (words == 0 || !std::isfinite(spare)) throw Error("the checkpoint's random state is not one koop writes");
    s.elapsed_seconds = scalar(a, "trainer/elapsed");
    s.best_return = scalar(a, "trainer/best_return");
    if (s.elapsed_seconds < 0) throw Error("the checkpoint's elapsed time is negative");
    const Matrix<double>& recent = a.get<double>("trainer/recent_returns");
    if (recent.cols() != 1 || recent.rows() > 1000)
      throw Error(fmt::format("entry 'trainer/recent_returns' is {}x{}, not a short column", recent.rows(), recent.cols()));
    for (Index i = 0; i < recent.rows(); ++i) s.recent_returns.push_back(recent(i, 0));
    nn::load_params(a, run.policy->params());
    learner.load(a);
    load_env_state(a, *run.env);
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", path, e.what()));
  }
  const std::string cause = divergence_cause(*run.policy);
  if (!cause.empty()) throw Error(fmt::format("{}: the checkpoint's policy cannot be used: {}", path, cause));
  return s;
}

LoadedPolicy load_policy(const std::string& path) {
  const nn::Archive a = nn::Archive::load(path);
  check_format(a, path);
  LoadedPolicy p;
  p.config = stored_config(a, path);
  try {
    p.spec = envs::make_env(p.config.env, p.config.env_options)->spec();
    p.policy = make_policy(p.config, p.spec);
    p.obs_norm = make_obs_normalizer(p.config, p.spec);
    check_finite(a);
    nn::load_params(a, p.policy->params());
    p.obs_norm->load(a, "obs_norm/");
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", path, e.what()));
  }
  const std::string cause = divergence_cause(*p.policy);
  if (!cause.empty()) throw Error(fmt::format("{}: the checkpoint's policy cannot be used: {}", path, cause));
  return p;
}

}  // namespace koop::rl
