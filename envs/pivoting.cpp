#include "koop/envs/pivoting.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace koop::envs {

namespace {

using PM = PivotingModel;  // a name of its own: the unity build joins every env file into one unit

constexpr double kRadPerDeg = std::numbers::pi / 180;
constexpr double kStartRange = 72 * kRadPerDeg;  // the official reset's θ ~ U(−72°, 72°)
constexpr double kNoise = 1 * kRadPerDeg;        // U(±1°) on the measured angle
constexpr double kObservedDistance = 0.02;  // the official observation's constant fifth entry
constexpr int kHoldSteps = 100;             // "pivoted and held": the final second within the band
constexpr double kInvTwoPi = 0.5 * std::numbers::inv_pi;  // a product: a division per step costs 15% of the step

// J = I + m r² and M = m l r, the coefficients of the pole's equation of motion in the turning gripper's frame.
constexpr double kJ = PM::kPoleInertia + PM::kPoleMass * PM::kPivotToCom * PM::kPivotToCom;
constexpr double kCoupling = PM::kPoleMass * PM::kArmLength * PM::kPivotToCom;

EnvSpec pivoting_spec(const PivotingDef& d) {
  EnvSpec s;
  s.name = "Pivoting";
  s.obs_dim = 5;
  s.act_dim = 2;
  s.obs_low = Eigen::VectorXd{{-std::numbers::pi, -INFINITY, -PM::kGripperRange, -INFINITY, PM::kMinDistance}};
  s.obs_high = Eigen::VectorXd{{std::numbers::pi, INFINITY, PM::kGripperRange, INFINITY, PM::kRestDistance}};
  s.act_low = constant_bounds(2, -1);
  s.act_high = constant_bounds(2, 1);
  s.max_episode_steps = d.max_episode_steps;
  s.dt = PM::kDt;
  return s;
}

}  // namespace

Pivoting::Pivoting(const PivotingDef& def) : Env(pivoting_spec(def)), def_(def) {
  if (!std::isnan(def.start_angle) && !(std::abs(def.start_angle) <= std::numbers::pi))
    throw EnvError("Pivoting: start_angle must be in [-pi, pi] rad (or NaN for a random start)");
}

void Pivoting::on_reset(Eigen::Ref<Eigen::VectorXd> obs) {
  const double theta = rng().uniform(-kStartRange, kStartRange);
  state_ = {std::isnan(def_.start_angle) ? theta : def_.start_angle, 0, 0, 0, PM::kRestDistance};
  coulomb_ = PM::kCoulomb * rng().uniform(0.9, 1.1);
  // int() of 50·(U − 0.3) truncates toward zero, as the official draw does: an offset in [−14, 34].
  latency_ = PM::kLatencySteps + static_cast<int>(50 * (rng().uniform() - 0.3));
  command_pending_ = false;
  command_age_ = 0;
  on_target_ = 0;
  // koop departs here: the official env keeps its measurement counter across episodes, so an episode would depend
  // on the ones before it; koop restarts it, so that the first observation of every episode is a measurement.
  until_measured_ = 0;
  observe(obs);
}

void Pivoting::integrate(double accel) {
  State& s = state_;
  const State old = s;
  // The gripper: no further acceleration past its speed limit; semi-implicit Euler; at the edge of its range the
  // gripper stops and its rate passes to the pole (relative to the gripper, the pole keeps turning).
  const double gripper_accel = std::abs(old.phi_dot) > PM::kMaxGripperSpeed ? 0.0 : accel;
  double phi_dot = old.phi_dot + gripper_accel * PM::kDt;
  double phi = old.phi + phi_dot * PM::kDt;
  double omega = old.omega;
  if (std::abs(phi) > PM::kGripperRange) {
    omega += phi_dot;
    phi_dot = 0;
    phi = std::clamp(phi, -PM::kGripperRange, PM::kGripperRange);
  }
  // The friction torque at the fingers, from the state before the step. The torque that would make the pole turn
  // with the gripper is what static friction must supply; it can, up to kγ per metre of squeeze.
  const double squeeze = PM::kRestDistance - old.distance;
  const double sin_t = std::sin(old.theta), cos_t = std::cos(old.theta);
  const double co_rotating = kCoupling * sin_t * old.phi_dot * old.phi_dot + (kJ + kCoupling * cos_t) * accel;
  double torque = 0;
  if (std::abs(old.omega) < PM::kSlipSpeed || old.distance < PM::kStickDistance) {
    torque = co_rotating;
    if (old.distance >= PM::kStickDistance) {
      torque = std::clamp(torque, -PM::kStaticPerMetre * squeeze, PM::kStaticPerMetre * squeeze);
    } else {
      omega = 0;  // squeezed past d_min: the pole is held fast
    }
  } else {
    torque = -PM::kViscous * old.omega - coulomb_ * squeeze * (old.omega > 0 ? 1.0 : -1.0);
  }
  // The pole (the official step uses the commanded acceleration here, not the speed-limited one).
  const double theta_accel = (torque - co_rotating) / kJ;
  omega += theta_accel * PM::kDt;
  double theta = old.theta + omega * PM::kDt;
  if (std::abs(theta) > std::numbers::pi) {
    omega = 0;
    theta = std::clamp(theta, -std::numbers::pi, std::numbers::pi);
  }
  s.theta = theta;
  s.omega = omega;
  s.phi = phi;
  s.phi_dot = phi_dot;
}

