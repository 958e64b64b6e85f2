// The block-diagonal dynamics keys: parsed, written back, and carried into the Koopman policy of an ActorCritic.

#include <doctest/doctest.h>

#include "koop/rl/actor_critic.hpp"
#include "koop/rl/config.hpp"

using namespace koop;
using namespace koop::rl;

TEST_CASE("koopman.dynamics, real_eigenvalues and max_eigen_magnitude reach the policy") {
  TrainConfig c;
  CHECK(c.policy.koopman.dynamics == koopman::Dynamics::Dense);
  apply_toml(c, "[koopman]\nlatent_dim = 7\ndynamics = \"block-diagonal\"\nreal_eigenvalues = 3\n", "test.toml");
  apply_override(c, "koopman.max_eigen_magnitude=0.9");
  CHECK(c.policy.koopman.dynamics == koopman::Dynamics::BlockDiagonal);
  CHECK(c.policy.koopman.real_eigenvalues == 3);
  CHECK(c.policy.koopman.max_eigen_magnitude == 0.9);
  TrainConfig back;
  apply_toml(back, to_toml(c), "resolved");
  CHECK(to_toml(back) == to_toml(c));
  CHECK_THROWS_WITH_AS(apply_override(c, "koopman.dynamics=diagonal"),
                       doctest::Contains("known: dense, block-diagonal"), Error);
  CHECK_THROWS_WITH_AS(apply_override(c, "koopman.max_eigen_magnitude=-1"), doctest::Contains("[0, 100]"), Error);

  ActorCriticDef d = c.policy;
  d.kind = PolicyKind::Koopman;
  d.obs_dim = 3;
  d.act_dim = 1;
  Rng rng(1);
  ActorCritic<float> policy(d, rng);
  koopman::KoopmanLqr<float>* k = policy.koopman();
  REQUIRE(k != nullptr);
  CHECK(k->def().dynamics == koopman::Dynamics::BlockDiagonal);
  CHECK(k->a_pairs() == 2);
  CHECK(k->diagnostics().spectral_radius_a < 0.9);
}
