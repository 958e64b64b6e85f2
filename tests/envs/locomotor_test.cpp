// HalfCheetah, Ant, Walker2D and Hopper together: observation layout and scaling, every reward term recomputed from the
// state, the previous step's contacts, time limits, seeds, bad actions and blow-ups.

#include <doctest/doctest.h>

#include <cmath>
#include <memory>

#include "koop/envs/ant.hpp"
#include "koop/envs/half_cheetah.hpp"
#include "koop/envs/hopper.hpp"
#include "koop/envs/walker2d.hpp"

using namespace koop::envs;

namespace {

std::unique_ptr<Locomotor> make(const std::string& name) {
  if (name == "HalfCheetah") return std::make_unique<HalfCheetah>();
  if (name == "Walker2D") return std::make_unique<Walker2D>();
  if (name == "Hopper") return std::make_unique<Hopper>();
  return std::make_unique<Ant>();
}

const char* const kNames[] = {"HalfCheetah", "Ant", "Walker2D", "Hopper"};

Eigen::VectorXd random_action(EnvRng& rng, int n, double reach) {
  Eigen::VectorXd a(n);
  for (int k = 0; k < n; ++k) a[k] = rng.uniform(-reach, reach);
  return a;
}

double clip5(double v) { return std::max(-5.0, std::min(5.0, v)); }

/// The observation pybullet's calc_state makes from `env`'s current state and the given contacts.
Eigen::VectorXd expected_obs(const Locomotor& env, const Eigen::VectorXd& contacts) {
  const Locomotor::State s = env.state();
  const Eigen::Vector3d rpy = env.torso_rpy();
  const Eigen::Vector2d c = env.parts_centre();
  const double yaw = rpy[2], angle = std::atan2(-c.y(), 1000 - c.x()) - yaw;
  const Eigen::VectorXd lo = env.joint_lower(), hi = env.joint_upper();
  const auto n = s.joint_pos.size();
  Eigen::VectorXd o(8 + 2 * n + contacts.size());
  o[0] = s.torso_position.z() - env.initial_z();
  o[1] = std::sin(angle);
  o[2] = std::cos(angle);
  o[3] = 0.3 * (std::cos(yaw) * s.torso_velocity.x() + std::sin(yaw) * s.torso_velocity.y());
  o[4] = 0.3 * (-std::sin(yaw) * s.torso_velocity.x() + std::cos(yaw) * s.torso_velocity.y());
  o[5] = 0.3 * s.torso_velocity.z();
  o[6] = rpy[0];
  o[7] = rpy[1];
  for (Eigen::Index k = 0; k < n; ++k) {
    o[8 + 2 * k] = 2 * (s.joint_pos[k] - 0.5 * (lo[k] + hi[k])) / (hi[k] - lo[k]);
    o[9 + 2 * k] = 0.1 * s.joint_vel[k];
  }
  o.tail(contacts.size()) = contacts;
  return o.unaryExpr(&clip5);
}

}  // namespace

TEST_CASE("sizes, bounds and time step") {
  HalfCheetah c;
  Ant a;
  Walker2D w;
  CHECK(c.spec().obs_dim == 26);
  CHECK(c.spec().act_dim == 6);
  CHECK(a.spec().obs_dim == 28);
  CHECK(a.spec().act_dim == 8);
  CHECK(w.spec().obs_dim == 22);
  CHECK(w.spec().act_dim == 6);
  CHECK(c.foot_names() == std::vector<std::string>{"ffoot", "fshin", "fthigh", "bfoot", "bshin", "bthigh"});
  CHECK(a.foot_names() ==
        std::vector<std::string>{"front_left_foot", "front_right_foot", "left_back_foot", "right_back_foot"});
  CHECK(w.foot_names() == std::vector<std::string>{"foot", "foot_left"});
  for (const Locomotor* e : {static_cast<const Locomotor*>(&c), static_cast<const Locomotor*>(&a),
                             static_cast<const Locomotor*>(&w)}) {
    CHECK(e->spec().max_episode_steps == 1000);
    CHECK(e->spec().dt == doctest::Approx(0.0165));
    CHECK(e->spec().act_high == Eigen::VectorXd::Ones(e->spec().act_dim));
    CHECK(std::isinf(e->spec().obs_high[0]));
  }
}

