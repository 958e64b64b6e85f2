// SAC's gradient steps allocate nothing once warm: the tapes' arenas, the replay batch and every buffer of the
// update are made on the first steps and reused.

#include <doctest/doctest.h>

#include "alloc_counter.hpp"
#include "koop/rl/run.hpp"
#include "koop/rl/sac.hpp"

using namespace koop;
using namespace koop::rl;

namespace {
/// Heap allocations of 20 SAC updates after 3 warm-up ones, on Pendulum with the given networks and batch.
std::size_t sac_update_allocations(PolicyKind kind, Index hidden, int batch_size) {
  TrainConfig c;
  c.env = "Pendulum";
  c.algo = "sac";
  c.policy.kind = kind;
  c.sac.actor_hidden = c.sac.critic_hidden = {hidden, hidden};
  c.sac.batch_size = batch_size;
  c.sac.buffer_size = 1000;
  c.sac.learning_starts = 1'000'000;  // iterate() only collects
  c.sac.steps_per_iteration = 300;
  std::unique_ptr<Run> run = make_run(c);
  auto& sac = dynamic_cast<Sac&>(*run->learner);
  sac.iterate();
  Rng rng(3);
  ReplayBatch batch;
  IterationStats s;
  for (int i = 0; i < 3; ++i) {  // warm-up: arenas, workspaces, optimiser moments
    sac.replay().sample(rng, c.sac.batch_size, batch);
    REQUIRE(sac.update(batch, s));
  }
  const std::size_t before = test::heap_allocations();
  for (int i = 0; i < 20; ++i) {
    sac.replay().sample(rng, c.sac.batch_size, batch);
    REQUIRE(sac.update(batch, s));
  }
  return test::heap_allocations() - before;
}
}  // namespace

TEST_CASE("a SAC update allocates nothing once warm") {
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman, PolicyKind::KoopmanResidual}) {
    CAPTURE(policy_kind_name(kind));
    CHECK(sac_update_allocations(kind, 32, 64) == 0);
  }
}

TEST_CASE("a SAC update allocates nothing at the locomotion sizes either") {
  // A batch of 256 through [256, 256] networks: Eigen's products need packing blocks past its default stack limit.
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman}) {
    CAPTURE(policy_kind_name(kind));
    CHECK(sac_update_allocations(kind, 256, 256) == 0);
  }
}
