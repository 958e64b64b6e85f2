// Configs: TOML layering, --set overrides, errors with file and line, and a resolved config that reads back.

#include <doctest/doctest.h>

#include <charconv>
#include <optional>
#include <cmath>
#include <sstream>

#include "koop/rl/config.hpp"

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
  CHECK_THROWS_WITH_AS(apply_toml(c, "[ppo]\nnum_envs = 0\n", "my.toml"),
                       doctest::Contains("'ppo.num_envs' must be an integer in [1, 4096] (got 0)"), Error);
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
  // [] is no hidden layers, as in a TOML file: a linear decoder
  apply_override(c, "koopman.decoder_hidden=[ ]");
  CHECK(c.policy.koopman.decoder_hidden.empty());
  TrainConfig from_file;
  apply_toml(from_file, "[koopman]\ndecoder_hidden = []\n", "my.toml");
  CHECK(from_file.policy.koopman.decoder_hidden.empty());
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

namespace {

/// The value to_toml writes for `key` ("section.name"), as text.
std::string shown_value(const TrainConfig& c, const std::string& key) {
  const std::string section = key.substr(0, key.find('.')), name = key.substr(key.find('.') + 1);
  std::stringstream ss(to_toml(c));
  std::string line, current;
  while (std::getline(ss, line)) {
    if (!line.empty() && line[0] == '[') current = line.substr(1, line.size() - 2);
    if (current == section && line.rfind(name + " = ", 0) == 0) return line.substr(name.size() + 3);
  }
  return "<missing>";
}

std::optional<std::int64_t> as_int64(const std::string& s) {
  std::int64_t v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) return std::nullopt;
  return v;
}

bool numeric_key(const std::string& allowed) { return allowed.rfind("an integer", 0) == 0 || allowed.find("number") != std::string::npos; }

}  // namespace

TEST_CASE("every key rejects values outside its range before narrowing them, naming the key and the range") {
  const std::vector<std::string> hostile = {
      "nan", "-nan", "inf", "-inf", "1e400", "1e300", "-1e300", "-1", "0", "0.5", "1.5", "2147483647", "2147483648",
      "4294967296", "4294967297", "9223372036854775807", "-9223372036854775808", "99999999999999999999", "[0]",
      "[-3, 4]", "[99999999]", "[16384, 16384]", "[1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1]", "\"\"", "", "yes"};
  const auto ranges = config_key_ranges();
  REQUIRE(ranges.size() == config_keys().size());
  for (const auto& [key, allowed] : ranges) {
    CAPTURE(key);
    CHECK_FALSE(allowed.empty());
    for (const std::string& value : hostile) {
      CAPTURE(value);
      TrainConfig c;
      try {
        apply_override(c, key + "=" + value);
      } catch (const Error& e) {
        const std::string msg = e.what();
        CHECK(msg.find("'" + key + "'") != std::string::npos);
        if (numeric_key(allowed)) CHECK(msg.find(allowed) != std::string::npos);
        continue;
      }
      // Accepted: the value must be stored exactly as given (nothing wrapped or rounded to another number) ...
      const std::string shown = shown_value(c, key);
      if (auto given = as_int64(value); given && numeric_key(allowed)) {
        if (allowed.rfind("an integer", 0) == 0)
          CHECK(shown == value);
        else
          CHECK(std::stod(shown) == static_cast<double>(*given));
      }
      // ... and be finite.
      CHECK(shown.find("nan") == std::string::npos);
      CHECK(shown.find("inf") == std::string::npos);
    }
    // Not-a-number and infinity are never a setting, in a file or on a command line.
    for (const char* bad : {"nan", "inf", "-inf"}) {
      TrainConfig c;
      const std::string quoted_key = "'" + key + "'";
      CHECK_THROWS_WITH_AS(apply_override(c, key + "=" + bad), doctest::Contains(quoted_key.c_str()), Error);
      const std::string section = key.substr(0, key.find('.')), name = key.substr(key.find('.') + 1);
      CHECK_THROWS_WITH_AS(apply_toml(c, "[" + section + "]\n" + name + " = " + bad + "\n", "f.toml"),
                           doctest::Contains("f.toml:2:"), Error);
    }
  }
}

TEST_CASE("every integer key refuses a value that would wrap in the type that stores it") {
  for (const auto& [key, allowed] : config_key_ranges()) {
    if (allowed.rfind("an integer", 0) != 0) continue;
    CAPTURE(key);
    for (const char* v : {"4294967296", "4294967297", "-4294967295", "-1"}) {
      TrainConfig c;
      try {
        apply_override(c, key + "=" + v);
        CHECK(shown_value(c, key) == v);  // only a key stored in 64 bits (the seed) may take these
      } catch (const Error& e) {
        CHECK(std::string(e.what()).find(allowed) != std::string::npos);
      }
    }
  }
}

TEST_CASE("every shipped config passes the limits across keys") {
  for (const std::string& name : builtin_config_names()) {
    CAPTURE(name);
    TrainConfig c;
    apply_toml(c, builtin_config(name), name);
    CHECK_NOTHROW(validate(c));
  }
}

TEST_CASE("limits across keys are checked up front, naming the keys") {
  TrainConfig ok;
  CHECK_NOTHROW(validate(ok));
  TrainConfig c;
  c.ppo.num_envs = 4096;
  c.ppo.num_steps = 1 << 20;
  CHECK_THROWS_WITH_AS(validate(c), doctest::Contains("ppo.num_envs x ppo.num_steps"), Error);
  c = TrainConfig();
  c.ppo.num_steps = 1000;
  c.ppo.num_minibatches = 32;
  CHECK_THROWS_WITH_AS(validate(c), doctest::Contains("ppo.num_minibatches = 32 must divide the 1000"), Error);
  c.ppo.num_minibatches = 2000;
  CHECK_THROWS_WITH_AS(validate(c), doctest::Contains("ppo.num_minibatches"), Error);
  c = TrainConfig();
  c.ppo.num_steps = 1;
  c.ppo.num_minibatches = 1;
  c.ppo.total_steps = std::int64_t{1} << 40;
  CHECK_THROWS_WITH_AS(validate(c), doctest::Contains("ppo.total_steps"), Error);
  c = TrainConfig();
  c.policy.koopman.latent_dim = 1024;
  c.policy.koopman.horizon = 1000;
  CHECK_THROWS_WITH_AS(validate(c), doctest::Contains("koopman.latent_dim^2 x koopman.horizon"), Error);
}
