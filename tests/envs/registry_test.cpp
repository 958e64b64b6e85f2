// The registry: names, options, and the errors for unknown ones.

#include <doctest/doctest.h>

#include <string>

#include "koop/envs/registry.hpp"

using namespace koop::envs;

namespace {

std::string message_of(const std::string& name, const EnvOptions& options) {
  try {
    make_env(name, options);
  } catch (const EnvError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("every registered name makes an env with that spec name") {
  const std::vector<std::string> names = env_names();
  CHECK(names == std::vector<std::string>{"Ant", "BipedalWalker", "BipedalWalkerHardcore", "Block2D", "Button",
                                          "HalfCheetah", "Hopper", "InvertedPendulum", "InvertedPendulumSwingup",
                                          "MpcPendulum", "Pendulum", "Pivoting", "Walker2D"});
  for (const std::string& n : names) {
    CAPTURE(n);
    auto env = make_env(n);
    CHECK(env->spec().name == n);
    CHECK(env->reset(0).size() == env->spec().obs_dim);
  }
}

TEST_CASE("sizes, time limits and time steps") {
  struct Expect {
    const char* name;
    int obs, act, limit;
    double dt;
  };
  for (const Expect& x : {Expect{"Pendulum", 3, 1, 200, 0.05}, Expect{"MpcPendulum", 3, 1, 100, 0.05},
                          Expect{"InvertedPendulum", 5, 1, 1000, 0.0165},
                          Expect{"InvertedPendulumSwingup", 5, 1, 1000, 0.0165},
                          Expect{"BipedalWalker", 24, 4, 1600, 0.02}, Expect{"BipedalWalkerHardcore", 24, 4, 2000, 0.02},
                          Expect{"HalfCheetah", 26, 6, 1000, 0.0165}, Expect{"Ant", 28, 8, 1000, 0.0165},
                          Expect{"Walker2D", 22, 6, 1000, 0.0165}, Expect{"Hopper", 15, 3, 1000, 0.0165},
                          Expect{"Block2D", 4, 2, 200, 0.0165}, Expect{"Pivoting", 5, 2, 1000, 0.01},
                          Expect{"Button", 12, 6, 200, 0.016}}) {
    CAPTURE(x.name);
    const EnvSpec s = make_env(x.name)->spec();
    CHECK(s.obs_dim == x.obs);
    CHECK(s.act_dim == x.act);
    CHECK(s.max_episode_steps == x.limit);
    CHECK(s.dt == doctest::Approx(x.dt));
  }
}

TEST_CASE("options: hardcore, gravity, time limit") {
  CHECK(make_env("BipedalWalker", {{"hardcore", "true"}})->spec().name == "BipedalWalkerHardcore");
  CHECK(make_env("BipedalWalker", {{"hardcore", "true"}})->spec().max_episode_steps == 2000);
  CHECK(make_env("BipedalWalkerHardcore", {{"hardcore", "false"}})->spec().name == "BipedalWalker");
  CHECK(make_env("Pendulum", {{"max_episode_steps", "50"}})->spec().max_episode_steps == 50);
  CHECK(env_options("BipedalWalker") == EnvOptions{{"hardcore", "false"}});
  CHECK(env_options("Pendulum") == EnvOptions{{"g", "10"}});

  // Gravity changes the dynamics: the same state falls faster under larger g.
  auto low = make_env("Pendulum", {{"g", "5"}}), high = make_env("Pendulum", {{"g", "20"}});
  low->reset(4);
  high->reset(4);
  const double v_low = low->step(Eigen::VectorXd::Zero(1)).observation[2];
  const double v_high = high->step(Eigen::VectorXd::Zero(1)).observation[2];
  CHECK(std::abs(v_high) > std::abs(v_low));
}

TEST_CASE("unknown names and options list the known ones; bad values are named") {
  CHECK(message_of("Walker", {}) ==
        "unknown env 'Walker' (known: Ant, BipedalWalker, BipedalWalkerHardcore, Block2D, Button, HalfCheetah, "
        "Hopper, InvertedPendulum, InvertedPendulumSwingup, MpcPendulum, Pendulum, Pivoting, Walker2D)");
  CHECK(message_of("Ant", {{"legs", "6"}}) == "Ant: unknown option 'legs' (known: max_episode_steps)");
  CHECK(make_env("HalfCheetah", {{"max_episode_steps", "77"}})->spec().max_episode_steps == 77);
  CHECK(message_of("BipedalWalker", {{"hardcor", "true"}}) ==
        "BipedalWalker: unknown option 'hardcor' (known: max_episode_steps, hardcore)");
  CHECK(message_of("InvertedPendulum", {{"swingup", "1"}}) ==
        "InvertedPendulum: unknown option 'swingup' (known: max_episode_steps)");
  CHECK(message_of("BipedalWalker", {{"hardcore", "maybe"}}) ==
        "BipedalWalker: option hardcore must be true or false, got 'maybe'");
  CHECK(message_of("Pendulum", {{"max_episode_steps", "-3"}}) ==
        "Pendulum: option max_episode_steps must be an integer in [1, 1000000], got '-3'");
  CHECK(message_of("Pendulum", {{"max_episode_steps", "12x"}}) ==
        "Pendulum: option max_episode_steps must be an integer in [1, 1000000], got '12x'");
  CHECK(message_of("Pendulum", {{"max_episode_steps", "1000001"}}) ==
        "Pendulum: option max_episode_steps must be an integer in [1, 1000000], got '1000001'");
  CHECK(make_env("Pendulum", {{"max_episode_steps", "1000000"}})->spec().max_episode_steps == 1000000);
  CHECK(message_of("Pendulum", {{"g", "ten"}}) == "Pendulum: option g must be a finite number, got 'ten'");
  CHECK(message_of("Pendulum", {{"g", "nan"}}) == "Pendulum: option g must be a finite number, got 'nan'");
  CHECK_THROWS_AS(env_options("Nope"), EnvError);
}
