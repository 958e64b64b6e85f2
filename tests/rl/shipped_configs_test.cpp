// Every config koop ships (configs/*.toml and configs/paper/*.toml) trains an iteration with every policy kind:
// sizes that do not fit together (a batch that does not split into its minibatches, say) fail here, not in a
// user's first run.

#include <doctest/doctest.h>

#include <filesystem>
#include <functional>

#include "koop/rl/run.hpp"
#include "koop/rl/trainer.hpp"

using namespace koop;
using namespace koop::rl;
namespace fs = std::filesystem;

namespace {

/// Trains `adjust` applied to every shipped config for one iteration, with every policy kind or (`kinds_in_turn`)
/// one kind per config in turn, and checks that the run applied every update and that its checkpoint loads and acts.
void train_every_config(const std::string& tag, bool kinds_in_turn, const std::function<void(TrainConfig&)>& adjust) {
  const fs::path root = fs::temp_directory_path() / fs::path("koop-shipped-" + tag + "-" + std::to_string(::getpid()));
  CHECK(builtin_config_names().size() >= 6);
  const PolicyKind kinds[] = {PolicyKind::Mlp, PolicyKind::Koopman, PolicyKind::KoopmanResidual};
  std::size_t turn = 0;
  for (const std::string& name : builtin_config_names())
    for (PolicyKind kind : kinds) {
      if (kinds_in_turn && kind != kinds[turn % 3]) continue;
      CAPTURE(name);
      CAPTURE(policy_kind_name(kind));
      TrainConfig c;
      apply_toml(c, builtin_config(name), name);
      c.policy.kind = kind;
      c.eval_episodes = 1;
      adjust(c);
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
      CHECK(p.policy->def().squashed == (c.algo == "sac"));
      if (kinds_in_turn) ++turn;
    }
  fs::remove_all(root);
}

}  // namespace

TEST_CASE("every shipped config trains one iteration with every policy kind, and its checkpoint acts") {
  train_every_config("ppo", false, [](TrainConfig& c) {
    if (c.env == "Button") {
      // A cloth step costs milliseconds (a shipped batch, minutes): one minibatch of the shipped size instead, and
      // a short evaluation episode.
      c.env_options["max_episode_steps"] = "20";
      const int minibatch = c.ppo.num_envs * c.ppo.num_steps / c.ppo.num_minibatches;
      REQUIRE(minibatch % c.ppo.num_envs == 0);
      c.ppo.num_steps = minibatch / c.ppo.num_envs;
      c.ppo.num_minibatches = 1;
    }
    c.ppo.total_steps = std::int64_t{c.ppo.num_envs} * c.ppo.num_steps;  // one iteration of the shipped size
    c.ppo.update_epochs = 1;  // the sizes are what is checked; more epochs only cost time
  });
}

TEST_CASE("every shipped config trains SAC updates with a policy kind (each kind in turn), and its checkpoint acts") {
  // One kind per config keeps this short under the sanitizers; over the ten configs every kind trains on several.
  train_every_config("sac", true, [](TrainConfig& c) {
    c.algo = "sac";
    c.sac.learning_starts = 32;  // the shipped networks and env, with a few updates on a small batch
    c.sac.batch_size = 16;
    if (c.env == "Button") c.env_options["max_episode_steps"] = "20";  // see above
    c.sac.steps_per_iteration = (c.env == "Button" ? 40 : 64) * c.sac.num_envs;
    c.sac.total_steps = c.sac.steps_per_iteration;
  });
}