TEST_CASE("every observation entry and reward term, recomputed from the state, over random steps") {
  for (const char* name : kNames) {
    CAPTURE(name);
    auto env = make(name);
    Eigen::VectorXd obs = env->reset(11);
    const int n = env->spec().act_dim;
    const auto feet = env->spec().obs_dim - 8 - 2 * n;
    Eigen::VectorXd contacts = Eigen::VectorXd::Zero(feet);
    CHECK(obs.isApprox(expected_obs(*env, contacts), 1e-12));
    CHECK(obs[0] == 0);
    EnvRng rng(3);
    Eigen::Vector2d centre = env->parts_centre();
    int at_limit_steps = 0, contact_steps = 0;
    for (int step = 0; step < 300; ++step) {
      CAPTURE(step);
      const Eigen::VectorXd a = random_action(rng, n, 1.3);  // beyond ±1 now and then: the cost sees the raw action
      const StepResult r = env->step(a);
      // The observation carries the contacts found after the previous step.
      const Eigen::VectorXd expected = expected_obs(*env, contacts);
      for (Eigen::Index i = 0; i < expected.size(); ++i)
        REQUIRE(r.observation[i] == doctest::Approx(expected[i]).epsilon(1e-12));
      const Locomotor::RewardTerms& t = env->reward_terms();
      Eigen::VectorXd raw_speed(n), rel(n);
      const Locomotor::State s = env->state();
      for (int k = 0; k < n; ++k) {
        raw_speed[k] = 0.1 * s.joint_vel[k];
        rel[k] = 2 * (s.joint_pos[k] - 0.5 * (env->joint_lower()[k] + env->joint_upper()[k])) /
                 (env->joint_upper()[k] - env->joint_lower()[k]);
      }
      for (int k = 0; k < n; ++k) CHECK(r.observation[9 + 2 * k] == clip5(raw_speed[k]));
      CHECK(t.electricity == doctest::Approx(-2.0 * (a.cwiseProduct(raw_speed)).cwiseAbs().mean() -
                                             0.1 * a.array().square().mean()).epsilon(1e-12));
      const double at_limit = static_cast<double>((rel.array().abs() > 0.99).count());
      CHECK(t.joints_at_limit == doctest::Approx(-0.1 * at_limit));
      at_limit_steps += at_limit > 0;
      // Progress: the drop in distance from the parts' centre to the target (1000, 0), per second.
      const Eigen::Vector2d now = env->parts_centre();
      const double before = std::hypot(1000 - centre.x(), centre.y()), after = std::hypot(1000 - now.x(), now.y());
      CHECK(t.progress == doctest::Approx((before - after) / 0.0165).epsilon(1e-6));
      centre = now;
      CHECK(r.reward == doctest::Approx(t.alive + t.progress + t.electricity + t.joints_at_limit).epsilon(1e-12));
      CHECK(std::abs(t.alive) == 1.0);
      // What the next observation will report.
      const std::vector<std::string> feet_names = env->foot_names();
      for (Eigen::Index f = 0; f < feet; ++f) contacts[f] = env->touches_floor(feet_names[static_cast<std::size_t>(f)]);
      contact_steps += contacts.sum() > 0;
      if (r.done()) {  // the walker falls within tens of steps under random actions
        CHECK(r.terminated);
        CHECK(t.alive == -1);
        env->reset();
        contacts.setZero();
        centre = env->parts_centre();
      }
    }
    CHECK(at_limit_steps > 0);   // both branches of each term were seen
    CHECK(contact_steps > 100);
  }
}

TEST_CASE("the walking target: parts' centre, floor included, and the angle to (1000, 0)") {
  HalfCheetah c;
  c.reset(0);
  Locomotor::State s = c.state();
  s.joint_pos.setZero();
  s.torso_position = {2.0, 0, 1.5};  // in the air: no contacts
  c.set_state(s);
  // Four parts at the torso (three root dummies and the torso), two at each limb's pivot (dummy and limb), the floor.
  const double pivots = -0.5 + (-0.5 + 0.16) + (-0.5 + 0.16 - 0.28) + 0.5 + (0.5 - 0.14) + (0.5 - 0.14 + 0.13);
  CHECK(c.parts_centre().x() == doctest::Approx((4 * 2.0 + 2 * (6 * 2.0 + pivots)) / 17));
  CHECK(c.parts_centre().y() == 0);

  Ant a;
  a.reset(0);
  Locomotor::State t = a.state();
  t.joint_pos.setZero();
  t.torso_position = {1.0, -2.0, 1.0};
  t.torso_orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()));
  a.set_state(t);
  // 21 parts, symmetric about the torso centre at rest, and the floor at the origin.
  CHECK(a.parts_centre().x() == doctest::Approx(21.0 / 22.0));
  CHECK(a.parts_centre().y() == doctest::Approx(-2.0 * 21.0 / 22.0));
  CHECK(a.torso_rpy()[2] == doctest::Approx(0.4));
  const StepResult r = a.step(Eigen::VectorXd::Zero(8));
  const Eigen::Vector2d centre = a.parts_centre();
  const double angle = std::atan2(-centre.y(), 1000 - centre.x()) - a.torso_rpy()[2];
  CHECK(r.observation[1] == doctest::Approx(std::sin(angle)));
  CHECK(r.observation[2] == doctest::Approx(std::cos(angle)));
}

