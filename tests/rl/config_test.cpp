// Configs: TOML layering, --set overrides, errors with file and line, and a resolved config that reads back.

#include <doctest/doctest.h>

#include "rl/config.hpp"

using namespace koop;
using namespace koop::rl;

TEST_CASE("a TOML document sets every kind of key") {
  TrainConfig c;
  apply_toml(c, R"(
[env]
name = "Pendulum"
[env.options]
max_episode_steps = 150
[policy]
kind = "koopman-residual"
actor_hidden = [32, 16]
activation = "relu"
[koopman]
horizon = 7
goal = "state"
[ppo]
num_envs = 8
learning_rate = 1e-3
gamma = 1
clip_vloss = false
)",
             "test.toml");
  CHECK(c.env == "Pendulum");
  CHECK(c.env_options.at("max_episode_steps") == "150");
  CHECK(c.policy.kind == PolicyKind::KoopmanResidual);
  CHECK(c.policy.actor_hidden == std::vector<Index>{32, 16});
  CHECK(c.policy.activation == nn::Activation::Relu);
  CHECK(c.policy.koopman.horizon == 7);
  CHECK(c.policy.koopman.goal == koopman::GoalMode::State);
  CHECK(c.ppo.num_envs == 8);
  CHECK(c.ppo.learning_rate == 1e-3);
  CHECK(c.ppo.gamma == 1.0);  // an integer where a number is expected is fine
  CHECK_FALSE(c.ppo.clip_vloss);
}

TEST_CASE("bad config input names the file, the line and the key") {
  TrainConfig c;
  CHECK_THROWS_WITH_AS(apply_toml(c, "[ppo]\nnum_envs = 4\nnum_env = 8\n", "my.toml"),
                       doctest::Contains("my.toml:3:1: unknown key 'ppo.num_env'"), Error);
  CHECK_THROWS_WITH_AS(apply_toml(c, "[ppo]\nnum_envs = \"four\"\n", "my.toml"),
                       doctest::Contains("my.toml:2:12: 'ppo.num_envs' must be an integer"), Error);
  CHECK_THROWS_WITH_AS(apply_toml(c, "[ppo]\nnum_envs = 0\n", "my.toml"), doctest::Contains("at least 1"), Error);
  CHECK_THROWS_WITH_AS(apply_toml(c, "[ppo\nnum_envs = 4\n", "broken.toml"), doctest::Contains("broken.toml:1:"), Error);
  CHECK_THROWS_WITH_AS(apply_toml(c, "[policy]\nkind = \"transformer\"\n", "my.toml"),
                       doctest::Contains("known: mlp, koopman, koopman-residual"), Error);
  CHECK_THROWS_WITH_AS(apply_toml_file(c, "/no/such/file.toml"), doctest::Contains("cannot read"), Error);
  CHECK_THROWS_WITH_AS(apply_toml(c, "[nonsense]\nx = 1\n", "my.toml"), doctest::Contains("unknown key"), Error);
}

TEST_CASE("--set overrides parse values by the key's type") {
  TrainConfig c;
  apply_override(c, "ppo.num_envs=16");
  apply_override(c, "ppo.gamma=0.999");
  apply_override(c, "ppo.anneal_lr=false");
  apply_override(c, "koopman.phi_hidden=[128,128]");
  apply_override(c, "policy.critic_hidden=64,32");
  apply_override(c, "policy.kind=mlp");
  apply_override(c, "env.options.hardcore=true");
  CHECK(c.ppo.num_envs == 16);
  CHECK(c.ppo.gamma == 0.999);
  CHECK_FALSE(c.ppo.anneal_lr);
  CHECK(c.policy.koopman.phi_hidden == std::vector<Index>{128, 128});
  CHECK(c.policy.critic_hidden == std::vector<Index>{64, 32});
  CHECK(c.policy.kind == PolicyKind::Mlp);
  CHECK(c.env_options.at("hardcore") == "true");
  CHECK_THROWS_WITH_AS(apply_override(c, "ppo.bogus=1"), doctest::Contains("unknown key 'ppo.bogus'"), Error);
  CHECK_THROWS_WITH_AS(apply_override(c, "ppo.num_envs=many"), doctest::Contains("must be an integer"), Error);
  CHECK_THROWS_AS(apply_override(c, "novalue"), Error);
}

TEST_CASE("the resolved config reads back to the same settings") {
  TrainConfig c;
  apply_toml(c, builtin_config("BipedalWalker"), "builtin");
  apply_override(c, "env.options.hardcore=true");
  apply_override(c, "koopman.learn_r=true");
  TrainConfig back;
  apply_toml(back, to_toml(c), "resolved");
  CHECK(to_toml(back) == to_toml(c));
  CHECK(back.env_options.at("hardcore") == "true");
  CHECK(back.policy.koopman.learn_r);
}

TEST_CASE("every shipped config is valid") {
  CHECK(builtin_config_names().size() >= 4);
  for (const std::string& name : builtin_config_names()) {
    CAPTURE(name);
    TrainConfig c;
    CHECK_NOTHROW(apply_toml(c, builtin_config(name), name));
    // configs/NAME.toml is for env NAME; configs/paper/NAME.toml too
    CHECK(c.env == name.substr(name.find('/') + 1));
  }
  CHECK(builtin_config("NoSuchEnv").empty());
}