void Pivoting::command_fingers(double distance) {
  // One command in flight at a time: a new one is taken only when the last was applied; it is applied once it has
  // waited more than the episode's latency. Commands given meanwhile are dropped.
  if (!command_pending_) {
    command_pending_ = true;
    commanded_distance_ = distance;
    command_age_ = 0;
  } else {
    ++command_age_;
  }
  if (command_age_ > latency_) {
    state_.distance = commanded_distance_;
    command_pending_ = false;
  }
}

Env::Transition Pivoting::on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) {
  Transition t;
  Pivoting::step_physics_only(action);
  const double error = std::abs(state_.theta);
  t.reward = -error * kInvTwoPi + (error < PM::kTargetBand ? 1.0 : 0.0);
  on_target_ = error < PM::kTargetBand ? on_target_ + 1 : 0;
  // One test for all four: a sum with a non-finite term is not finite.
  t.physics_error = !std::isfinite(state_.theta + state_.omega + state_.phi + state_.phi_dot);
  observe(obs);
  return t;
}

void Pivoting::step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) {
  integrate(PM::kMaxAccel * action[0]);
  command_fingers(PM::kMinDistance + (action[1] + 1) * 0.5 * (PM::kRestDistance - PM::kMinDistance));
}

std::optional<bool> Pivoting::success() const { return on_target_ >= kHoldSteps; }

void Pivoting::observe(Eigen::Ref<Eigen::VectorXd> obs) {
  if (until_measured_ == 0) {
    measured_theta_ = state_.theta;
    until_measured_ = PM::kObserveEvery;
  }
  --until_measured_;
  obs << measured_theta_ + rng().uniform(-kNoise, kNoise), 0.0, state_.phi, state_.phi_dot, kObservedDistance;
}

Scene Pivoting::scene() const {
  // Seen from above: the arm turns about the origin by φ, pointing up at φ = 0; the pole turns about the finger
  // contact at the arm's end by φ + θ, so θ = 0 is the pole in line with the arm.
  Scene sc;
  sc.camera = {-0.55, 0.55, -0.2, 0.6};
  const auto along = [](double angle, double len) { return Point{-std::sin(angle) * len, std::cos(angle) * len}; };
  const double arm_angle = state_.phi, pole_angle = state_.phi + state_.theta;
  const Point tip = along(arm_angle, PM::kArmLength);
  // The gripper's range as two faint rays, and the target line.
  for (double edge : {-PM::kGripperRange, PM::kGripperRange}) {
    const Point p = along(edge, PM::kArmLength);
    sc.shapes.push_back(Line{{{0, 0}, p}, {0.85, 0.85, 0.85, 1}, 0.004});
  }
  sc.shapes.push_back(Line{{{0, 0}, tip}, {0.35, 0.35, 0.4, 1}, 0.03});
  // The fingers: two pads either side of the contact, apart by the current distance (drawn ×5 to be visible).
  const double nx = std::cos(arm_angle), ny = std::sin(arm_angle);
  const double gap = 2.5 * state_.distance;
  const double squeeze =
      std::clamp((PM::kRestDistance - state_.distance) / (PM::kRestDistance - PM::kMinDistance), 0.0, 1.0);
  const Colour finger{0.3 + 0.6 * squeeze, 0.3, 0.3, 1};
  for (double side : {-1.0, 1.0}) {
    const Point c{tip.x + side * nx * gap, tip.y + side * ny * gap};
    const Point d = along(arm_angle, 0.03);
    sc.shapes.push_back(Line{{{c.x - d.x, c.y - d.y}, {c.x + d.x, c.y + d.y}}, finger, 0.012});
  }
  // The pole: from a short stub behind the contact to twice the centre's distance ahead of it.
  const Point back = along(pole_angle, -0.04), front = along(pole_angle, 2 * PM::kPivotToCom);
  const bool on_target = std::abs(state_.theta) < PM::kTargetBand;
  const Colour pole = on_target ? Colour{0.2, 0.65, 0.3, 1} : Colour{0.85, 0.55, 0.15, 1};
  sc.shapes.push_back(Line{{{tip.x + back.x, tip.y + back.y}, {tip.x + front.x, tip.y + front.y}}, pole, 0.014});
  sc.shapes.push_back(Circle{tip, 0.008, {0.1, 0.1, 0.1, 1}});
  sc.shapes.push_back(Circle{{0, 0}, 0.02, {0.1, 0.1, 0.1, 1}});
  return sc;
}

}  // namespace koop::envs
