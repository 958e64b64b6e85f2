// SAC: the squashed log-density, the replay ring, the target and entropy-coefficient updates, the Koopman terms in
// the actor's gradient, exact resume, the same numbers on one and two threads, and learning on Pendulum.

#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>
#include <sstream>

#include "koop/rl/run.hpp"
#include "koop/rl/sac.hpp"
#include "koop/rl/sac_loss.hpp"
#include "koop/rl/trainer.hpp"
#include "run_files.hpp"

using namespace koop;
using namespace koop::rl;
namespace fs = std::filesystem;
using test::TempDir;

namespace {

/// log N(u; mean, std) - log(1 - tanh(u)^2) written directly (double), for one dimension.
double direct_log_prob(double u, double mean, double log_std) {
  const double z = (u - mean) / std::exp(log_std);
  const double t = std::tanh(u);
  return -0.5 * z * z - log_std - 0.5 * std::log(2 * std::numbers::pi) - std::log(1 - t * t);
}

/// A small SAC run on Pendulum: few steps, small networks, an early first update.
TrainConfig small_sac(PolicyKind kind) {
  TrainConfig c;
  apply_toml(c, builtin_config("Pendulum"), "Pendulum");
  c.algo = "sac";
  c.policy.kind = kind;
  c.sac.actor_hidden = {32, 32};
  c.sac.critic_hidden = {32, 32};
  c.policy.koopman.phi_hidden = {16};
  c.policy.koopman.decoder_hidden = {16};
  c.sac.batch_size = 32;
  c.sac.buffer_size = 600;  // smaller than the run: the ring wraps, and a resume restores a full, wrapped ring
  c.sac.learning_starts = 100;
  c.sac.steps_per_iteration = 100;
  c.sac.total_steps = 800;
  c.checkpoint_every = 2;
  c.eval_episodes = 1;
  return c;
}

}  // namespace

TEST_CASE("the squashed log-probability is the density of tanh(u), u Gaussian") {
  Tape<double> t;
  const double mean = 0.3, log_std = -0.4;
  Matrix<double> u(5, 1);
  u << -2.0, -0.5, 0.0, 0.7, 15.0;  // 15: 1 - tanh^2 underflows in double; the stable form stays exact
  Var<double> lp = squashed_log_prob(t.constant(u), t.filled(5, 1, mean), t.filled(1, 1, log_std));
  for (Index i = 0; i < 4; ++i) CHECK(lp.value()(i, 0) == doctest::Approx(direct_log_prob(u(i, 0), mean, log_std)).epsilon(1e-12));
  const double at15 = -0.5 * std::pow((15.0 - mean) / std::exp(log_std), 2) - log_std - 0.5 * std::log(2 * std::numbers::pi) -
                      2 * (std::numbers::ln2 - 15.0 - std::log1p(std::exp(-30.0)));
  CHECK(lp.value()(4, 0) == doctest::Approx(at15).epsilon(1e-12));

  // As a density over a in (-1, 1) it integrates to 1, and it matches the frequency of samples tanh(u) in a bin.
  const int n = 20000;
  double integral = 0, bin = 0;
  for (int k = 0; k < n; ++k) {
    const double a = -1 + (k + 0.5) * 2.0 / n, width = 2.0 / n;
    const double density = std::exp(direct_log_prob(std::atanh(a), mean, log_std));  // p(a) = N(atanh a) / (1 - a^2)
    integral += density * width;
    if (a > 0.2 && a < 0.5) bin += density * width;
  }
  CHECK(integral == doctest::Approx(1.0).epsilon(1e-3));
  Rng rng(7);
  int inside = 0;
  const int samples = 200000;
  for (int k = 0; k < samples; ++k) {
    const double a = std::tanh(mean + std::exp(log_std) * rng.normal());
    inside += a > 0.2 && a < 0.5;
  }
  CHECK(static_cast<double>(inside) / samples == doctest::Approx(bin).epsilon(0.02));
}

