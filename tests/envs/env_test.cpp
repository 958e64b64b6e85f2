// The Env base class: validation, clipping, time limits, blow-up handling — on a tiny env built for the test.

#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "koop/envs/env.hpp"

using namespace koop::envs;

namespace {

/// A counter env: the state is a running sum of (clipped) actions; it terminates when the sum passes 10 and
/// produces NaN when asked to through `poison`.
class SumEnv final : public Env {
 public:
  SumEnv() : Env(make_spec()) {}
  double sum = 0;
  Eigen::VectorXd last_action = Eigen::VectorXd::Zero(2);
  int poison = 0;  // 1: NaN observation, 2: NaN reward, 3: report a physics error

  Scene scene() const override { return {}; }
  void step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& a) override { sum += a.sum(); }

 private:
  static EnvSpec make_spec() {
    EnvSpec s;
    s.name = "Sum";
    s.obs_dim = 1;
    s.act_dim = 2;
    s.obs_low = constant_bounds(1, -INFINITY);
    s.obs_high = constant_bounds(1, INFINITY);
    s.act_low = Eigen::Vector2d(-1, 0);
    s.act_high = Eigen::Vector2d(1, 2);
    s.max_episode_steps = 5;
    return s;
  }
  void on_reset(Eigen::Ref<Eigen::VectorXd> obs) override {
    sum = rng().uniform(0, 1);
    obs[0] = sum;
  }
  Transition on_step(const Eigen::VectorXd& a, Eigen::Ref<Eigen::VectorXd> obs) override {
    last_action = a;
    sum += a.sum();
    obs[0] = poison == 1 ? std::numeric_limits<double>::quiet_NaN() : sum;
    Transition t;
    t.reward = poison == 2 ? std::numeric_limits<double>::infinity() : a.sum();
    t.terminated = sum > 10;
    t.physics_error = poison == 3;
    return t;
  }
};

}  // namespace

TEST_CASE("reset with a seed repeats; reset without one continues the stream") {
  SumEnv a, b;
  const double first = a.reset(7)[0];
  CHECK(b.reset(7)[0] == first);
  const double second = a.reset()[0];
  CHECK(second != first);
  CHECK(b.reset()[0] == second);
  CHECK(a.reset(8)[0] != first);
}

TEST_CASE("actions are clipped into the bounds") {
  SumEnv e;
  e.reset(1);
  e.step(Eigen::Vector2d(-5, 5));
  CHECK(e.last_action[0] == -1);
  CHECK(e.last_action[1] == 2);
  e.step(Eigen::Vector2d(0.25, 0.5));
  CHECK(e.last_action[0] == 0.25);
  CHECK(e.last_action[1] == 0.5);
}

TEST_CASE("the time limit truncates; the task terminates; a finished episode must be reset") {
  SumEnv e;
  e.reset(1);
  for (int i = 0; i < 4; ++i) {
    const StepResult r = e.step(Eigen::Vector2d(0, 0));
    CHECK_FALSE(r.done());
  }
  const StepResult last = e.step(Eigen::Vector2d(0, 0));
  CHECK(last.truncated);
  CHECK_FALSE(last.terminated);
  CHECK(e.needs_reset());
  CHECK_THROWS_AS(e.step(Eigen::Vector2d(0, 0)), EnvError);

  e.reset(1);
  CHECK(e.elapsed_steps() == 0);
  int steps = 0;
  StepResult r;
  do {
    r = e.step(Eigen::Vector2d(1, 2));
    ++steps;
  } while (!r.done());
  CHECK(steps == 4);  // sum passes 10 on the fourth step of +3, before the limit of 5
  CHECK(r.terminated);
  CHECK_FALSE(r.truncated);
}

TEST_CASE("both flags when the task ends on the last allowed step") {
  SumEnv e;
  e.set_max_episode_steps(4);
  e.reset(1);
  StepResult r;
  for (int i = 0; i < 4; ++i) r = e.step(Eigen::Vector2d(1, 2));
  CHECK(r.terminated);
  CHECK(r.truncated);
  CHECK_THROWS_AS(e.set_max_episode_steps(0), EnvError);
}

TEST_CASE("bad actions throw clear errors and leave the env untouched") {
  SumEnv e;
  e.reset(3);
  e.step(Eigen::Vector2d(0.5, 0.5));
  const double sum = e.sum;
  const int steps = e.elapsed_steps();
  CHECK_THROWS_WITH_AS(e.step(Eigen::Vector3d(0, 0, 0)), "env 'Sum': action has 3 entries, expected 2", EnvError);
  CHECK_THROWS_WITH_AS(e.step(Eigen::Vector2d(0, NAN)), "env 'Sum': action entry 1 is not finite", EnvError);
  CHECK_THROWS_AS(e.step(Eigen::Vector2d(INFINITY, 0)), EnvError);
  CHECK(e.sum == sum);
  CHECK(e.elapsed_steps() == steps);
  CHECK_FALSE(e.needs_reset());
  Eigen::VectorXd small(3);
  CHECK_THROWS_AS(e.step_into(Eigen::Vector2d(0, 0), small), EnvError);
  CHECK_THROWS_AS(e.reset_into(1, small), EnvError);
}

TEST_CASE("stepping before the first reset is an error") {
  SumEnv e;
  CHECK_THROWS_WITH_AS(e.step(Eigen::Vector2d(0, 0)),
                       "env 'Sum': step() before reset() or after the episode ended; call reset()", EnvError);
}

TEST_CASE("a blow-up ends the episode with the flag and leaks no NaN") {
  for (int poison = 1; poison <= 3; ++poison) {
    CAPTURE(poison);
    SumEnv e;
    e.reset(1);
    e.poison = poison;
    const StepResult r = e.step(Eigen::Vector2d(0.5, 0.5));
    CHECK(r.physics_error);
    CHECK(r.terminated);
    CHECK(std::isfinite(r.reward));
    CHECK(r.observation.allFinite());
    CHECK(e.needs_reset());
    e.poison = 0;
    e.reset(2);
    CHECK_FALSE(e.step(Eigen::Vector2d(0, 0)).physics_error);
  }
}
