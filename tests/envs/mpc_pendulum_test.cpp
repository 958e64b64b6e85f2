// MpcPendulum: the pendulum of locuslab/mpc.pytorch (mpc/env_dx/pendulum.py), checked step by step against its
// equations worked by hand: θ̇' = θ̇ + dt(3g/(2l) sin θ + 3/(ml²) u), θ' = θ + dt θ̇', g 10, m 1, l 1, dt 0.05,
// u clamped to ±2, no speed clip; cost ½[(cos θ − 1)² + sin²θ + 0.1θ̇² + 0.001u²].

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "koop/envs/pendulum.hpp"
#include "koop/envs/registry.hpp"
#include "torque.hpp"

using namespace koop::envs;
using koop::test::torque;

namespace {

Pendulum& as_pendulum(Env& e) { return dynamic_cast<Pendulum&>(e); }

}  // namespace

TEST_CASE("MpcPendulum: one step from (1, 0.5) under u = 1 is the hand-computed one") {
  auto env = make_env("MpcPendulum");
  env->reset(0);
  as_pendulum(*env).set_state(1.0, 0.5);
  const StepResult r = env->step(torque(1.0));
  // θ̇' = 0.5 + 0.05(15 sin 1 + 3) = 0.5 + 0.05(12.62206 + 3) = 1.281103; θ' = 1 + 0.05 · 1.281103 = 1.064055.
  const double thd = 0.5 + 0.05 * (15 * std::sin(1.0) + 3), th = 1.0 + 0.05 * thd;
  CHECK(thd == doctest::Approx(1.281103).epsilon(1e-6));
  CHECK(as_pendulum(*env).angular_velocity() == doctest::Approx(thd).epsilon(1e-12));
  CHECK(as_pendulum(*env).angle() == doctest::Approx(th).epsilon(1e-12));
  CHECK(r.observation[0] == doctest::Approx(std::cos(th)));
  CHECK(r.observation[1] == doctest::Approx(std::sin(th)));
  CHECK(r.observation[2] == doctest::Approx(thd));
  // ½[(cos 1 − 1)² + sin²1 + 0.1 · 0.25 + 0.001] = ½[2 − 2 cos 1 + 0.026] = 0.472698.
  CHECK(r.reward == doctest::Approx(-(1 - std::cos(1.0) + 0.013)).epsilon(1e-12));
  CHECK(r.reward == doctest::Approx(-0.472698).epsilon(1e-5));
}

TEST_CASE("MpcPendulum: torque is clamped to 2, speed is not clipped, the goal costs nothing") {
  auto a = make_env("MpcPendulum"), b = make_env("MpcPendulum");
  a->reset(0);
  b->reset(0);
  as_pendulum(*a).set_state(0.3, 9.0);
  as_pendulum(*b).set_state(0.3, 9.0);
  a->step(torque(7.0));
  b->step(torque(2.0));
  CHECK(as_pendulum(*a).angular_velocity() == as_pendulum(*b).angular_velocity());
  // 9 + 0.05(15 sin 0.3 + 6) = 9.521640: above the classic task's clip of 8.
  CHECK(as_pendulum(*a).angular_velocity() == doctest::Approx(9 + 0.05 * (15 * std::sin(0.3) + 6)).epsilon(1e-12));

  auto up = make_env("MpcPendulum");
  up->reset(0);
  as_pendulum(*up).set_state(0, 0);
  const StepResult r = up->step(torque(0));
  CHECK(r.reward == doctest::Approx(0.0));
  CHECK(as_pendulum(*up).angle() == 0.0);
  // Hanging down at rest: ½(4 + 0) = 2, whichever way the angle is wound.
  CHECK(pendulum_cost(mpc_pendulum_def(), std::numbers::pi, 0, 0) == doctest::Approx(2.0));
  CHECK(pendulum_cost(mpc_pendulum_def(), 3 * std::numbers::pi, 0, 0) == doctest::Approx(2.0));
}

TEST_CASE("MpcPendulum: 100-step episodes, the classic task's resets and gravity option") {
  auto env = make_env("MpcPendulum", {{"g", "9.81"}});
  CHECK(env->spec().name == "MpcPendulum");
  CHECK(env->spec().max_episode_steps == 100);
  CHECK(std::isinf(env->spec().obs_high[2]));
  env->reset(3);
  as_pendulum(*env).set_state(0.5, 0);
  env->step(torque(0));
  CHECK(as_pendulum(*env).angular_velocity() == doctest::Approx(0.05 * 1.5 * 9.81 * std::sin(0.5)).epsilon(1e-12));
  int steps = 1;
  while (!env->step(torque(0)).truncated) ++steps;
  CHECK(steps + 1 == 100);
}