TEST_CASE("the replay buffer samples uniformly from its filled part and wraps around") {
  ReplayBuffer buffer(10, 2, 1);
  const Eigen::RowVectorXf obs = Eigen::RowVectorXf::Zero(2), act = Eigen::RowVectorXf::Zero(1);
  for (int i = 0; i < 7; ++i) buffer.add(obs, act, static_cast<float>(i), obs, i % 2 == 0);
  CHECK(buffer.size() == 7);
  Rng rng(3);
  ReplayBatch b;
  std::vector<int> counts(10, 0);
  for (int round = 0; round < 700; ++round) {
    buffer.sample(rng, 10, b);
    for (Index i = 0; i < 10; ++i) {
      const int r = static_cast<int>(b.rewards(i, 0));
      ++counts[static_cast<std::size_t>(r)];
      CHECK(b.terminals(i, 0) == (r % 2 == 0 ? 1.0f : 0.0f));
    }
  }
  for (int r = 0; r < 7; ++r) CHECK(counts[static_cast<std::size_t>(r)] == doctest::Approx(1000).epsilon(0.12));
  for (int r = 7; r < 10; ++r) CHECK(counts[static_cast<std::size_t>(r)] == 0);

  for (int i = 7; i < 12; ++i) buffer.add(obs, act, static_cast<float>(i), obs, false);
  CHECK(buffer.size() == 10);
  CHECK(buffer.head() == 2);
  std::set<int> seen;
  for (int round = 0; round < 200; ++round) {
    buffer.sample(rng, 10, b);
    for (Index i = 0; i < 10; ++i) seen.insert(static_cast<int>(b.rewards(i, 0)));
  }
  CHECK(seen == std::set<int>{2, 3, 4, 5, 6, 7, 8, 9, 10, 11});  // 0 and 1 were overwritten

  nn::Archive a;
  buffer.save(a, "r/", true);
  ReplayBuffer copy(10, 2, 1);
  copy.load(a, "r/");
  CHECK(copy.size() == 10);
  CHECK(copy.head() == 2);
  ReplayBuffer wrong(11, 2, 1);
  CHECK_THROWS_AS(wrong.load(a, "r/"), Error);
}

TEST_CASE("one update: Polyak targets, the entropy coefficient toward its target, Koopman terms in the actor") {
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman}) {
    CAPTURE(policy_kind_name(kind));
    TrainConfig c = small_sac(kind);
    std::unique_ptr<Run> run = make_run(c);
    auto& sac = dynamic_cast<Sac&>(*run->learner);
    sac.iterate();  // 100 random steps: the buffer has a batch
    sac.iterate();  // and a first round of updates
    std::vector<Matrix<float>> targets_before, params_before;
    for (const Param<float>* p : sac.target_params()) targets_before.push_back(p->value);
    ReplayBatch b;
    Rng rng(11);
    sac.replay().sample(rng, 32, b);
    const double alpha_before = sac.alpha();
    IterationStats s;
    REQUIRE(sac.update(b, s));
    const float tau = static_cast<float>(c.sac.tau);
    for (std::size_t i = 0; i < targets_before.size(); ++i) {
      const Matrix<float> expected = (1 - tau) * targets_before[i] + tau * sac.critic_params()[i]->value;
      CHECK((sac.target_params()[i]->value - expected).cwiseAbs().maxCoeff() < 1e-6f);
    }
    // -log pi is the entropy estimate; alpha falls when it is above the target (-1 here) and rises when below.
    if (s.entropy > sac.target_entropy()) CHECK(sac.alpha() < alpha_before);
    else CHECK(sac.alpha() > alpha_before);
    if (kind == PolicyKind::Koopman) {
      // The decoder sits only in the reconstruction term, and A gets the fit term's gradient besides the actor's.
      koopman::KoopmanLqr<float>* kp = run->policy->koopman();
      REQUIRE(kp != nullptr);
      CHECK(s.fit_loss > 0);
      CHECK(s.recons_loss > 0);
      bool decoder_grad = false;
      for (const Param<float>* p : kp->network_params())
        if (p->name.find("decoder") != std::string::npos) decoder_grad = decoder_grad || p->grad.norm() > 0;
      CHECK(decoder_grad);
    }
  }
}

TEST_CASE("without the Koopman losses the decoder gets no gradient, and A's differs") {
  Matrix<float> grad_with, grad_without;
  for (double coef : {1.0, 0.0}) {
    TrainConfig c = small_sac(PolicyKind::Koopman);
    c.sac.fit_coef = c.sac.recons_coef = coef;
    std::unique_ptr<Run> run = make_run(c);
    auto& sac = dynamic_cast<Sac&>(*run->learner);
    sac.iterate();
    ReplayBatch b;
    Rng rng(5);
    sac.replay().sample(rng, 32, b);
    IterationStats s;
    REQUIRE(sac.update(b, s));
    koopman::KoopmanLqr<float>* kp = run->policy->koopman();
    for (const Param<float>* p : kp->network_params())
      if (p->name.find("decoder") != std::string::npos && coef == 0) CHECK(p->grad.norm() == 0);
    for (const Param<float>* p : kp->koopman_params())
      if (p->name.ends_with(".A")) (coef != 0 ? grad_with : grad_without) = p->grad;
  }
  REQUIRE(grad_with.size() > 0);
  CHECK((grad_with - grad_without).norm() > 1e-6f);
}

