// Button: the cloth regenerated from the spec (nodes, faces, edges, holes, named nodes), the world as built (node
// count, mass, the start's reward and anchors), the cloth under gravity, DEDO's early end, blow-ups flagged,
// determinism and clean resets. Each step costs milliseconds, so the episodes here are short.

#include <doctest/doctest.h>

#include <cmath>
#include <map>
#include <set>

#include "koop/envs/button.hpp"
#include "koop/envs/button_cloth.hpp"
#include "koop/envs/registry.hpp"
#include "koop/envs/rng.hpp"
#include "approx.hpp"

using namespace koop::envs;

namespace {

Eigen::VectorXd anchor_velocities(double x0, double y0, double z0, double x1, double y1, double z1) {
  return Eigen::VectorXd{{x0, y0, z0, x1, y1, z1}};
}

}  // namespace

TEST_CASE("Button cloth: 392 nodes, 686 triangles, 1079 edges (100 on the boundary), two 12-node hole loops") {
  const ButtonCloth c = button_cloth();
  CHECK(c.nodes.size() == 392);
  CHECK(c.triangles.size() == 686);
  std::map<std::pair<int, int>, int> edges;
  for (const auto& t : c.triangles)
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
  int boundary = 0;
  for (const auto& [e, faces] : edges) boundary += faces == 1;
  CHECK(edges.size() == 1079);
  CHECK(boundary == 100);
  // The named nodes where the spec puts them (world frame).
  CHECK_MAT_NEAR(c.nodes[c.anchors[0]], Eigen::Vector3d(0, 0.05 + 0.1501 * 19, 3.034), 1e-12);
  CHECK_MAT_NEAR(c.nodes[c.anchors[1]], Eigen::Vector3d(0, 0.05 + 0.1501 * 19, 0.966), 1e-12);
  CHECK(c.pinned.size() == 20);
  for (int n : c.pinned) CHECK(c.nodes[n].y() == doctest::Approx(0.05));
  CHECK(button_cloth_node(13, 3) == -1);  // inside hole A
  CHECK(button_cloth_node(16, 16) == -1);  // inside hole B
  CHECK(button_cloth_node(19, 19) == c.anchors[1]);
  // The loop centres at the start: the spec's c_A and c_B.
  for (int h = 0; h < 2; ++h) {
    std::set<int> unique(c.loops[h].begin(), c.loops[h].end());
    CHECK(unique.size() == 12);
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (int n : c.loops[h]) centre += c.nodes[n];
    centre /= 12;
    CHECK_MAT_NEAR(centre, h == 0 ? Eigen::Vector3d(0, 2.0765, 2.6531) : Eigen::Vector3d(0, 2.3767, 1.3468), 1e-3);
  }
}

TEST_CASE("Button: the world as built, and the start's reward -0.1530") {
  auto env = make_env("Button");
  auto& b = dynamic_cast<Button&>(*env);
  CHECK(b.spec().obs_dim == 12);
  CHECK(b.spec().act_dim == 6);
  CHECK(b.spec().max_episode_steps == 200);
  CHECK(b.spec().dt == doctest::Approx(0.016));
  const Eigen::VectorXd obs = b.reset(0);
  CHECK(b.node_count() == 392);
  CHECK(b.cloth_mass() == doctest::Approx(1.0));
  CHECK(b.state_reward() == doctest::Approx(-0.1530).epsilon(1e-3));
  CHECK_MAT_NEAR(obs.head(3), Eigen::Vector3d(0, 2.9019, 3.034), 1e-3);
  CHECK_MAT_NEAR(obs.segment(6, 3), Eigen::Vector3d(0, 2.9019, 0.966), 1e-3);
  CHECK(obs.segment(3, 3).norm() < 0.01);
  CHECK_FALSE(b.success().value());
}

TEST_CASE("Button: with the anchors idle the flap sags, its hinge stays, and the reward barely moves") {
  Button b;
  b.reset(0);
  const Eigen::Vector3d hinge = b.node_position(button_cloth().pinned[5]);
  double total = 0;
  for (int k = 0; k < 20; ++k) total += b.step(Eigen::VectorXd::Zero(6)).reward;
  CHECK(b.anchor_position(0).z() < 3.034 - 0.005);  // gravity: the anchors hang on the cloth
  CHECK(b.anchor_velocity(0).z() < 0);
  CHECK_MAT_NEAR(b.node_position(button_cloth().pinned[5]), hinge, 1e-9);
  CHECK(total / 20 == doctest::Approx(-0.153).epsilon(0.01));
}

TEST_CASE("Button: the anchors move at 10 m/s per unit action, through a force clipped at 10 N") {
  // Gain 50 on a 0.1 kg anchor over a 2 ms substep closes a small speed error in one substep: a 0.2 m/s command
  // moves the anchor 3.2 mm in a step. A 10 m/s command would move it 16 cm; the clipped force allows a few cm.
  Button slow, fast;
  slow.reset(0);
  fast.reset(0);
  const double x0 = slow.anchor_position(0).x();
  slow.step(anchor_velocities(0.02, 0, 0, 0, 0, 0));
  fast.step(anchor_velocities(1, 0, 0, 0, 0, 0));
  CHECK((slow.anchor_position(0).x() - x0) / 0.016 == doctest::Approx(0.2).epsilon(0.1));
  CHECK(fast.anchor_position(0).x() - x0 < 0.05);
  CHECK(fast.anchor_position(0).x() - x0 > 0.01);
  CHECK(slow.anchor_position(1).x() == doctest::Approx(x0).epsilon(1e-3));  // the other anchor holds still
}

