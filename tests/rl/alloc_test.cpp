// SAC's gradient steps allocate nothing once warm: the tapes' arenas, the replay batch and every buffer of the
// update are made on the first steps and reused.

#include <doctest/doctest.h>

#include "alloc_counter.hpp"
#include "rl/run.hpp"
#include "rl/sac.hpp"

using namespace koop;
using namespace koop::rl;

TEST_CASE("a SAC update allocates nothing once warm") {
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman, PolicyKind::KoopmanResidual}) {
    CAPTURE(policy_kind_name(kind));
    TrainConfig c;
    c.env = "Pendulum";
    c.algo = "sac";
    c.policy.kind = kind;
    c.sac.actor_hidden = c.sac.critic_hidden = {32, 32};
    c.sac.batch_size = 64;
    c.sac.buffer_size = 1000;
    c.sac.learning_starts = 1'000'000;  // iterate() only collects
    c.sac.steps_per_iteration = 200;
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
    CHECK(test::heap_allocations() - before == 0);
  }
}
