// PPO end to end on small problems: the Koopman terms take part in the objective, training improves Pendulum by a
// fixed margin, results are deterministic, and a non-finite loss never reaches the parameters.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/rl/evaluate.hpp"
#include "koop/rl/ppo.hpp"
#include "koop/tape/op_builder.hpp"

using namespace koop;
using namespace koop::rl;

namespace {

PpoConfig small_config() {
  PpoConfig c;
  c.num_envs = 4;
  c.num_steps = 256;
  c.total_steps = 20 * 4 * 256;
  c.learning_rate = 1e-3;
  c.gamma = 0.9;
  c.num_minibatches = 16;
  c.update_epochs = 4;
  return c;
}

struct Setup {
  explicit Setup(PolicyKind kind, const PpoConfig& c = small_config(), std::uint64_t seed = 1)
      : env({"Pendulum", {}, c.num_envs, 1}), rng(seed), policy(def(kind), rng), ppo(env, policy, c, seed) {}
  static ActorCriticDef def(PolicyKind kind) {
    ActorCriticDef d;
    d.kind = kind;
    d.obs_dim = 3;
    d.act_dim = 1;
    d.koopman.phi_hidden = {16, 16};
    d.koopman.decoder_hidden = {16, 16};
    return d;
  }
  envs::VecEnv env;
  Rng rng;
  ActorCritic<float> policy;
  Ppo ppo;
};

double deterministic_return(Setup& s) {
  std::unique_ptr<envs::Env> env = envs::make_env("Pendulum");
  return evaluate(*env, s.policy, s.ppo.obs_normalizer(), 10, true, 99).mean_return;
}

}  // namespace

TEST_CASE("the Koopman auxiliary losses are part of the PPO objective") {
  PpoConfig with = small_config(), without = small_config();
  with.matrix_norm_coef = 0.01;  // the paper's weight (koop's default is 0)
  without.fit_coef = 0;
  without.recons_coef = 0;
  without.matrix_norm_coef = 0;
  Setup a(PolicyKind::Koopman, with), b(PolicyKind::Koopman, without);
  koopman::KoopmanLqr<float>& ka = *a.policy.koopman();
  koopman::KoopmanLqr<float>& kb = *b.policy.koopman();
  REQUIRE(ka.a.value == kb.a.value);
  const Matrix<float> decoder_before = kb.decoder.layers[0].weight.value;
  REQUIRE(ka.decoder.layers[0].weight.value == decoder_before);
  IterationStats sa = a.ppo.iterate(), sb = b.ppo.iterate();
  CHECK(sa.fit_loss > 0);
  CHECK(sa.recons_loss > 0);
  CHECK(sa.matrix_norm_loss > 0);
  CHECK(sb.fit_loss == 0);
  // Only the reconstruction loss reaches the decoder; only the objective with it moves the decoder.
  CHECK_FALSE(ka.decoder.layers[0].weight.value == kb.decoder.layers[0].weight.value);
  CHECK(kb.decoder.layers[0].weight.value == decoder_before);
  CHECK_FALSE(ka.a.value == kb.a.value);
}


TEST_CASE("the official code's fit pairs: each shuffled row with the next row's observation, the last left out") {
  Eigen::MatrixXf obs(4, 2), next = Eigen::MatrixXf::Constant(4, 2, -1), mask = Eigen::MatrixXf::Zero(4, 1);
  obs << 1, 2, 3, 4, 5, 6, 7, 8;
  use_shuffled_fit_pairs(obs, next, mask);
  CHECK(next.topRows(3) == obs.bottomRows(3));
  CHECK(mask(0, 0) == 1);
  CHECK(mask(2, 0) == 1);
  CHECK(mask(3, 0) == 0);
  // In a run: off by default; on, the same rollout gives the same policy loss before the first update but a fit
  // loss on other pairs (a random observation is a worse successor than the real one).
  PpoConfig official = small_config();
  official.fit_shuffled_pairs = true;
  official.update_epochs = 1;
  official.num_minibatches = 1;
  PpoConfig real = official;
  real.fit_shuffled_pairs = false;
  CHECK_FALSE(PpoConfig{}.fit_shuffled_pairs);
  Setup a(PolicyKind::Koopman, official), b(PolicyKind::Koopman, real);
  const IterationStats sa = a.ppo.iterate(), sb = b.ppo.iterate();
  CHECK(sa.episode_returns == sb.episode_returns);  // the same rollout: the switch acts in the update only
  CHECK(sa.fit_loss > sb.fit_loss);
  CHECK(std::isfinite(sa.fit_loss));
}

