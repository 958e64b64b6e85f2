// Block2D: the model as specified (masses, joint ranges, friction), the reward's worked values, a PD controller that
// inserts the block, walls that hold under full block_force, the start distribution, determinism and clean resets.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/envs/block2d.hpp"
#include "koop/envs/rng.hpp"
#include "approx.hpp"

using namespace koop::envs;

namespace {

using BlockState = Block2D::State;
using BM = Block2DModel;

Eigen::VectorXd block_force(double a, double b) { return Eigen::VectorXd{{a, b}}; }

/// The scripted controller of the spec's probe: line the block up with the slot short of the walls, then push it
/// in along +x, aiming 2 mm past the slot's end so that it presses there (PD on the position error, in action
/// units). Once the block is in the slot's mouth it keeps pushing in.
Eigen::VectorXd block_insert_controller(const BlockState& s) {
  const double kp = 4, kd = 2;
  const bool aligned = std::abs(s.y - BM::kGoalY) < 2e-4 || s.x > 0.29;
  const double ax = kp * ((aligned ? BM::kGoalX + 2e-3 : 0.25) - s.x) - kd * s.x_dot;
  const double ay = 8 * kp * (BM::kGoalY - s.y) - 2 * kd * s.y_dot;
  return block_force(std::clamp(ax, -1.0, 1.0), std::clamp(ay, -1.0, 1.0));
}

/// How deep the block overlaps a wall (m): 0 when it touches none.
double block_wall_overlap(const BlockState& s) {
  struct Box {
    double x, y, hx, hy;
  };
  double worst = 0;
  for (const Box w : {Box{0.4, 0.05, 0.05, 0.1}, Box{0.4, -0.25, 0.05, 0.1}, Box{0.5, -0.1, 0.05, 0.25}}) {
    const double ox = BM::kHalfX + w.hx - std::abs(s.x - w.x), oy = BM::kHalfY + w.hy - std::abs(s.y - w.y);
    worst = std::max(worst, std::min(ox, oy));
  }
  return worst;
}

/// Pushes with `action` from `start` for `steps` steps; returns where the block ends and by how much, at worst, it
/// overlapped a wall after a step beyond that step's own travel. Bullet's box-box contacts appear once the boxes
/// overlap, so a block arriving at speed sinks in for one step (by at most what it moved), then is pushed out; an
/// overlap past that would mean the wall let it through.
std::pair<BlockState, double> push_block_from(const BlockState& start, const Eigen::VectorXd& action, int steps) {
  Block2D env;
  env.reset(0);
  env.set_state(start);
  double excess = 0;
  for (int k = 0; k < steps && !env.needs_reset(); ++k) {
    const BlockState before = env.state();
    env.step(action);
    const BlockState after = env.state();
    excess = std::max(excess, block_wall_overlap(after) - std::hypot(after.x - before.x, after.y - before.y));
  }
  return {env.state(), excess};
}

}  // namespace

TEST_CASE("Block2D: masses, joint ranges and friction as the importer makes them") {
  Block2D env;
  CHECK(env.mass_y() == doctest::Approx(0.995).epsilon(1e-12));           // 1000 × 0.1 × 0.0995 × 0.1
  CHECK(env.mass_x() == doctest::Approx(0.995 + 8e-6).epsilon(1e-12));    // plus the x slide's 2 mm box
  const auto r = env.joint_ranges();
  CHECK(r[0] == 0.0);
  CHECK(r[1] == 1.0);
  CHECK(r[2] == -1.0);
  CHECK(r[3] == 0.5);
  // Bullet's combined friction of a real contact: the block pressed against fl1's face.
  CHECK(std::isnan(env.contact_friction()));
  env.reset(0);
  env.set_state({0.29, 0.05, 0.5, 0});
  for (int k = 0; k < 5; ++k) env.step(block_force(1, 0));
  CHECK(env.contact_friction() == doctest::Approx(0.05));
  CHECK(env.spec().obs_dim == 4);
  CHECK(env.spec().act_dim == 2);
  CHECK(env.spec().max_episode_steps == 200);
  CHECK(env.spec().dt == 0.0165);
}

TEST_CASE("Block2D: the reward at the start is the spec's -0.198, a do-nothing episode returns -41.3") {
  CHECK(Block2D::reward(0.1 - 0.4, 0.2 + 0.1, 0, 0, 0, 0, false) == doctest::Approx(-0.19776).epsilon(1e-4));
  CHECK(Block2D::reward(0.1, 0, 0, 0, 0, 0, false) == doctest::Approx(-0.138).epsilon(2e-3));   // 10 cm
  CHECK(Block2D::reward(0.01, 0, 0, 0, 0, 0, false) == doctest::Approx(-0.048).epsilon(1e-2));  // 1 cm
  CHECK(Block2D::reward(0, 0, 0, 0, 0, 0, false) == 0.0);
  CHECK(Block2D::reward(0, 0, 1, 0, 0, 0, false) == doctest::Approx(-0.001));                   // 0.01 · 0.1 · 1²
  CHECK(Block2D::reward(0, 0, 0, 0, 10, 0, false) == doctest::Approx(-0.001));                  // 0.01 · 1e-3 · 10²
  CHECK(Block2D::reward(0.3, 0.3, 0, 0, 0, 0, true) == doctest::Approx(10 * -0.19776).epsilon(1e-4));

  Block2D env;
  env.reset(0);
  env.set_state({BM::kStartX, BM::kStartY, 0, 0});  // the start with u = 0
  double total = 0;
  int steps = 0;
  StepResult r;
  do {
    r = env.step(block_force(0, 0));
    total += r.reward;
    ++steps;
  } while (!r.done());
  CHECK(steps == 200);
  CHECK(r.terminated);  // the task's own end, with its terminal cost
  CHECK(r.truncated);
  CHECK(total == doctest::Approx(-41.33).epsilon(1e-3));
  CHECK(env.state().x == BM::kStartX);  // nothing moves it: no gravity, no contact
}