TEST_CASE("an episode depends only on its seed, bit for bit") {
  for (const char* name : kNames) {
    CAPTURE(name);
    auto used = make(name), fresh = make(name);
    EnvRng rng(8);
    used->reset(1);
    for (int i = 0; i < 1500; ++i) {
      if (used->needs_reset()) used->reset();
      used->step(random_action(rng, used->spec().act_dim, 1.0));
    }
    REQUIRE(used->reset(42) == fresh->reset(42));
    EnvRng actions(2);
    for (int i = 0; i < 200; ++i) {
      const Eigen::VectorXd a = random_action(actions, used->spec().act_dim, 1.0);
      const StepResult ru = used->step(a), rf = fresh->step(a);
      REQUIRE(ru.observation == rf.observation);
      REQUIRE(ru.reward == rf.reward);
      REQUIRE(ru.terminated == rf.terminated);
      if (ru.done()) break;
    }
    // Different seeds start differently.
    CHECK(used->reset(43) != fresh->reset(42));
  }
}

TEST_CASE("bad actions are refused and leave the env as it was") {
  for (const char* name : kNames) {
    CAPTURE(name);
    auto env = make(name), twin = make(name);
    env->reset(5);
    twin->reset(5);
    const int n = env->spec().act_dim;
    Eigen::VectorXd bad = Eigen::VectorXd::Zero(n);
    bad[n - 1] = NAN;
    CHECK_THROWS_AS(env->step(bad), EnvError);
    CHECK_THROWS_AS(env->step(Eigen::VectorXd::Zero(n + 1)), EnvError);
    CHECK(env->elapsed_steps() == 0);
    const Eigen::VectorXd a = Eigen::VectorXd::Constant(n, 0.5);
    CHECK(env->step(a).observation == twin->step(a).observation);
  }
}

TEST_CASE("time limit: truncated at 1000 steps; the option changes it") {
  HalfCheetah c;
  c.reset(0);
  EnvRng rng(1);
  int steps = 0;
  StepResult last;
  do {
    last = c.step(random_action(rng, 6, 1.0));
    ++steps;
    REQUIRE_FALSE(last.terminated);
  } while (!last.done());
  CHECK(steps == 1000);
  CHECK(last.truncated);
  Ant a(AntDef{.max_episode_steps = 30});
  a.reset(0);
  for (int i = 0; i < 29; ++i) REQUIRE_FALSE(a.step(random_action(rng, 8, 1.0)).done());
  CHECK(a.step(random_action(rng, 8, 1.0)).truncated);
}

TEST_CASE("non-finite and runaway states end the episode with the flag") {
  for (const char* name : kNames) {
    CAPTURE(name);
    auto env = make(name);
    env->reset(0);
    Locomotor::State s = env->state();
    s.joint_pos[0] = NAN;
    env->set_state(s);
    StepResult r = env->step(Eigen::VectorXd::Zero(env->spec().act_dim));
    CHECK(r.physics_error);
    CHECK(r.terminated);
    CHECK(r.observation.allFinite());
    env->reset(0);
    s = env->state();
    s.joint_vel[1] = 1e6;
    env->set_state(s);
    r = env->step(Eigen::VectorXd::Zero(env->spec().act_dim));
    CHECK(r.physics_error);
    env->reset(0);
    CHECK_FALSE(env->step(Eigen::VectorXd::Zero(env->spec().act_dim)).physics_error);
  }
}

TEST_CASE("scenes: the camera follows the torso; every capsule and sphere is drawn") {
  for (const char* name : kNames) {
    CAPTURE(name);
    auto env = make(name);
    env->reset(0);
    const Scene before = env->scene();
    Locomotor::State s = env->state();
    s.torso_position.x() += 3.0;
    env->set_state(s);
    const Scene after = env->scene();
    // The side view maps x to x; the oblique one is turned by 30 degrees about z (cos 30 of the shift).
    const double shift = std::string(name) != "Ant" ? 3.0 : 3.0 * std::cos(M_PI / 6);
    CHECK(after.camera.x_min - before.camera.x_min == doctest::Approx(shift));
    CHECK(after.camera.x_max - after.camera.x_min == doctest::Approx(1.5 * (after.camera.y_max - after.camera.y_min)));
    int capsules = 0, spheres = 0;
    for (const Shape& shape : after.shapes) {
      if (const auto* l = std::get_if<Line>(&shape); l && l->width > 0.05) ++capsules;
      if (std::holds_alternative<Circle>(shape)) ++spheres;
    }
    // The oblique view adds each part's shadow on the floor.
    const std::string n(name);
    const int expected = n == "HalfCheetah" ? 8 : n == "Walker2D" ? 7 : n == "Hopper" ? 4 : 2 * 12;
    CHECK(capsules == expected);
    CHECK(spheres == (std::string(name) == "Ant" ? 2 * 1 : 0));
  }
}
