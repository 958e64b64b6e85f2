// Checkpointing a VecEnv: a restored copy continues exactly like the original, for every env.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/envs/vec_env.hpp"

using namespace koop::envs;

namespace {

Eigen::MatrixXd actions_at(int step, int n, int m) {
  Eigen::MatrixXd a(n, m);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) a(i, j) = std::sin(0.37 * step + 1.3 * i + 0.7 * j);
  return a;
}

}  // namespace

TEST_CASE("a VecEnv restored from its state continues exactly like the original") {
  for (const char* name : {"Pendulum", "InvertedPendulum", "InvertedPendulumSwingup", "BipedalWalker"}) {
    CAPTURE(name);
    VecEnvDef def{name, {}, 3, 1};
    VecEnv original(def);
    original.reset(7);
    const int m = original.spec().act_dim;
    for (int t = 0; t < 250; ++t) original.step(actions_at(t, 3, m));  // crosses episode ends of the short envs
    const VecEnvState state = original.state();

    VecEnv restored(def);
    restored.restore(state);
    CHECK(restored.last().observations == original.last().observations);
    for (int t = 250; t < 450; ++t) {
      const VecStep& a = original.step(actions_at(t, 3, m));
      const VecStep& b = restored.step(actions_at(t, 3, m));
      REQUIRE(a.observations == b.observations);
      REQUIRE(a.rewards == b.rewards);
      REQUIRE((a.terminated == b.terminated).all());
      REQUIRE(a.finished.size() == b.finished.size());
      for (std::size_t k = 0; k < a.finished.size(); ++k) {
        CHECK(a.finished[k].episode_return == b.finished[k].episode_return);
        CHECK(a.finished[k].length == b.finished[k].length);
      }
    }
  }
}

// The cloth's replay runs through self-contact (from step 21 with these actions) on two threads at once.
TEST_CASE("a Button VecEnv restored mid-episode, past self-contact, continues exactly like the original") {
  const VecEnvDef def{"Button", {{"max_episode_steps", "40"}}, 2, 2};
  const auto act = [](int t) {
    Eigen::MatrixXd a(2, 6);
    for (int i = 0; i < 2; ++i) a.row(i) << 0.05 * std::sin(t + i), 0.3, -0.6, 0, 0.3, -0.6;
    return a;
  };
  VecEnv original(def);
  original.reset(3);
  for (int t = 0; t < 35; ++t) original.step(act(t));
  VecEnv restored(def);
  restored.restore(original.state());
  CHECK(restored.last().observations == original.last().observations);
  for (int t = 35; t < 45; ++t) {  // across the episode end at 40
    const VecStep& a = original.step(act(t));
    const VecStep& b = restored.step(act(t));
    REQUIRE(a.observations == b.observations);
    REQUIRE(a.rewards == b.rewards);
    REQUIRE(a.finished.size() == b.finished.size());
  }
}

TEST_CASE("restoring a state of another shape is refused") {
  VecEnv two({"Pendulum", {}, 2, 1});
  two.reset(1);
  VecEnv three({"Pendulum", {}, 3, 1});
  CHECK_THROWS_AS(three.restore(two.state()), EnvError);
  VecEnvState bad = two.state();
  bad.envs[0].actions = {0.1, 0.2, 0.3};
  VecEnv walker({"BipedalWalker", {}, 2, 1});
  CHECK_THROWS_AS(walker.restore(bad), EnvError);
}
