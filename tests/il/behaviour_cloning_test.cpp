// Behaviour cloning: datasets of whole rollouts under evaluate's seeding, and the MSE to a simple expert falling
// for the mlp and Koopman kinds.

#include <doctest/doctest.h>

#include "koop/core/error.hpp"
#include "koop/envs/registry.hpp"
#include "koop/il/behaviour_cloning.hpp"

using namespace koop;
using namespace koop::il;

namespace {

// A smooth expert every kind can represent: a saturating feedback on the observation.
void expert(const Eigen::VectorXd& obs, Eigen::VectorXd& action) { action[0] = 2 * std::tanh(-obs[1] - 0.3 * obs[2]); }

rl::ActorCriticDef policy_def(rl::PolicyKind kind) {
  rl::ActorCriticDef d;
  d.kind = kind;
  d.obs_dim = 3;
  d.act_dim = 1;
  d.actor_hidden = {32, 32};
  d.actor_output_gain = 1;
  d.koopman.latent_dim = 4;
  d.koopman.horizon = 5;
  d.koopman.phi_hidden = {32, 32};
  d.koopman.decoder_hidden = {16};
  return d;
}

}  // namespace

TEST_CASE("collect_expert: rollouts of the given length, actions as applied, returns as evaluate_expert's") {
  auto env = envs::make_env("MpcPendulum");
  const ExpertDataset d = collect_expert(*env, expert, 3, 40, 7);
  CHECK(d.obs.rows() == 120);
  CHECK(d.obs.cols() == 3);
  CHECK(d.returns.size() == 3);
  CHECK(d.actions.cwiseAbs().maxCoeff() <= 2.0);
  CHECK(d.next_obs.row(0) == d.obs.row(1));  // consecutive steps of one rollout
  // Whole 100-step episodes from the same seeds give the same first 40 steps' return at most.
  const ExpertDataset whole = collect_expert(*env, expert, 3, 100, 7);
  const std::vector<double> r = evaluate_expert(*env, expert, 3, 7);
  CHECK(whole.obs.rows() == 300);
  for (int i = 0; i < 3; ++i) CHECK(whole.returns[static_cast<std::size_t>(i)] == doctest::Approx(r[static_cast<std::size_t>(i)]));
  CHECK_THROWS_AS(collect_expert(*env, expert, 0, 10, 1), Error);
}

TEST_CASE("clone: the MSE to the expert falls for the mlp and the Koopman policy") {
  auto env = envs::make_env("MpcPendulum");
  const ExpertDataset d = collect_expert(*env, expert, 10, 100, 3);
  const double spread = (d.actions.array() - d.actions.mean()).square().mean();
  for (rl::PolicyKind kind : {rl::PolicyKind::Mlp, rl::PolicyKind::Koopman}) {
    CAPTURE(rl::policy_kind_name(kind));
    Rng rng(1);
    rl::ActorCritic<float> policy(policy_def(kind), rng);
    CloneDef c;
    c.iterations = 600;
    c.batch_size = 128;
    c.log_every = 100;
    const CloneResult r = clone(policy, d, c);
    CHECK(r.log.size() == 6);
    CHECK(r.final_bc_loss < 0.1 * spread);
    CHECK(std::isfinite(r.log.back().loss));
  }
}

TEST_CASE("clone refuses a dataset of the wrong width") {
  Rng rng(1);
  rl::ActorCritic<float> policy(policy_def(rl::PolicyKind::Mlp), rng);
  ExpertDataset d;
  d.obs = Eigen::MatrixXd::Zero(4, 2);
  d.actions = Eigen::MatrixXd::Zero(4, 1);
  d.next_obs = Eigen::MatrixXd::Zero(4, 2);
  CHECK_THROWS_WITH_AS(clone(policy, d, {}), doctest::Contains("does not fit"), Error);
}
