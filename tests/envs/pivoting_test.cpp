// Pivoting: the friction rule (free, slipping, held), the gripper's limits, the finger latency, the observation,
// the reward, a scripted controller that pivots from every validation angle, determinism and clean resets.

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <set>

#include "koop/envs/pivoting.hpp"
#include "koop/envs/registry.hpp"
#include "koop/envs/rng.hpp"
#include "approx.hpp"

using namespace koop::envs;

namespace {

using PoleState = Pivoting::State;
using PM = PivotingModel;

constexpr double kPoleDeg = std::numbers::pi / 180;
constexpr double kPoleJ = PM::kPoleInertia + PM::kPoleMass * PM::kPivotToCom * PM::kPivotToCom;
constexpr double kPoleCoupling = PM::kPoleMass * PM::kArmLength * PM::kPivotToCom;

/// The action that asks for gripper acceleration `accel` (rad/s²) and finger distance `distance` (m).
Eigen::VectorXd pivot_action(double accel, double distance) {
  return Eigen::VectorXd{{accel / PM::kMaxAccel, (distance - PM::kMinDistance) / 0.002 - 1}};
}

/// One step from `s` with the env's randomisation drawn by `seed`.
PoleState pivot_step_from(const PoleState& s, double accel, double distance = PM::kRestDistance, std::uint64_t seed = 0) {
  Pivoting p;
  p.reset(seed);
  p.set_state(s);
  p.step(pivot_action(accel, distance));
  return p.state();
}

/// A scripted controller that reads the whole state and the episode's finger latency: it asks for the squeeze at
/// once and, with the fingers still open, turns the gripper so that the pole swings to θ = 0 by the time the
/// squeeze lands (a PD law on the pole's relative motion, slower for a longer latency, so the gripper stays inside
/// its range meanwhile); once the fingers close the pole is held, and the gripper is brought to rest.
Eigen::VectorXd pivot_controller(const Pivoting& p) {
  const PoleState& s = p.state();
  if (s.distance < PM::kStickDistance) return pivot_action(std::clamp(-10 * s.phi_dot, -18.0, 18.0), PM::kMinDistance);
  const double scale = 40.0 / (p.latency_steps() + 2);  // the squeeze lands latency + 2 steps after it is asked
  const double kp = 400 * scale * scale, kd = 40 * scale;
  // θ̈ ≈ −(1 + M cos θ / J)·a with the fingers open: choose a for θ̈ = −kp θ − kd ω.
  const double gain = 1 + kPoleCoupling * std::cos(s.theta) / kPoleJ;
  return pivot_action(std::clamp((kp * s.theta + kd * s.omega) / gain, -18.0, 18.0), PM::kMinDistance);
}

}  // namespace

TEST_CASE("Pivoting: the spec's sizes, bounds and constants") {
  Pivoting p;
  CHECK(p.spec().obs_dim == 5);
  CHECK(p.spec().act_dim == 2);
  CHECK(p.spec().max_episode_steps == 1000);
  CHECK(p.spec().dt == 0.01);
  CHECK(kPoleJ == doctest::Approx(3.6075e-4));
  CHECK(kPoleCoupling == doctest::Approx(9.975e-4));
  CHECK(PM::kGripperRange == doctest::Approx(70 * kPoleDeg));
}

TEST_CASE("Pivoting: with the fingers open the pole turns freely against the gripper's acceleration") {
  const PoleState s = pivot_step_from({0.3, 0, 0, 0, PM::kRestDistance}, 10);
  // Stick branch with no squeeze: the friction limit is 0, so θ̈ = −(J + M cos θ)·a / J (no φ̇² term from rest).
  const double theta_accel = -(kPoleJ + kPoleCoupling * std::cos(0.3)) * 10 / kPoleJ;
  CHECK(s.omega == doctest::Approx(theta_accel * 0.01));
  CHECK(s.theta == doctest::Approx(0.3 + s.omega * 0.01));
  CHECK(s.phi_dot == doctest::Approx(0.1));
  CHECK(s.phi == doctest::Approx(0.001));
}

