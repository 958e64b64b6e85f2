// InvertedPendulum and InvertedPendulumSwingup: the Bullet model against the cart-pole equations, rewards,
// terminations, resets, and blow-ups.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/envs/inverted_pendulum.hpp"

using namespace koop::envs;

namespace {

using State = InvertedPendulum::State;

Eigen::VectorXd push(double a) { return Eigen::VectorXd::Constant(1, a); }

/// Cart and pole accelerations from rest (ẋ = θ̇ = 0) under slider force f, from the Lagrangian of a cart of mass
/// M carrying a pole of mass m, inertia I about its COM, COM at distance l from the hinge and angle offset delta.
std::pair<double, double> accelerations_from_rest(const InvertedPendulum& p, double theta, double f) {
  const double M = p.cart_mass(), m = p.pole_mass(), I = p.pole_inertia(), g = 9.8;
  const double cx = 0.0005, cz = 0.3;  // the pole's COM in its own frame: the midpoint of (0,0,0)-(0.001,0,0.6)
  const double l = std::hypot(cx, cz), phi = theta + std::atan2(cx, cz);
  // (M + m)·ẍ + m l cos φ·θ̈ = f ;  m l cos φ·ẍ + (I + m l²)·θ̈ = m g l sin φ
  const double a11 = M + m, a12 = m * l * std::cos(phi), a22 = I + m * l * l;
  const double b1 = f, b2 = m * g * l * std::sin(phi);
  const double det = a11 * a22 - a12 * a12;
  return {(b1 * a22 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det};
}

}  // namespace

TEST_CASE("masses and inertia from the model's geometry") {
  InvertedPendulum p;
  CHECK(p.cart_mass() == doctest::Approx(10.472).epsilon(1e-4));
  CHECK(p.pole_mass() == doctest::Approx(5.0186).epsilon(1e-4));
  // Bullet's box-of-bounds estimate for a 0.698 m × 0.098 m pole about its middle.
  CHECK(p.pole_inertia() == doctest::Approx(5.0186 / 12 * (0.698 * 0.698 + 0.099 * 0.099)).epsilon(0.02));
}

TEST_CASE("the first step from rest follows the cart-pole equations") {
  struct Case {
    double theta, action;
  };
  for (const Case c : {Case{0.1, 0.0}, Case{0.0, 1.0}, Case{-0.05, -0.4}, Case{0.15, 0.7}}) {
    CAPTURE(c.theta);
    CAPTURE(c.action);
    InvertedPendulum p;
    p.reset(0);
    p.set_state({0, 0, c.theta, 0});
    p.step(push(c.action));
    const auto [xdd, thdd] = accelerations_from_rest(p, c.theta, 100 * c.action);
    const State s = p.state();
    // Velocities are integrated first and then move the positions (semi-implicit Euler, dt 0.0165).
    CHECK(s.x_dot == doctest::Approx(xdd * 0.0165).epsilon(1e-6));
    CHECK(s.theta_dot == doctest::Approx(thdd * 0.0165).epsilon(1e-6));
    CHECK(s.x == doctest::Approx(s.x_dot * 0.0165).epsilon(1e-6));
    CHECK(s.theta == doctest::Approx(c.theta + s.theta_dot * 0.0165).epsilon(1e-6));
  }
}

TEST_CASE("the slider stops at +-1 m") {
  InvertedPendulum p(InvertedPendulumDef{.swingup = true});
  p.reset(0);
  p.set_state({0.9, 3.0, 0, 0});
  for (int i = 0; i < 60; ++i) p.step(push(1.0));
  CHECK(p.state().x < 1.05);
  CHECK(p.state().x > 0.9);
}

TEST_CASE("balance: +1 per step, terminated past 0.2 rad, observation from the joint state") {
  InvertedPendulum p;
  p.reset(3);
  p.set_state({0.2, -0.1, 0.19, 2.0});
  const StepResult r = p.step(push(0.0));
  const State s = p.state();
  CHECK(s.theta > 0.2);
  CHECK(r.terminated);
  CHECK(r.reward == 1.0);
  CHECK(r.observation[0] == s.x);
  CHECK(r.observation[1] == s.x_dot);
  CHECK(r.observation[2] == std::cos(s.theta));
  CHECK(r.observation[3] == std::sin(s.theta));
  CHECK(r.observation[4] == s.theta_dot);

  p.reset(3);
  p.set_state({0, 0, -0.05, 0});
  const StepResult fine = p.step(push(0.0));
  CHECK_FALSE(fine.terminated);
  CHECK(fine.reward == 1.0);
}

TEST_CASE("swing-up: reward cos(theta) after the step, never terminated, truncated at 1000") {
  InvertedPendulum p(InvertedPendulumDef{.swingup = true});
  p.reset(1);
  p.set_state({0, 0, 0.5, 3.0});
  const StepResult r = p.step(push(0.3));
  CHECK(r.reward == doctest::Approx(std::cos(p.state().theta)).epsilon(1e-12));
  CHECK(p.state().theta > 0.5);

  p.reset(2);
  int steps = 0;
  StepResult last;
  do {
    last = p.step(push(std::sin(0.05 * steps)));
    ++steps;
    CHECK_FALSE(last.terminated);
  } while (!last.done());
  CHECK(steps == 1000);
  CHECK(last.truncated);
}

TEST_CASE("resets: upright or hanging with a small random angle, at rest at x = 0") {
  InvertedPendulum balance, swing(InvertedPendulumDef{.swingup = true});
  for (std::uint64_t seed = 0; seed < 50; ++seed) {
    CAPTURE(seed);
    balance.reset(seed);
    swing.reset(seed);
    const State b = balance.state(), s = swing.state();
    CHECK(std::abs(b.theta) <= 0.1);
    CHECK(b.x == 0);
    CHECK(b.x_dot == 0);
    CHECK(b.theta_dot == 0);
    CHECK(s.theta == doctest::Approx(3.1415 + b.theta).epsilon(1e-12));  // same seed, same draw
  }
}

TEST_CASE("actions are clipped to [-1, 1]") {
  InvertedPendulum a, b;
  a.reset(5);
  b.reset(5);
  a.step(push(3.0));
  b.step(push(1.0));
  CHECK(a.state().x_dot == b.state().x_dot);
}

TEST_CASE("an episode depends only on its seed, not on what the env did before") {
  InvertedPendulum used(InvertedPendulumDef{.swingup = true}), fresh(InvertedPendulumDef{.swingup = true});
  EnvRng actions(9);
  used.reset(1);
  for (int i = 0; i < 3000; ++i) {
    if (used.needs_reset()) used.reset();
    used.step(push(actions.uniform(-1, 1)));
  }
  used.reset(42);
  fresh.reset(42);
  for (int i = 0; i < 300; ++i) {
    const double a = std::sin(0.1 * i);
    const StepResult ru = used.step(push(a)), rf = fresh.step(push(a));
    REQUIRE(ru.observation == rf.observation);
    REQUIRE(ru.reward == rf.reward);
  }
}

TEST_CASE("non-finite and runaway states end the episode with the flag") {
  InvertedPendulum p(InvertedPendulumDef{.swingup = true});
  p.reset(0);
  p.set_state({0, 0, NAN, 0});
  StepResult r = p.step(push(0));
  CHECK(r.physics_error);
  CHECK(r.terminated);
  CHECK(r.observation.allFinite());

  p.reset(0);
  p.set_state({0, 0, 0, 1e7});
  r = p.step(push(0));
  CHECK(r.physics_error);
  CHECK(r.terminated);
  p.reset(0);
  CHECK_FALSE(p.step(push(0)).physics_error);
}

TEST_CASE("the scene puts the cart at x and the pole tip where the angle points") {
  InvertedPendulum p;
  p.reset(0);
  p.set_state({0.4, 0, 0.5, 0});
  const Scene s = p.scene();
  // The pole is the wide line starting at the cart's hinge.
  const Line* pole = nullptr;
  for (const Shape& shape : s.shapes)
    if (const auto* l = std::get_if<Line>(&shape); l && l->width > 0.05) pole = l;
  REQUIRE(pole);
  REQUIRE(pole->points.size() == 2);
  CHECK(pole->points[0].x == doctest::Approx(0.4));
  CHECK(pole->points[0].y == doctest::Approx(0));
  // Rotating the tip (0.001, 0.6) by 0.5 rad about +y moves it towards +x.
  CHECK(pole->points[1].x == doctest::Approx(0.4 + 0.001 * std::cos(0.5) + 0.6 * std::sin(0.5)));
  CHECK(pole->points[1].y == doctest::Approx(-0.001 * std::sin(0.5) + 0.6 * std::cos(0.5)));
  CHECK(s.camera.x_min < -1.0);
  CHECK(s.camera.x_max > 1.0);
}