TEST_CASE("a short deterministic Pendulum run improves its return by at least 300, for mlp and koopman") {
  PpoConfig c;  // the rl-zoo Pendulum settings (lr 1e-3, gamma 0.9) with 64-unit networks, 24 iterations (98k steps)
  c.num_envs = 4;
  c.num_steps = 1024;
  c.total_steps = 24 * 4 * 1024;
  c.learning_rate = 1e-3;
  c.gamma = 0.9;
  c.num_minibatches = 64;
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman}) {
    CAPTURE(policy_kind_name(kind));
    Setup s(kind, c);
    const double before = deterministic_return(s);
    for (int i = 0; i < s.ppo.num_iterations(); ++i) s.ppo.iterate();
    const double after = deterministic_return(s);
    INFO("before " << before << ", after " << after);
    CHECK(after - before >= 300);
  }
}

TEST_CASE("the same seed gives the same run") {
  Setup a(PolicyKind::Koopman), b(PolicyKind::Koopman);
  for (int i = 0; i < 2; ++i) {
    IterationStats sa = a.ppo.iterate(), sb = b.ppo.iterate();
    CHECK(sa.policy_loss == sb.policy_loss);
    CHECK(sa.value_loss == sb.value_loss);
    CHECK(sa.episode_returns == sb.episode_returns);
  }
  CHECK(a.policy.params()[0]->value == b.policy.params()[0]->value);
}

TEST_CASE("a non-finite loss skips the update and leaves the parameters intact") {
  Setup s(PolicyKind::Mlp);
  s.ppo.iterate();
  // Poison the critic's output layer: every value, loss and gradient becomes NaN.
  ParamGroups<float> g = s.policy.groups();
  Param<float>* critic_bias = nullptr;
  for (Param<float>* p : g.networks)
    if (p->name == "critic.2.bias") critic_bias = p;
  REQUIRE(critic_bias);
  critic_bias->value(0, 0) = std::numeric_limits<float>::quiet_NaN();
  std::vector<Matrix<float>> before;
  for (Param<float>* p : s.policy.params()) before.push_back(p->value);
  IterationStats st = s.ppo.iterate();
  CHECK(st.skipped_updates > 0);
  std::size_t i = 0;
  for (Param<float>* p : s.policy.params()) {
    if (p != critic_bias) CHECK(p->value == before[i]);
    ++i;
  }
}

TEST_CASE("a non-finite value a guard zeroed during the backward pass skips the step, with finite gradients") {
  // A guarded node (a solve, the Riccati recursion) that meets a non-finite adjoint zeroes it and counts the event,
  // so the gradients left are finite but partial: PPO must skip the step all the same.
  Setup s(PolicyKind::Koopman);
  s.ppo.iterate();
  int calls = 0;
  bool gradients_finite = true;
  s.ppo.set_gradient_hook([&](Tape<float>& t) {
    ++calls;
    for (Param<float>* p : s.policy.params()) gradients_finite = gradients_finite && p->grad.allFinite();
    OpBuilder<float> op(t);
    ++op.guard_stats().non_finite;  // what the guarded node does when it zeroes the adjoint
  });
  std::vector<Matrix<float>> before;
  for (Param<float>* p : s.policy.params()) before.push_back(p->value);
  IterationStats st = s.ppo.iterate();
  CHECK(calls > 0);
  CHECK(gradients_finite);
  CHECK(st.skipped_updates == calls);
  CHECK(st.updates == 0);
  CHECK(st.non_finite_events == static_cast<std::uint64_t>(calls));
  std::size_t i = 0;
  for (Param<float>* p : s.policy.params()) CHECK(p->value == before[i++]);
  // Without the event the same hook point lets every step through.
  s.ppo.set_gradient_hook([](Tape<float>&) {});
  IterationStats ok = s.ppo.iterate();
  CHECK(ok.skipped_updates == 0);
  CHECK(ok.updates > 0);
}

TEST_CASE("a NaN written into A reaches the rollout at once, and iterate() refuses it before any update") {
  // The cached gains of act() follow the parameters' values (no touch() needed), so the rollout's actions are
  // NaN as soon as A is: the VecEnv refuses them with a clear error, and nothing is updated.
  Setup s(PolicyKind::Koopman);
  s.ppo.iterate();
  s.policy.koopman()->a.value(0, 0) = std::numeric_limits<float>::quiet_NaN();
  std::vector<Matrix<float>> before;
  for (Param<float>* p : s.policy.params()) before.push_back(p->value);
  CHECK_THROWS_WITH_AS(s.ppo.iterate(), doctest::Contains("is not finite"), envs::EnvError);
  std::size_t i = 0;
  for (Param<float>* p : s.policy.params()) CHECK((p->value.array() == before[i++].array() || p->value.array().isNaN()).all());
}
