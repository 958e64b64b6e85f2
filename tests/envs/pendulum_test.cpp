// Pendulum: one step against the dynamics integrated by hand, the reward on constructed states, resets, limits.

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "koop/envs/pendulum.hpp"
#include "torque.hpp"

using namespace koop::envs;
using koop::test::torque;

namespace {

constexpr double kPi = std::numbers::pi;

}  // namespace

TEST_CASE("wrap_angle maps onto [-pi, pi)") {
  CHECK(wrap_angle(0.5) == doctest::Approx(0.5));
  CHECK(wrap_angle(kPi) == doctest::Approx(-kPi));
  CHECK(wrap_angle(-kPi) == doctest::Approx(-kPi));
  CHECK(wrap_angle(3 * kPi / 2) == doctest::Approx(-kPi / 2));
  CHECK(wrap_angle(-3 * kPi / 2) == doctest::Approx(kPi / 2));
  CHECK(wrap_angle(10 * kPi + 0.25) == doctest::Approx(0.25));
}

TEST_CASE("one step matches the hand-integrated dynamics and the reward of the state before it") {
  Pendulum p;
  p.reset(0);
  const double th = 2.0, thd = -1.5, u = 1.2;
  p.set_state(th, thd);
  const StepResult r = p.step(torque(u));
  // θ̈ = 3g/(2l)·sin θ + 3/(m l²)·u with g 10, m 1, l 1; speed first, then the angle with the new speed.
  const double thd_new = thd + (15.0 * std::sin(th) + 3.0 * u) * 0.05;
  const double th_new = th + thd_new * 0.05;
  CHECK(p.angular_velocity() == doctest::Approx(thd_new).epsilon(1e-12));
  CHECK(p.angle() == doctest::Approx(th_new).epsilon(1e-12));
  CHECK(r.observation[0] == doctest::Approx(std::cos(th_new)));
  CHECK(r.observation[1] == doctest::Approx(std::sin(th_new)));
  CHECK(r.observation[2] == doctest::Approx(thd_new));
  CHECK(r.reward == doctest::Approx(-(th * th + 0.1 * thd * thd + 0.001 * u * u)).epsilon(1e-12));
}

TEST_CASE("the reward wraps the angle and the torque is clipped to 2") {
  Pendulum p, q;
  p.reset(0);
  q.reset(0);
  p.set_state(2 * kPi + 0.3, 0.0);
  const double r = p.step(torque(5.0)).reward;
  CHECK(r == doctest::Approx(-(0.3 * 0.3 + 0.001 * 4.0)));
  q.set_state(2 * kPi + 0.3, 0.0);
  q.step(torque(2.0));
  CHECK(p.angular_velocity() == q.angular_velocity());

  Pendulum down;
  down.reset(0);
  down.set_state(kPi, 0.0);
  CHECK(down.step(torque(0)).reward == doctest::Approx(-kPi * kPi));
}

TEST_CASE("the angular speed is clipped to 8") {
  Pendulum p;
  p.reset(0);
  p.set_state(kPi / 2, 7.9);
  p.step(torque(2.0));
  CHECK(p.angular_velocity() == 8.0);
  p.set_state(-kPi / 2, -7.9);
  p.step(torque(-2.0));
  CHECK(p.angular_velocity() == -8.0);
}

TEST_CASE("resets draw theta in [-pi, pi) and speed in [-1, 1); episodes last 200 steps") {
  Pendulum p;
  double min_th = 10, max_th = -10, max_speed = 0;
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    const Eigen::VectorXd obs = p.reset(seed);
    CHECK(obs[0] == doctest::Approx(std::cos(p.angle())));
    min_th = std::min(min_th, p.angle());
    max_th = std::max(max_th, p.angle());
    max_speed = std::max(max_speed, std::abs(p.angular_velocity()));
  }
  CHECK(min_th >= -kPi);
  CHECK(max_th < kPi);
  CHECK(max_th - min_th > 5.5);  // covers the circle
  CHECK(max_speed <= 1.0);
  CHECK(max_speed > 0.9);

  p.reset(1);
  int steps = 0;
  StepResult r;
  do {
    r = p.step(torque(0.3));
    ++steps;
  } while (!r.done());
  CHECK(steps == 200);
  CHECK(r.truncated);
  CHECK_FALSE(r.terminated);
}

TEST_CASE("a non-finite state is a physics error, not a crash") {
  Pendulum p;
  p.reset(0);
  p.set_state(0.1, INFINITY);
  const StepResult r = p.step(torque(0));
  CHECK(r.physics_error);
  CHECK(r.terminated);
  CHECK(r.observation.allFinite());
}

TEST_CASE("the scene shows the rod pointing up at theta 0") {
  Pendulum p;
  p.reset(0);
  p.set_state(0, 0);
  const Scene s = p.scene();
  REQUIRE(!s.shapes.empty());
  const auto* rod = std::get_if<Polygon>(&s.shapes[0]);
  REQUIRE(rod);
  double top = -10;
  for (const Point& pt : rod->points) top = std::max(top, pt.y);
  CHECK(top == doctest::Approx(1.0));
}
