// Steady-state stepping allocates nothing: env steps, VecEnv batches on the worker pool, and the automatic resets
// of the pendulums. Every heap allocation on every thread is counted (tests/alloc_counter.cpp).

#include <doctest/doctest.h>

#include <algorithm>

#include "alloc_counter.hpp"
#include "koop/envs/bipedal_walker.hpp"
#include "koop/envs/registry.hpp"
#include "koop/envs/vec_env.hpp"

using namespace koop::envs;

namespace {

/// Heap calls made by f().
template <class F>
long heap_calls(F&& f) {
  const long before = static_cast<long>(koop::test::heap_allocations());
  f();
  return static_cast<long>(koop::test::heap_allocations()) - before;
}

/// A wide stance for both walker legs (the test in bipedal_walker_test.cpp explains it): no falls, so no resets.
void stance(const Eigen::Ref<const Eigen::VectorXd>& obs, Eigen::Ref<Eigen::VectorXd> a) {
  for (int leg = 0; leg < 2; ++leg) {
    const double hip = obs[4 + 5 * leg], hip_speed = obs[5 + 5 * leg] * 4;
    const double knee = obs[6 + 5 * leg] - 1.0, knee_speed = obs[7 + 5 * leg] * 6;
    a[2 * leg] = std::clamp(2.0 * ((leg == 0 ? 0.6 : -0.6) - hip) - 0.1 * hip_speed, -1.0, 1.0);
    a[2 * leg + 1] = std::clamp(2.0 * (-0.5 - knee) - 0.1 * knee_speed, -1.0, 1.0);
  }
}

}  // namespace

TEST_CASE("the counter sees allocations") {
  const long calls = heap_calls([] {
    Eigen::VectorXd v(1000);
    v.setZero();
    CHECK(v.sum() == 0);
  });
  CHECK(calls >= 1);
}

TEST_CASE("pendulum and pivoting batches, automatic resets included, allocate nothing") {
  for (const char* name : {"Pendulum", "InvertedPendulumSwingup", "Pivoting"}) {
    CAPTURE(name);
    VecEnv v(VecEnvDef{name, {{"max_episode_steps", "25"}}, 4, 2});
    v.reset(1);
    Eigen::MatrixXd actions = Eigen::MatrixXd::Constant(4, v.spec().act_dim, 0.5);
    for (int i = 0; i < 60; ++i) v.step(actions);  // warm-up: Bullet sizes its solver arrays on first use
    long episodes = 0;
    const long calls = heap_calls([&] {
      for (int i = 0; i < 200; ++i) {
        actions(i % 4, 0) = -actions(i % 4, 0);
        episodes += static_cast<long>(v.step(actions).finished.size());
      }
    });
    CHECK(episodes == 4 * 8);
    CHECK(calls == 0);
  }
}

// Bullet's solver keeps its arrays between steps and grows them to the most contacts seen so far: after a warm-up
// of a few thousand steps nothing allocates any more.
TEST_CASE("3D walker and Block2D steps and resets allocate nothing after warm-up, alone or batched") {
  for (const char* name : {"HalfCheetah", "Ant", "Walker2D", "Hopper", "Block2D"}) {
    CAPTURE(name);
    auto env = make_env(name);
    const int n = env->spec().act_dim;
    Eigen::VectorXd obs = env->reset(3), a(n);
    EnvRng rng(1);
    auto random = [&] {
      for (int k = 0; k < n; ++k) a[k] = rng.uniform(-1, 1);
    };
    for (int i = 0; i < 3000; ++i) {
      random();
      if (env->step_into(a, obs).done()) env->reset_into(obs);
    }
    const long calls = heap_calls([&] {
      for (int i = 0; i < 300; ++i) {
        random();
        // Resets keep the world and its contact caches.
        if (env->step_into(a, obs).done() || i % 100 == 99) env->reset_into(obs);
      }
    });
    CHECK(calls == 0);

    VecEnv v(VecEnvDef{name, {{"max_episode_steps", "40"}}, 4, 2});
    v.reset(5);
    Eigen::MatrixXd actions(4, n);
    auto random_batch = [&] {
      for (Eigen::Index j = 0; j < actions.cols(); ++j)
        for (Eigen::Index i = 0; i < actions.rows(); ++i) actions(i, j) = rng.uniform(-1, 1);
    };
    for (int i = 0; i < 2000; ++i) {
      random_batch();
      v.step(actions);
    }
    long episodes = 0;
    const long batch_calls = heap_calls([&] {
      for (int i = 0; i < 200; ++i) {
        random_batch();
        episodes += static_cast<long>(v.step(actions).finished.size());
      }
    });
    CHECK(episodes >= 4 * 4);
    CHECK(batch_calls == 0);
  }
}

TEST_CASE("walker steps allocate nothing, alone or batched") {
  BipedalWalker w;
  Eigen::VectorXd obs = w.reset(3), a(4);
  for (int i = 0; i < 50; ++i) {
    stance(obs, a);
    w.step_into(a, obs);
  }
  long calls = heap_calls([&] {
    for (int i = 0; i < 200; ++i) {
      stance(obs, a);
      REQUIRE_FALSE(w.step_into(a, obs).done());
    }
  });
  CHECK(calls == 0);

  VecEnv v(VecEnvDef{"BipedalWalker", {}, 4, 2});
  Eigen::MatrixXd batch_obs = v.reset(5), actions(4, 4);
  Eigen::VectorXd row_obs(24), row_act(4);
  auto control = [&] {
    for (int i = 0; i < 4; ++i) {
      row_obs = batch_obs.row(i).transpose();
      stance(row_obs, row_act);
      actions.row(i) = row_act.transpose();
    }
  };
  for (int i = 0; i < 50; ++i) {
    control();
    batch_obs = v.step(actions).observations;
  }
  long episodes = 0;
  calls = heap_calls([&] {
    for (int i = 0; i < 200; ++i) {
      control();
      const VecStep& out = v.step(actions);
      episodes += static_cast<long>(out.finished.size());
      batch_obs = out.observations;
    }
  });
  CHECK(episodes == 0);
  CHECK(calls == 0);

  // A walker reset builds a fresh Box2D world (so an episode depends only on its seed): that allocates, a little.
  const long reset_calls = heap_calls([&] { w.reset(4); });
  MESSAGE("heap calls in one BipedalWalker reset: " << reset_calls);
  CHECK(reset_calls < 100);
}
