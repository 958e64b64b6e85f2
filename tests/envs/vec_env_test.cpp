// VecEnv: the same results for any thread count, automatic reset with the final observation kept, episode records,
// and actions rejected before any env moves.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/envs/vec_env.hpp"

using namespace koop::envs;

namespace {

Eigen::MatrixXd random_actions(EnvRng& rng, int n, int dim) {
  Eigen::MatrixXd a(n, dim);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < dim; ++j) a(i, j) = rng.uniform(-1.2, 1.2);
  return a;
}

/// Everything a VecEnv reports over `steps` steps, flattened for comparison.
struct Trace {
  std::vector<Eigen::MatrixXd> obs;
  std::vector<Eigen::VectorXd> rewards;
  std::vector<std::vector<EpisodeRecord>> finished;
};

Trace run(const VecEnvDef& def, int steps, std::uint64_t seed) {
  VecEnv v(def);
  Trace t;
  t.obs.push_back(v.reset(seed));
  EnvRng rng(seed + 1);
  for (int s = 0; s < steps; ++s) {
    const VecStep& out = v.step(random_actions(rng, v.num_envs(), v.spec().act_dim));
    t.obs.push_back(out.observations);
    t.rewards.push_back(out.rewards);
    t.finished.push_back(out.finished);
  }
  return t;
}

void check_same(const Trace& a, const Trace& b) {
  REQUIRE(a.obs.size() == b.obs.size());
  for (std::size_t s = 0; s < a.obs.size(); ++s) REQUIRE(a.obs[s] == b.obs[s]);
  for (std::size_t s = 0; s < a.rewards.size(); ++s) {
    REQUIRE(a.rewards[s] == b.rewards[s]);
    REQUIRE(a.finished[s].size() == b.finished[s].size());
    for (std::size_t k = 0; k < a.finished[s].size(); ++k) {
      CHECK(a.finished[s][k].env_index == b.finished[s][k].env_index);
      CHECK(a.finished[s][k].episode_return == b.finished[s][k].episode_return);
      CHECK(a.finished[s][k].length == b.finished[s][k].length);
    }
  }
}

}  // namespace

TEST_CASE("identical results for 1, 2 and 3 threads") {
  const VecEnvDef walker{"BipedalWalker", {}, 5, 1};
  const Trace one = run(walker, 150, 21);
  for (int threads : {2, 3}) {
    CAPTURE(threads);
    VecEnvDef d = walker;
    d.num_threads = threads;
    check_same(one, run(d, 150, 21));
  }
  std::size_t episodes = 0;
  for (const auto& f : one.finished) episodes += f.size();
  CHECK(episodes > 0);  // falls happened, so automatic resets were part of the comparison

  const VecEnvDef pend{"Pendulum", {{"max_episode_steps", "7"}}, 6, 1};
  VecEnvDef pend2 = pend;
  pend2.num_threads = 2;
  check_same(run(pend, 40, 3), run(pend2, 40, 3));

  // Bullet's deformable world keeps no state between worlds: two cloths stepping at once on two threads.
  const VecEnvDef button{"Button", {{"max_episode_steps", "12"}}, 2, 1};
  VecEnvDef button2 = button;
  button2.num_threads = 2;
  check_same(run(button, 15, 5), run(button2, 15, 5));
}

TEST_CASE("env i follows stream_seed(seed, i); finished envs restart and keep their final observation") {
  const int n = 3, limit = 5;
  VecEnv v(VecEnvDef{"InvertedPendulumSwingup", {{"max_episode_steps", std::to_string(limit)}}, n, 2});
  std::vector<std::unique_ptr<Env>> ref;
  for (int i = 0; i < n; ++i) ref.push_back(make_env("InvertedPendulumSwingup", {{"max_episode_steps", "5"}}));

  const Eigen::MatrixXd first = v.reset(1234);
  for (int i = 0; i < n; ++i) CHECK(first.row(i).transpose() == ref[i]->reset(stream_seed(1234, i)));

  EnvRng rng(8);
  std::vector<double> returns(n, 0.0);
  for (int s = 0; s < 3 * limit; ++s) {
    const Eigen::MatrixXd a = random_actions(rng, n, 1);
    const VecStep& out = v.step(a);
    for (int i = 0; i < n; ++i) {
      const StepResult r = ref[i]->step(a.row(i).transpose());
      returns[i] += r.reward;
      CHECK(out.rewards[i] == r.reward);
      CHECK(out.truncated[i] == r.truncated);
      CHECK_FALSE(out.terminated[i]);
      if (r.done()) {
        CHECK(out.final_observations.row(i).transpose() == r.observation);
        CHECK(out.observations.row(i).transpose() == ref[i]->reset());  // the next episode, from the same stream
      } else {
        CHECK(out.observations.row(i).transpose() == r.observation);
      }
    }
    if ((s + 1) % limit == 0) {
      REQUIRE(out.finished.size() == static_cast<std::size_t>(n));
      for (int i = 0; i < n; ++i) {
        CHECK(out.finished[i].env_index == i);
        CHECK(out.finished[i].length == limit);
        CHECK(out.finished[i].truncated);
        CHECK(out.finished[i].episode_return == doctest::Approx(returns[i]).epsilon(1e-12));
        returns[i] = 0;
      }
    } else {
      CHECK(out.finished.empty());
    }
  }
}

TEST_CASE("bad action batches are rejected before any env moves") {
  VecEnv v(VecEnvDef{"Pendulum", {}, 4, 2});
  VecEnv ref(VecEnvDef{"Pendulum", {}, 4, 1});
  v.reset(5);
  ref.reset(5);
  CHECK_THROWS_WITH_AS(v.step(Eigen::MatrixXd::Zero(3, 1)), "VecEnv 'Pendulum': actions are 3 x 1, expected 4 x 1",
                       EnvError);
  CHECK_THROWS_AS(v.step(Eigen::MatrixXd::Zero(4, 2)), EnvError);
  Eigen::MatrixXd bad = Eigen::MatrixXd::Zero(4, 1);
  bad(2, 0) = NAN;
  CHECK_THROWS_WITH_AS(v.step(bad), "VecEnv 'Pendulum': action (2, 0) is not finite; no env was stepped", EnvError);
  const Eigen::MatrixXd good = Eigen::MatrixXd::Constant(4, 1, 0.7);
  CHECK(v.step(good).observations == ref.step(good).observations);
}

TEST_CASE("construction errors") {
  CHECK_THROWS_AS(VecEnv(VecEnvDef{"Pendulum", {}, 0, 1}), EnvError);
  CHECK_THROWS_AS(VecEnv(VecEnvDef{"Pendulum", {}, 2, 0}), EnvError);
  CHECK_THROWS_AS(VecEnv(VecEnvDef{"Nope", {}, 2, 1}), EnvError);
  VecEnv v(VecEnvDef{"Pendulum", {}, 2, 1});
  CHECK_THROWS_AS(v.step(Eigen::MatrixXd::Zero(2, 1)), EnvError);  // before reset
  std::vector<std::unique_ptr<Env>> mixed;
  mixed.push_back(make_env("Pendulum"));
  mixed.push_back(make_env("InvertedPendulum"));
  CHECK_THROWS_AS(VecEnv(std::move(mixed), 1), EnvError);
  CHECK(VecEnv(VecEnvDef{"Pendulum", {}, 2, 8}).num_threads() == 2);  // no more workers than envs
}
