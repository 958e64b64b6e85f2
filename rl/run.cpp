#include "rl/run.hpp"

#include <fmt/format.h>

#include "nn/params.hpp"

namespace koop::rl {

namespace {

ActorCriticDef policy_def(const TrainConfig& c, const envs::EnvSpec& spec) {
  ActorCriticDef d = c.policy;
  d.obs_dim = spec.obs_dim;
  d.act_dim = spec.act_dim;
  return d;
}

std::unique_ptr<ActorCritic<float>> make_policy(const TrainConfig& c, const envs::EnvSpec& spec) {
  Rng rng(c.seed);
  return std::make_unique<ActorCritic<float>>(policy_def(c, spec), rng);
}

/// Checks that a checkpoint was written for this env and policy kind before anything is loaded.
void check_meta(const nn::Archive& a, const std::string& path, const TrainConfig& c) {
  if (!a.has("meta/format") || a.get_text("meta/format") != "koop-checkpoint")
    throw Error(fmt::format("{}: not a koop training checkpoint", path));
  const std::string env = a.get_text("meta/env"), policy = a.get_text("meta/policy");
  if (env != c.env) throw Error(fmt::format("{}: checkpoint is for env {}, this run is {}", path, env, c.env));
  if (policy != policy_kind_name(c.policy.kind))
    throw Error(fmt::format("{}: checkpoint holds a {} policy, this run uses {}", path, policy,
                            policy_kind_name(c.policy.kind)));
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

}  // namespace

std::unique_ptr<Run> make_run(const TrainConfig& config) {
  auto run = std::make_unique<Run>();
  run->config = config;
  envs::VecEnvDef vd{config.env, config.env_options, config.ppo.num_envs, config.threads};
  run->env = std::make_unique<envs::VecEnv>(vd);
  run->policy = make_policy(config, run->env->spec());
  run->ppo = std::make_unique<Ppo>(*run->env, *run->policy, config.ppo, config.seed);
  return run;
}

void save_checkpoint(const std::string& path, Run& run, const TrainerState& state) {
  nn::Archive a;
  a.put_text("meta/format", "koop-checkpoint");
  a.put_text("meta/env", run.config.env);
  a.put_text("meta/policy", policy_kind_name(run.config.policy.kind));
  a.put_text("meta/config", to_toml(run.config));
  nn::save_params(a, run.policy->params());
  run.ppo->save(a);
  save_env_state(a, *run.env);
  a.put<double>("trainer/elapsed", Matrix<double>::Constant(1, 1, state.elapsed_seconds));
  a.put<double>("trainer/best_return", Matrix<double>::Constant(1, 1, state.best_return));
  Matrix<double> recent(static_cast<Index>(state.recent_returns.size()), 1);
  for (std::size_t i = 0; i < state.recent_returns.size(); ++i) recent(static_cast<Index>(i), 0) = state.recent_returns[i];
  a.put<double>("trainer/recent_returns", recent);
  a.save(path);
}

TrainerState load_checkpoint(const std::string& path, Run& run) {
  const nn::Archive a = nn::Archive::load(path);
  check_meta(a, path, run.config);
  try {
    nn::load_params(a, run.policy->params());
    run.ppo->load(a);
    load_env_state(a, *run.env);
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", path, e.what()));
  }
  TrainerState s;
  s.elapsed_seconds = a.get<double>("trainer/elapsed")(0, 0);
  s.best_return = a.get<double>("trainer/best_return")(0, 0);
  const Matrix<double>& recent = a.get<double>("trainer/recent_returns");
  for (Index i = 0; i < recent.rows(); ++i) s.recent_returns.push_back(recent(i, 0));
  return s;
}

LoadedPolicy load_policy(const std::string& path) {
  const nn::Archive a = nn::Archive::load(path);
  if (!a.has("meta/format") || a.get_text("meta/format") != "koop-checkpoint")
    throw Error(fmt::format("{}: not a koop training checkpoint", path));
  LoadedPolicy p;
  apply_toml(p.config, a.get_text("meta/config"), path + " (stored config)");
  p.spec = envs::make_env(p.config.env, p.config.env_options)->spec();
  p.policy = make_policy(p.config, p.spec);
  p.obs_norm = std::make_unique<ObsNormalizer>(p.spec.obs_dim, p.config.ppo.obs_clip, p.config.ppo.normalize_obs);
  try {
    nn::load_params(a, p.policy->params());
    p.obs_norm->load(a, "obs_norm/");
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", path, e.what()));
  }
  return p;
}

}  // namespace koop::rl