TEST_CASE("Button: an anchor leaving the observation box ends the episode as DEDO does") {
  // An anchor flung out (an unstable contact can do it; here it is kicked to 40 m/s) leaves the box: the step's
  // reward counts for every step left, plus 400 times the reward after a second with the anchors unpowered. A twin
  // env, stepped alike, gives the step's own reward.
  Button b, twin;
  b.reset(0);
  twin.reset(0);
  b.step(Eigen::VectorXd::Zero(6));
  twin.step(Eigen::VectorXd::Zero(6));
  b.set_anchor_velocity(1, Eigen::Vector3d(0, 0, 40));
  twin.set_anchor_velocity(1, Eigen::Vector3d(0, 0, 40));
  twin.step_physics_only(Eigen::VectorXd::Zero(6));
  const double step_reward = twin.state_reward();
  const StepResult r = b.step(Eigen::VectorXd::Zero(6));
  CHECK(r.terminated);
  CHECK_FALSE(r.truncated);
  CHECK_FALSE(r.physics_error);
  CHECK(r.observation[11] == 1.0);  // anchor 1's scaled vertical speed, clipped to the box
  CHECK(r.reward == doctest::Approx(199 * step_reward + 400 * b.state_reward()));  // t = 1: 200 − 1 steps left
  CHECK(b.needs_reset());
}

TEST_CASE("Button: DEDO's end at the last step, as an option") {
  auto plain = make_env("Button", {{"max_episode_steps", "3"}});
  auto dedo = make_env("Button", {{"max_episode_steps", "3"}, {"release_at_end", "true"}});
  plain->reset(0);
  dedo->reset(0);
  StepResult a, d;
  for (int k = 0; k < 3; ++k) {
    a = plain->step(Eigen::VectorXd::Zero(6));
    d = dedo->step(Eigen::VectorXd::Zero(6));
  }
  CHECK(a.truncated);
  CHECK_FALSE(a.terminated);
  CHECK(d.terminated);
  // The two envs were alike until the last step's release: its reward is the plain one plus 400 × the settled one.
  CHECK(d.reward == doctest::Approx(a.reward + 400 * dynamic_cast<Button&>(*dedo).state_reward()));
}

TEST_CASE("Button: a blown-up cloth node ends the episode flagged, with a finite observation") {
  for (double speed : {koop::test::kNaN, 1e6}) {
    CAPTURE(speed);
    Button b;
    b.reset(0);
    b.step(Eigen::VectorXd::Zero(6));
    b.set_node_velocity(100, Eigen::Vector3d(speed, 0, 0));
    const StepResult r = b.step(Eigen::VectorXd::Zero(6));
    CHECK(r.physics_error);
    CHECK(r.terminated);
    CHECK(r.observation.allFinite());
    CHECK(r.reward == -800.0);  // DEDO's reward for a lost cloth: a blow-up is never better than trying
  }
}

TEST_CASE("Button: the same actions give the same episode; a reset leaves nothing of the last one") {
  const auto run = [](Button& b) {
    EnvRng actions(4);
    b.reset(0);
    Eigen::VectorXd trace(0);
    for (int k = 0; k < 15; ++k) {
      Eigen::VectorXd a(6);
      for (int j = 0; j < 6; ++j) a[j] = actions.uniform(-0.5, 0.5);
      const Eigen::VectorXd obs = b.step(a).observation;
      trace.conservativeResize(trace.size() + 12);
      trace.tail(12) = obs;
    }
    return trace;
  };
  Button fresh, used;
  used.reset(3);
  for (int k = 0; k < 10; ++k) used.step(anchor_velocities(1, -1, 0, 1, -1, 0));
  CHECK_MAT_NEAR(run(fresh), run(used), 0.0);
}

// Bullet shuffles the order of a cloth's self-collision impulses with a generator shared by the whole process; the
// world Button steps keeps its own, so an episode through self-contact is the same whatever ran before it.
TEST_CASE("Button: an episode through self-contact is the same whatever ran before it") {
  const auto run = [](Button& b) {
    b.reset(0);
    Eigen::VectorXd trace(0);
    int contact_steps = 0;
    for (int k = 0; k < 40; ++k) {
      // Both anchors out from the torso and down: the flap folds onto itself from step 21.
      const Eigen::VectorXd obs = b.step(anchor_velocities(0.05 * std::sin(k), 0.3, -0.6, 0, 0.3, -0.6)).observation;
      contact_steps += b.self_contacts() > 0;
      trace.conservativeResize(trace.size() + 12);
      trace.tail(12) = obs;
    }
    CHECK(contact_steps > 10);
    return trace;
  };
  Button first;
  const Eigen::VectorXd once = run(first);
  CHECK_MAT_NEAR(run(first), once, 0.0);
  Button other;
  run(other);
  Button third;
  CHECK_MAT_NEAR(run(third), once, 0.0);
}
