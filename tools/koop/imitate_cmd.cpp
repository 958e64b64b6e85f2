// `koop imitate`: the paper's behaviour-cloning experiment (section V-A). Value iteration gives an expert for a
// pendulum env; its rollouts are the dataset; a Koopman (or mlp) policy regresses its actions with the Koopman
// auxiliary losses; the result is an ordinary checkpoint (koop eval, render, export and cost-to-go read it), and
// the learned policy's closed-loop return is reported beside the expert's on the same episodes.

#include <filesystem>
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "koop/core/atomic_file.hpp"
#include "koop/envs/registry.hpp"
#include "koop/il/behaviour_cloning.hpp"
#include "koop/il/value_iteration.hpp"
#include "koop/rl/evaluate.hpp"
#include "koop/rl/run.hpp"
#include "tools/bench/harness.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"

namespace koop::cli {

namespace {

struct ImitateArgs {
  std::string env = "MpcPendulum", policy = "koopman", out, json;
  std::vector<std::string> sets;
  int rollouts = 60, steps = 100, iterations = 4000, batch = 256, episodes = 100;
  int grid = 201, torques = 21;
  double lr = 1e-3, koopman_lr = 1e-2;
  std::int64_t seed = 1;
  bool force = false, quiet = false;
};

/// The run config the checkpoint carries: the env, the policy (k 4, T 5 for Koopman kinds unless --set changes
/// it) and no observation normalisation, so the stored policy sees what it was cloned on.
rl::TrainConfig imitate_config(const ImitateArgs& a) {
  rl::TrainConfig c;
  c.env = a.env;
  c.policy.kind = rl::policy_kind_from_name(a.policy);
  c.policy.actor_hidden = {64, 64};
  c.policy.actor_output_gain = 1;  // a regression target of unit scale, not PPO's near-zero start
  c.policy.koopman.latent_dim = 4;
  c.policy.koopman.horizon = 5;
  c.policy.koopman.phi_hidden = {64, 64};
  c.policy.koopman.decoder_hidden = {64, 64};
  c.seed = static_cast<std::uint64_t>(a.seed);
  c.ppo.normalize_obs = false;
  c.ppo.num_envs = 1;
  c.ppo.num_steps = 256;
  c.ppo.total_steps = 256;
  c.ppo.num_minibatches = 4;
  c.ppo.learning_rate = a.lr;
  c.ppo.koopman_lr = a.koopman_lr;
  c.ppo.matrix_norm_coef = 0.01;  // the paper's lambda_reg
  c.eval_episodes = a.episodes;
  for (const std::string& s : a.sets) rl::apply_override(c, s);
  return c;
}

struct Summary {
  double mean = 0, std = 0;
};

Summary summarise(const std::vector<double>& v) {
  Summary s;
  for (double x : v) s.mean += x;
  s.mean /= static_cast<double>(v.size());
  for (double x : v) s.std += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(s.std / static_cast<double>(v.size()));
  return s;
}

int run_imitate(const ImitateArgs& a) {
  if (!a.force && std::filesystem::exists(a.out))
    throw Error(fmt::format("imitate: {} exists (--force replaces it)", a.out));
  // Both outputs are checked before the minutes of work that make them.
  check_writable(a.out);
  if (!a.json.empty()) check_writable(a.json);
  rl::TrainConfig config = imitate_config(a);
  std::unique_ptr<envs::Env> env = envs::make_env(config.env, config.env_options);
  const envs::PendulumDef& pd = il::pendulum_def_of(*env);

  il::ValueIterationDef vd = il::grid_def(a.grid, a.torques);
  const il::ValueFunction vf(il::pendulum_task(pd), vd);
  if (!a.quiet)
    std::cout << fmt::format("value iteration: {}x{} grid, {} torques, gamma {}: {} sweeps to a sup-norm change of {:.1e} "
                             "in {:.2f}s\n",
                             vd.angle_points, vd.speed_points, vd.torque_levels, vd.gamma, vf.sweeps(), vf.last_change(),
                             vf.seconds());
  const il::Expert expert = [&vf](const Eigen::VectorXd& obs, Eigen::VectorXd& u) { u[0] = vf.action_from_obs(obs); };

  const std::uint64_t seed = static_cast<std::uint64_t>(a.seed);
  const il::ExpertDataset data = il::collect_expert(*env, expert, a.rollouts, a.steps, seed);
  if (!a.quiet)
    std::cout << fmt::format("dataset: {} rollouts x {} steps = {} transitions, expert return {:.1f} per rollout\n",
                             a.rollouts, a.steps, data.obs.rows(), summarise(data.returns).mean);

  std::unique_ptr<rl::Run> run = rl::make_run(config);
  il::CloneDef cd;
  cd.iterations = a.iterations;
  cd.batch_size = a.batch;
  cd.learning_rate = a.lr;
  cd.koopman_lr = a.koopman_lr;
  cd.fit_coef = config.ppo.fit_coef;
  cd.recons_coef = config.ppo.recons_coef;
  cd.matrix_norm_coef = config.ppo.matrix_norm_coef;
  cd.seed = seed + 1;
  cd.log_every = std::max(1, a.iterations / 10);
  const il::CloneResult cr = il::clone(*run->policy, data, cd, [&a](const il::CloneProgress& p) {
    if (!a.quiet)
      std::cout << fmt::format("  iter {:>6}  loss {:.5f}  bc {:.5f}  fit {:.5f}  recons {:.5f}\n", p.iteration, p.loss,
                               p.bc_loss, p.fit_loss, p.recons_loss);
  });
  const std::string cause = rl::divergence_cause(*run->policy);
  if (!cause.empty()) throw Error(fmt::format("imitate: the cloned policy cannot be used: {}", cause));

  // Closed loop on the same episodes (evaluate's seeding) for the expert and the learned policy.
  const std::uint64_t eval_seed = seed + 1000;
  const Summary ex = summarise(il::evaluate_expert(*env, expert, a.episodes, eval_seed));
  rl::ObsNormalizer identity(env->spec().obs_dim, config.ppo.obs_clip, false);
  const rl::EvalResult er = rl::evaluate(*env, *run->policy, identity, a.episodes, true, eval_seed);
  const double ratio = er.mean_return / ex.mean;  // returns are negative costs: 1.1 is 10% worse
  std::cout << fmt::format("{} {}: bc loss {:.5f} (dataset MSE) after {} iterations in {:.1f}s\n", config.env, a.policy,
                           cr.final_bc_loss, a.iterations, cr.seconds);
  std::cout << fmt::format("closed loop over {} episodes: expert {:.2f} +- {:.2f}, {} {:.2f} +- {:.2f} ({:.1f}% of the "
                           "expert's cost)\n",
                           a.episodes, ex.mean, ex.std, a.policy, er.mean_return, er.std_return, 100 * ratio);
  rl::save_checkpoint(a.out, *run, rl::TrainerState{});
  std::cout << "wrote " << a.out << "\n";
  if (!a.json.empty())
    bench::write_json(a.json, {{bench::str("env", config.env), bench::str("policy", a.policy),
                                bench::num("bc_loss", cr.final_bc_loss), bench::num("train_seconds", cr.seconds),
                                bench::num("expert_return", ex.mean), bench::num("expert_std", ex.std),
                                bench::num("policy_return", er.mean_return), bench::num("policy_std", er.std_return),
                                bench::num("episodes", a.episodes), bench::num("vi_seconds", vf.seconds()),
                                bench::num("vi_sweeps", vf.sweeps())}});
  return 0;
}

}  // namespace

void add_imitate(CLI::App& app, Runner& run) {
  auto a = std::make_shared<ImitateArgs>();
  CLI::App* sub = app.add_subcommand("imitate", "behaviour-clone a value-iteration expert on a pendulum (paper V-A)");
  sub->add_option("-o,--out", a->out, "checkpoint to write (FILE.koop)")->required();
  sub->add_option("--env", a->env, "a pendulum env: MpcPendulum (default) or Pendulum");
  sub->add_option("--policy", a->policy, "mlp or koopman (default)")->check(CLI::IsMember({"mlp", "koopman"}));
  add_number(sub, "--rollouts", a->rollouts, {1, 100000}, "expert rollouts in the dataset (default 60)");
  add_number(sub, "--steps", a->steps, {1, 100000}, "steps per rollout (default 100)");
  add_number(sub, "--iterations", a->iterations, {1, 100000000}, "minibatch steps (default 4000)");
  add_number(sub, "--batch", a->batch, {1, 1 << 20}, "minibatch size (default 256)");
  add_number(sub, "--lr", a->lr, {0.0, 1.0}, "learning rate of the networks (default 1e-3)");
  add_number(sub, "--koopman-lr", a->koopman_lr, {0.0, 1.0}, "learning rate of A, B, Q, R, goal (default 1e-2)");
  add_number(sub, "--grid", a->grid, {4, 2001},
             "value-iteration grid: 201 gives 200 angles x 201 speeds (the default)");
  add_number(sub, "--torques", a->torques, {2, 1001}, "value-iteration torque levels (default 21)");
  add_number(sub, "--episodes", a->episodes, {1, 100000},
             "closed-loop episodes for the returns (default 100: the cost's spread over episodes is half its mean, so 20 decide a 10 % comparison by chance)");
  add_number(sub, "--seed", a->seed, 0, "seed of the dataset, the policy and the episodes");
  sub->add_option("--set", a->sets, "config override KEY=VALUE (repeatable), e.g. koopman.latent_dim=8");
  sub->add_option("--json", a->json, "also write the numbers to FILE");
  sub->add_flag("--force", a->force, "replace an existing checkpoint");
  sub->add_flag("--quiet", a->quiet, "only the result lines");
  sub->callback([a, &run] { run = [a] { return run_imitate(*a); }; });
}

}  // namespace koop::cli