TEST_CASE("a SAC run stopped and resumed gives the same metrics as an uninterrupted one") {
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::KoopmanResidual}) {
    CAPTURE(policy_kind_name(kind));
    const TrainConfig c = small_sac(kind);
    TempDir straight("sac-straight"), split("sac-split");
    TrainerOptions a;
    a.out_dir = straight.str();
    const TrainSummary whole = train(c, a, nullptr);
    std::atomic<bool> stop{false};
    TrainerOptions b;
    b.out_dir = split.str();
    b.stop = &stop;
    train(c, b, [&](const IterationStats& s, const TrainProgress&) { stop = s.iteration == 5; });
    TrainerOptions r;
    r.out_dir = split.str();
    r.resume = true;
    const TrainSummary rest = train(load_run_config(split.str()), r, nullptr);
    const auto expected = test::metrics_without_times(straight.path / "metrics.csv");
    const auto got = test::metrics_without_times(split.path / "metrics.csv");
    REQUIRE(expected.size() == got.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      INFO("row " << i + 1 << "\n uninterrupted " << expected[i] << "\n resumed       " << got[i]);
      CHECK(expected[i] == got[i]);
    }
    CHECK(rest.eval.mean_return == whole.eval.mean_return);
  }
}

TEST_CASE("SAC's updates give the same numbers on one thread and on two") {
  // Two threads run the critics side by side and, for the mlp actor, its passes on s and s' too.
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman}) {
    CAPTURE(policy_kind_name(kind));
    std::vector<std::string> metrics[2];
    for (int threads : {1, 2}) {
      TrainConfig c = small_sac(kind);
      c.sac.update_threads = threads;
      TempDir dir("sac-threads");
      TrainerOptions o;
      o.out_dir = dir.str();
      train(c, o, nullptr);
      metrics[threads - 1] = test::metrics_without_times(dir.path / "metrics.csv");
    }
    REQUIRE(metrics[0].size() == metrics[1].size());
    for (std::size_t i = 0; i < metrics[0].size(); ++i) {
      INFO("row " << i + 1 << "\n 1 thread  " << metrics[0][i] << "\n 2 threads " << metrics[1][i]);
      CHECK(metrics[0][i] == metrics[1][i]);
    }
  }
}

TEST_CASE("a SAC checkpoint without its replay buffer resumes, and koop eval's loader reads SAC checkpoints") {
  TrainConfig c = small_sac(PolicyKind::Mlp);
  c.sac.save_replay_buffer = false;
  TempDir dir("sac-compact");
  std::atomic<bool> stop{false};
  TrainerOptions b;
  b.out_dir = dir.str();
  b.stop = &stop;
  train(c, b, [&](const IterationStats& s, const TrainProgress&) { stop = s.iteration == 3; });
  TrainerOptions r;
  r.out_dir = dir.str();
  r.resume = true;
  const TrainSummary rest = train(load_run_config(dir.str()), r, nullptr);
  CHECK(rest.iterations == 8);
  LoadedPolicy p = load_policy((dir.path / "checkpoints" / "latest.koop").string());
  CHECK(p.policy->def().squashed);
  auto env = envs::make_env("Pendulum");
  const EvalResult e = evaluate(*env, *p.policy, *p.obs_norm, 2, true, 1);
  CHECK(std::isfinite(e.mean_return));
}

TEST_CASE("deterministic SAC actions are tanh of the mean on the env's bounds") {
  TrainConfig c = small_sac(PolicyKind::Mlp);
  std::unique_ptr<Run> run = make_run(c);
  ObsNormalizer none(3, 10, false);
  PolicyActor actor(*run->policy, none, 3, 1);
  Rng rng(1);
  Eigen::VectorXd obs(3), action(1);
  obs << 0.5, -0.2, 1.0;
  actor.act(obs, true, rng, action);
  Matrix<float> o = obs.transpose().cast<float>(), mean(1, 1);
  run->policy->mean_batch(o, mean);
  CHECK(action(0) == doctest::Approx(2.0 * std::tanh(mean(0, 0))).epsilon(1e-6));  // Pendulum's bounds are +-2
  for (int k = 0; k < 100; ++k) {
    actor.act(obs, false, rng, action);
    CHECK(std::abs(action(0)) <= 2.0);
  }
}

TEST_CASE("SAC learns Pendulum: the last episodes beat the random ones by a wide margin") {
  TrainConfig c;
  apply_toml(c, builtin_config("Pendulum"), "Pendulum");
  c.algo = "sac";
  c.policy.kind = PolicyKind::Mlp;
  c.sac.actor_hidden = {64, 64};
  c.sac.critic_hidden = {64, 64};
  c.sac.batch_size = 64;
  c.sac.learning_starts = 1000;
  c.sac.total_steps = 6000;
  c.sac.policy_lr = c.sac.q_lr = c.sac.alpha_lr = 1e-3;
  std::unique_ptr<Run> run = make_run(c);
  std::vector<double> first, last;
  for (int i = 0; i < run->learner->num_iterations(); ++i) {
    IterationStats s = run->learner->iterate();
    for (double r : s.episode_returns) (i == 0 ? first : last).push_back(r);
    if (i < run->learner->num_iterations() - 1) last.clear();
  }
  REQUIRE(!first.empty());
  REQUIRE(!last.empty());
  double random = 0, trained = 0;
  for (double r : first) random += r / static_cast<double>(first.size());
  for (double r : last) trained += r / static_cast<double>(last.size());
  INFO("random " << random << ", trained " << trained);
  CHECK(trained > random + 400);
}