TEST_CASE("Pivoting: below d_min the pole is held fast, above it static friction has a limit") {
  // d < 0.0185: hard stick, whatever the pole's rate and the gripper's motion.
  PoleState s = pivot_step_from({0.4, 1.5, 0.2, 1.0, 0.018}, 18);
  CHECK(s.theta == 0.4);
  CHECK(s.omega == 0.0);
  CHECK(s.phi_dot == doctest::Approx(1.18));
  // d = 0.020 at rest: static friction supplies up to 16·(0.021 − 0.020) = 0.016 N·m, enough for a gentle turn...
  s = pivot_step_from({0.4, 0, 0, 0, 0.020}, 1);
  CHECK(s.omega == 0.0);
  // ...but not for a hard one (0.023 N·m): the rest of the torque turns the pole.
  s = pivot_step_from({0.4, 0, 0, 0, 0.020}, 18);
  const double co_rotating = (kPoleJ + kPoleCoupling * std::cos(0.4)) * 18;
  CHECK(s.omega == doctest::Approx((0.016 - co_rotating) / kPoleJ * 0.01));
}

TEST_CASE("Pivoting: a slipping pole is braked by viscous and Coulomb friction") {
  Pivoting p;
  p.reset(3);
  p.set_state({0.2, 1.0, 0, 0, 0.019});
  p.step(pivot_action(0, PM::kRestDistance));
  const double torque = -PM::kViscous * 1.0 - p.coulomb() * 0.002;
  CHECK(p.state().omega == doctest::Approx(1.0 + torque / kPoleJ * 0.01));
  CHECK(p.coulomb() >= 0.9 * PM::kCoulomb);
  CHECK(p.coulomb() <= 1.1 * PM::kCoulomb);
}

TEST_CASE("Pivoting: the gripper's speed limit and range") {
  // Past 2.1 rad/s the gripper is not accelerated further, but the pole's equation still takes the commanded
  // acceleration (free pole, fingers open: θ̈ = −(M sin θ φ̇² + (J + M cos θ)·a) / J with the old φ̇).
  const PoleState fast = pivot_step_from({0.2, 0, 0, 2.2, PM::kRestDistance}, 18);
  CHECK(fast.phi_dot == doctest::Approx(2.2));
  const double theta_accel = -(kPoleCoupling * std::sin(0.2) * 2.2 * 2.2 + (kPoleJ + kPoleCoupling * std::cos(0.2)) * 18) / kPoleJ;
  CHECK(fast.omega == doctest::Approx(theta_accel * 0.01));
  // At the edge of its range the gripper stops and its rate passes to the pole.
  const PoleState s = pivot_step_from({0, 0, PM::kGripperRange - 0.001, 1.0, 0.018}, 0);
  CHECK(s.phi == doctest::Approx(PM::kGripperRange));
  CHECK(s.phi_dot == 0.0);
  CHECK(s.omega == 0.0);  // held fast (d < d_min): the rate it received is stopped by the grip
  const PoleState free = pivot_step_from({0, 0, PM::kGripperRange - 0.001, 1.0, PM::kRestDistance}, 0);
  CHECK(free.phi_dot == 0.0);
  CHECK(free.omega == doctest::Approx(1.0));
}

TEST_CASE("Pivoting: a finger command lands after the episode's latency; commands meanwhile are dropped") {
  std::set<int> latencies;
  for (std::uint64_t seed : {0u, 1u, 2u, 3u, 4u}) {
    CAPTURE(seed);
    Pivoting p;
    p.reset(seed);
    const int latency = p.latency_steps();
    latencies.insert(latency);
    CHECK(latency >= 35);
    CHECK(latency <= 84);
    p.step(pivot_action(0, 0.018));  // taken
    for (int k = 0; k < latency; ++k) {
      p.step(pivot_action(0, 0.020));  // dropped: one is in flight
      CHECK(p.state().distance == PM::kRestDistance);
    }
    p.step(pivot_action(0, 0.020));
    CHECK(p.state().distance == doctest::Approx(0.018));
  }
  CHECK(latencies.size() > 1);  // redrawn per episode
}