TEST_CASE("Block2D: a PD controller inserts the block within the episode") {
  for (std::uint64_t seed : {0u, 1u, 2u, 3u}) {
    CAPTURE(seed);
    Block2D env;
    env.reset(seed);
    double total = 0;
    int inserted_at = -1;
    StepResult r;
    do {
      r = env.step(block_insert_controller(env.state()));
      total += r.reward;
      if (inserted_at < 0 && env.success().value()) inserted_at = env.elapsed_steps();
    } while (!r.done());
    CHECK(inserted_at > 0);
    CHECK(inserted_at < 200);
    CHECK(env.success().value());
    const BlockState s = env.state();
    CHECK(std::abs(s.x - BM::kGoalX) < 1e-3);
    CHECK(std::abs(s.y - BM::kGoalY) < 1e-3);
    CHECK(total > -20);  // the spec's probe returns -13.7; doing nothing returns about -41
  }
}

TEST_CASE("Block2D: the walls hold under full block_force") {
  struct Push {
    BlockState start;
    double ax, ay;
  };
  const Push pushes[] = {
      {{0.25, 0.05, 0, 0}, 1, 0},                // into fl1's face from the open side
      {{0.25, -0.25, 0, 0}, 1, 0},               // into fl2's face
      {{0.2, 0.25, 0, 0}, 1, -1},                // diagonally onto fl1, sliding down its face to the mouth
      {{0.2, -0.4, 0, 0}, 1, 1},                 // diagonally onto fl2 from below
      {{BM::kGoalX, BM::kGoalY, 0, 0}, 1, 0},      // inside the slot: into its end (fl3)...
      {{BM::kGoalX, BM::kGoalY, 0, 0}, 0, 1},      // ...and into either side, with 0.25 mm of play
      {{BM::kGoalX, BM::kGoalY, 0, 0}, 0, -1},
      {{BM::kGoalX, BM::kGoalY, 0, 0}, 1, 1},
      {{0.25, 0.05, 1.5, 0}, 1, 0},              // arriving fast
  };
  for (const Push& p : pushes) {
    CAPTURE(p.start.x);
    CAPTURE(p.start.y);
    CAPTURE(p.ax);
    CAPTURE(p.ay);
    const auto [end, excess] = push_block_from(p.start, block_force(p.ax, p.ay), 200);
    CHECK(excess < 1e-4);
    CHECK(block_wall_overlap(end) < 1e-4);  // at rest against a wall, the contact has resolved the overlap
  }
  CHECK(push_block_from({0.25, 0.05, 0, 0}, block_force(1, 0), 200).first.x == doctest::Approx(0.30).epsilon(1e-3));
  CHECK(std::abs(push_block_from({BM::kGoalX, BM::kGoalY, 0, 0}, block_force(0, 1), 200).first.y - BM::kGoalY) < 3e-4);
  // The joint limits: the x slide stops at 0 and the y slide at 0.5.
  CHECK(push_block_from({0.1, 0.2, 0, 0}, block_force(-1, 0), 200).first.x > -1e-3);
  CHECK(push_block_from({0.1, 0.2, 0, 0}, block_force(0, 1), 200).first.y < 0.5 + 1e-3);
}

TEST_CASE("Block2D: the start lies on the official segment, at rest") {
  Block2D env;
  double lowest = 1, highest = -1;
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    const Eigen::VectorXd obs = env.reset(seed);
    const BlockState s = env.state();
    const double u = (s.x - BM::kStartX) / BM::kStartShiftX;
    CHECK((s.y - BM::kStartY) / BM::kStartShiftY == doctest::Approx(u));
    CHECK(std::abs(u) <= 1);
    lowest = std::min(lowest, u);
    highest = std::max(highest, u);
    CHECK(obs[0] == doctest::Approx(s.x - 0.4));
    CHECK(obs[1] == doctest::Approx(s.y + 0.1));
    CHECK(obs[2] == 0.0);
    CHECK(obs[3] == 0.0);
  }
  CHECK(lowest < -0.9);
  CHECK(highest > 0.9);
}

TEST_CASE("Block2D: determined by its seed; a reset leaves nothing of the last episode") {
  const auto run = [](Block2D& env, std::uint64_t seed) {
    EnvRng actions(99);
    Eigen::VectorXd obs = env.reset(seed);
    Eigen::VectorXd trace(0);
    for (int k = 0; k < 150; ++k) {
      obs = env.step(block_force(actions.uniform(-1, 1), actions.uniform(-1, 1))).observation;
      trace.conservativeResize(trace.size() + 4);
      trace.tail(4) = obs;
    }
    return trace;
  };
  Block2D fresh, used;
  // Leave `used` mid-episode, pressed against a wall, before the same seeded episode.
  used.reset(5);
  used.set_state({0.3, 0.05, 0.5, 0});
  for (int k = 0; k < 30; ++k) used.step(block_force(1, 0));
  CHECK_MAT_NEAR(run(fresh, 11), run(used, 11), 0.0);
}
