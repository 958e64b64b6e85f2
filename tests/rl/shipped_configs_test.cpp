// Every config koop ships (configs/*.toml and configs/paper/*.toml) trains an iteration with every policy kind:
// sizes that do not fit together (a batch that does not split into its minibatches, say) fail here, not in a
// user's first run.

#include <doctest/doctest.h>

#include <filesystem>

#include "rl/run.hpp"
#include "rl/trainer.hpp"

using namespace koop;
using namespace koop::rl;
namespace fs = std::filesystem;

TEST_CASE("every shipped config trains one iteration with every policy kind, and its checkpoint acts") {
  const fs::path root = fs::temp_directory_path() / fs::path("koop-shipped-" + std::to_string(::getpid()));
  CHECK(builtin_config_names().size() >= 6);
  for (const std::string& name : builtin_config_names())
    for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman, PolicyKind::KoopmanResidual}) {
      CAPTURE(name);
      CAPTURE(policy_kind_name(kind));
      TrainConfig c;
      apply_toml(c, builtin_config(name), name);
      c.policy.kind = kind;
      c.ppo.total_steps = std::int64_t{c.ppo.num_envs} * c.ppo.num_steps;  // one iteration of the shipped size
      c.ppo.update_epochs = 1;  // the sizes are what is checked; more epochs only cost time
      c.eval_episodes = 1;
      TrainerOptions o;
      o.out_dir = (root / "run").string();
      o.force = true;
      TrainSummary s;
      REQUIRE_NOTHROW(s = train(c, o, nullptr));
      CHECK(s.iterations == 1);
      CHECK(s.skipped_updates == 0);
      CHECK(std::isfinite(s.eval.mean_return));
      LoadedPolicy p = load_policy((root / "run" / "checkpoints" / "latest.koop").string());
      CHECK(p.config.env == c.env);
    }
  fs::remove_all(root);
}

TEST_CASE("every shipped config trains SAC updates with every policy kind, and its checkpoint acts") {
  const fs::path root = fs::temp_directory_path() / fs::path("koop-shipped-sac-" + std::to_string(::getpid()));
  for (const std::string& name : builtin_config_names())
    for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman, PolicyKind::KoopmanResidual}) {
      CAPTURE(name);
      CAPTURE(policy_kind_name(kind));
      TrainConfig c;
      apply_toml(c, builtin_config(name), name);
      c.algo = "sac";
      c.policy.kind = kind;
      c.sac.learning_starts = 32;  // the shipped networks and env, with a few updates on a small batch
      c.sac.batch_size = 16;
      c.sac.steps_per_iteration = 64 * c.sac.num_envs;
      c.sac.total_steps = c.sac.steps_per_iteration;
      c.eval_episodes = 1;
      TrainerOptions o;
      o.out_dir = (root / "run").string();
      o.force = true;
      TrainSummary s;
      REQUIRE_NOTHROW(s = train(c, o, nullptr));
      CHECK(s.iterations == 1);
      CHECK(s.skipped_updates == 0);
      CHECK(std::isfinite(s.eval.mean_return));
      LoadedPolicy p = load_policy((root / "run" / "checkpoints" / "latest.koop").string());
      CHECK(p.policy->def().squashed);
    }
  fs::remove_all(root);
}