TEST_CASE("Pivoting: the pole angle is measured every third step, with ±1° noise; the rest is observed exactly") {
  Pivoting p;
  p.reset(7);
  double measured = p.state().theta;  // the reset's observation was a measurement
  p.set_state({0.5, 0, 0, 0, PM::kRestDistance});
  double widest_noise = 0;
  for (int k = 1; k <= 30; ++k) {
    const Eigen::VectorXd obs = p.step(pivot_action(5, PM::kRestDistance)).observation;
    if (k % 3 == 0) measured = p.state().theta;
    CHECK(std::abs(obs[0] - measured) <= 1 * kPoleDeg);
    widest_noise = std::max(widest_noise, std::abs(obs[0] - measured));
    CHECK(obs[1] == 0.0);
    CHECK(obs[2] == p.state().phi);
    CHECK(obs[3] == p.state().phi_dot);
    CHECK(obs[4] == 0.02);
  }
  CHECK(widest_noise > 0.5 * kPoleDeg);  // the noise is there, and spans most of its ±1°
}

TEST_CASE("Pivoting: reward -|θ|/2π, plus 1 within 3°") {
  const auto reward_at = [](double theta) {
    Pivoting p;
    p.reset(0);
    p.set_state({theta, 0, 0, 0, 0.018});  // held: θ stays
    return p.step(pivot_action(0, 0.018)).reward;
  };
  CHECK(reward_at(1.0) == doctest::Approx(-1.0 / (2 * std::numbers::pi)));
  CHECK(reward_at(-2 * kPoleDeg) == doctest::Approx(1 - 2 * kPoleDeg / (2 * std::numbers::pi)));
  CHECK(reward_at(4 * kPoleDeg) == doctest::Approx(-4 * kPoleDeg / (2 * std::numbers::pi)));
}

TEST_CASE("Pivoting: a scripted controller pivots to |θ| < 3° and holds from every validation angle") {
  for (const double start : {-40.0, -30.0, -20.0, -10.0, 10.0, 20.0, 30.0, 40.0}) {
    for (std::uint64_t seed : {0u, 1u, 2u}) {
      CAPTURE(start);
      CAPTURE(seed);
      auto env = make_env("Pivoting", {{"start_deg", std::to_string(start)}});
      auto& p = dynamic_cast<Pivoting&>(*env);
      p.reset(seed);
      CHECK(p.state().theta == doctest::Approx(start * kPoleDeg));
      double total = 0;
      StepResult r;
      do {
        r = p.step(pivot_controller(p));
        total += r.reward;
      } while (!r.done());
      CHECK(std::abs(p.state().theta) < 3 * kPoleDeg);
      CHECK(p.success().value());
      CHECK(total > 800);  // doing nothing returns about -100
    }
  }
}

TEST_CASE("Pivoting: options and their errors") {
  CHECK_THROWS_WITH_AS(make_env("Pivoting", {{"start_deg", "north"}}),
                       doctest::Contains("start_deg must be a finite number"), EnvError);
  CHECK_THROWS_WITH_AS(make_env("Pivoting", {{"start_deg", "200"}}),
                       "Pivoting: option start_deg must be random or a number in [-180, 180], got '200'", EnvError);
  auto env = make_env("Pivoting", {{"start_deg", "random"}});
  double lowest = 1, highest = -1;
  for (std::uint64_t seed = 0; seed < 300; ++seed) {
    env->reset(seed);
    const double theta = dynamic_cast<Pivoting&>(*env).state().theta;
    lowest = std::min(lowest, theta);
    highest = std::max(highest, theta);
  }
  CHECK(lowest >= -72 * kPoleDeg);
  CHECK(highest <= 72 * kPoleDeg);
  CHECK(lowest < -65 * kPoleDeg);
  CHECK(highest > 65 * kPoleDeg);
}

TEST_CASE("Pivoting: determined by its seed; a reset leaves nothing of the last episode") {
  const auto run = [](Pivoting& p, std::uint64_t seed) {
    EnvRng actions(5);
    p.reset(seed);
    Eigen::VectorXd trace(0);
    for (int k = 0; k < 400; ++k) {
      const Eigen::VectorXd obs = p.step(Eigen::VectorXd{{actions.uniform(-1, 1), actions.uniform(-1, 1)}}).observation;
      trace.conservativeResize(trace.size() + 5);
      trace.tail(5) = obs;
    }
    return trace;
  };
  Pivoting fresh, used;
  used.reset(1);
  for (int k = 0; k < 77; ++k) used.step(pivot_action(18, 0.017));  // mid-episode, a command in flight, the counter at 77
  CHECK_MAT_NEAR(run(fresh, 11), run(used, 11), 0.0);
}
