// 10^5 random-action steps per env (actions beyond the bounds included, so clipping is exercised; the 3D walkers
// also take 5*10^4 saturating ones): no NaN, no physics error, no crash. The walkers run in a two-thread VecEnv,
// which also exercises the pool under load.

#include <doctest/doctest.h>

#include "koop/envs/vec_env.hpp"

using namespace koop::envs;

namespace {

void soak(const std::string& name, const EnvOptions& options, int num_envs, int steps_per_env) {
  CAPTURE(name);
  VecEnv v(VecEnvDef{name, options, num_envs, 2});
  REQUIRE(v.reset(99).allFinite());
  EnvRng rng(7);
  Eigen::MatrixXd a(num_envs, v.spec().act_dim);
  long physics_errors = 0, episodes = 0;
  bool finite = true;
  for (int s = 0; s < steps_per_env; ++s) {
    for (Eigen::Index j = 0; j < a.cols(); ++j)
      for (Eigen::Index i = 0; i < a.rows(); ++i) a(i, j) = rng.uniform(-1.5, 1.5) * v.spec().act_high[j];
    const VecStep& out = v.step(a);
    finite = finite && out.observations.allFinite() && out.rewards.allFinite();
    physics_errors += out.physics_error.count();
    episodes += static_cast<long>(out.finished.size());
  }
  CHECK(finite);
  CHECK(physics_errors == 0);
  CHECK(episodes > 0);
}

/// 10^5 steps over 4 envs: half uniform in ±1.5 of the bounds, half saturating at ±1 (a bang-bang policy, the
/// hardest on the joint limits and contacts).
void soak_3d(const std::string& name) {
  CAPTURE(name);
  VecEnv v(VecEnvDef{name, {}, 4, 2});
  REQUIRE(v.reset(99).allFinite());
  EnvRng rng(7);
  Eigen::MatrixXd a(4, v.spec().act_dim);
  long physics_errors = 0;
  bool finite = true;
  for (int s = 0; s < 25000; ++s) {
    const bool saturate = s >= 12500;
    for (Eigen::Index j = 0; j < a.cols(); ++j)
      for (Eigen::Index i = 0; i < a.rows(); ++i)
        a(i, j) = saturate ? (rng.uniform() < 0.5 ? -1.0 : 1.0) : rng.uniform(-1.5, 1.5);
    const VecStep& out = v.step(a);
    finite = finite && out.observations.allFinite() && out.rewards.allFinite();
    physics_errors += out.physics_error.count();
  }
  CHECK(finite);
  CHECK(physics_errors == 0);
}

}  // namespace

TEST_CASE("Pendulum: 1e5 random steps") { soak("Pendulum", {}, 4, 25000); }
TEST_CASE("InvertedPendulum: 1e5 random steps") { soak("InvertedPendulum", {}, 4, 25000); }
TEST_CASE("InvertedPendulumSwingup: 1e5 random steps") { soak("InvertedPendulumSwingup", {}, 4, 25000); }
TEST_CASE("BipedalWalker: 1e5 random steps") { soak("BipedalWalker", {}, 4, 25000); }
TEST_CASE("BipedalWalkerHardcore: 1e5 random steps") { soak("BipedalWalker", {{"hardcore", "true"}}, 4, 25000); }
TEST_CASE("HalfCheetah: random and saturating steps") { soak_3d("HalfCheetah"); }
TEST_CASE("Ant: random and saturating steps") { soak_3d("Ant"); }
TEST_CASE("Walker2D: random and saturating steps") { soak_3d("Walker2D"); }
TEST_CASE("Hopper: random and saturating steps") { soak_3d("Hopper"); }
TEST_CASE("Block2D: random and saturating steps") { soak_3d("Block2D"); }
TEST_CASE("Pivoting: 1e5 random steps") { soak("Pivoting", {}, 4, 25000); }
// Button's steps cost milliseconds: 2 envs, 150 steps each, random and saturating velocity commands.
TEST_CASE("Button: random and saturating steps") {
  VecEnv v(VecEnvDef{"Button", {}, 2, 2});
  REQUIRE(v.reset(99).allFinite());
  EnvRng rng(7);
  Eigen::MatrixXd a(2, 6);
  bool finite = true;
  long physics_errors = 0;
  for (int s = 0; s < 150; ++s) {
    for (Eigen::Index j = 0; j < a.cols(); ++j)
      for (Eigen::Index i = 0; i < a.rows(); ++i)
        a(i, j) = s >= 75 ? (rng.uniform() < 0.5 ? -1.0 : 1.0) : rng.uniform(-1.5, 1.5);
    const VecStep& out = v.step(a);
    finite = finite && out.observations.allFinite() && out.rewards.allFinite();
    physics_errors += out.physics_error.count();
  }
  CHECK(finite);
  CHECK(physics_errors == 0);
}
