// The Koopman LQR module: the cached real-time path against the tape, cache staleness, checkpoints, bad input.

#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <type_traits>
#include <vector>

#include "approx.hpp"
#include "koop/koopman/koopman_lqr.hpp"
#include "koop/koopman/residual.hpp"
#include "koop/nn/optim.hpp"
#include "koop/nn/params.hpp"

using namespace koop;
using namespace koop::koopman;
using Md = Matrix<double>;

namespace {

KoopmanLqr<double>::Def def_for(GoalMode goal) {
  KoopmanLqr<double>::Def d;
  d.state_dim = 5;
  d.action_dim = 2;
  d.latent_dim = 4;
  d.horizon = 5;
  d.goal = goal;
  return d;
}

Md act_batch(KoopmanLqr<double>& p, const Md& xs) {
  Md out(xs.rows(), p.def().action_dim);
  std::vector<double> x(static_cast<std::size_t>(xs.cols())), u(static_cast<std::size_t>(out.cols()));
  for (Index i = 0; i < xs.rows(); ++i) {
    for (Index j = 0; j < xs.cols(); ++j) x[static_cast<std::size_t>(j)] = xs(i, j);
    p.act(x, u);
    for (Index j = 0; j < out.cols(); ++j) out(i, j) = u[static_cast<std::size_t>(j)];
  }
  return out;
}

}  // namespace

TEST_CASE("the cached act equals the tape path to 1e-12 for every goal mode") {
  for (GoalMode g : {GoalMode::Latent, GoalMode::State, GoalMode::Origin}) {
    Rng rng(1);
    KoopmanLqr<double> policy("k", def_for(g), rng);
    if (policy.goal.value.size()) policy.goal.value.setConstant(0.4);
    Md xs = rng.normal_matrix<double>(6, 5);
    Tape<double> t;
    Md tape_u = policy.policy(t, t.constant(xs)).value();
    CHECK_MAT_NEAR(act_batch(policy, xs), tape_u, 1e-12);
    CHECK(policy.cache_fresh());
  }
}

TEST_CASE("a parameter update makes the cache stale, and act never uses a stale one") {
  Rng rng(2);
  KoopmanLqr<double> policy("k", def_for(GoalMode::Latent), rng);
  nn::Adam<double> adam({{"net", policy.network_params(), 1e-2}, {"koopman", policy.koopman_params(), 1e-2}});
  Md xs = rng.normal_matrix<double>(3, 5);
  Md before = act_batch(policy, xs);
  Tape<double> t;
  t.backward(mean(square(policy.policy(t, t.constant(xs)))));
  adam.step();
  CHECK_FALSE(policy.cache_fresh());
  Md after = act_batch(policy, xs);
  CHECK(policy.cache_fresh());
  t.reset();
  CHECK_MAT_NEAR(after, policy.policy(t, t.constant(xs)).value(), 1e-12);
  CHECK(test::max_diff(after, before) > 1e-6);
}

TEST_CASE("least-squares mode fits A and B to a batch, and act uses the last fit") {
  Rng rng(3);
  KoopmanLqr<double>::Def d = def_for(GoalMode::Origin);
  d.least_squares = true;
  KoopmanLqr<double> policy("k", d, rng);
  CHECK(policy.koopman_params().size() == 2);  // log_q and log_r: A and B are not parameters here
  Md x = rng.normal_matrix<double>(40, 5), u = rng.normal_matrix<double>(40, 2);
  Md xn = x * 0.9 + rng.normal_matrix<double>(40, 5, 0.01);
  Tape<double> t;
  Transitions<double> batch{t.constant(x), t.constant(u), t.constant(xn)};
  KoopmanForward<double> f = policy.forward(t, batch.x, &batch);
  CHECK_FALSE(policy.cache_fresh());
  // The fit is the least-squares optimum: the normal-equation residual of [A B] vanishes.
  Tape<double> t2;
  Md z = policy.encode(t2, t2.constant(x)).value(), zn = policy.encode(t2, t2.constant(xn)).value();
  Md zu(40, 6);
  zu << z, u;
  Md w(6, 4);
  w << f.a.value().transpose(), f.b.value().transpose();
  Md grad = zu.transpose() * (zu * w - zn) / 40.0 + 1e-3 * w;
  CHECK(grad.norm() < 1e-10);
  CHECK_MAT_NEAR(act_batch(policy, x.topRows(3)), Md(f.u.value().topRows(3)), 1e-12);
}

TEST_CASE("the policy can be evaluated twice on one tape before backward") {
  Rng rng(4);
  KoopmanLqr<double> policy("k", def_for(GoalMode::Latent), rng);
  Tape<double> t;
  Md x = rng.normal_matrix<double>(4, 5);
  Var<double> u1 = policy.policy(t, t.constant(x));
  Var<double> u2 = policy.policy(t, t.constant(x));
  t.backward(add(sum(u1), sum(u2)));
  Md two_calls = policy.a.grad;
  policy.a.zero_grad();
  t.reset();
  t.backward(scale(sum(policy.policy(t, t.constant(x))), 2.0));
  CHECK_MAT_NEAR(two_calls, policy.a.grad, 1e-12);
}

TEST_CASE("parameter groups split the networks from the Koopman matrices, and R is frozen by default") {
  Rng rng(5);
  KoopmanLqr<double> policy("pi", def_for(GoalMode::Latent), rng);
  std::vector<std::string> names;
  for (Param<double>* p : policy.koopman_params()) names.push_back(p->name);
  CHECK(names == std::vector<std::string>{"pi.A", "pi.B", "pi.log_q", "pi.log_r", "pi.goal"});
  CHECK(policy.network_params().size() == 12);  // phi and decoder: 3 layers each, weight and bias
  CHECK_FALSE(policy.log_r.requires_grad);
  Tape<double> t;
  t.backward(sum(policy.policy(t, t.constant(Md::Ones(2, 5)))));
  CHECK(policy.log_r.grad.isZero());
  CHECK_FALSE(policy.log_q.grad.isZero());
}

TEST_CASE("a saved policy loads back exactly; a policy of another shape is refused and left unchanged") {
  Rng rng(6);
  KoopmanLqr<float>::Def d;
  d.state_dim = 4;
  d.action_dim = 2;
  KoopmanLqr<float> policy("k", d, rng);
  nn::Archive a;
  nn::save_params(a, policy.params());
  const std::string path = (std::filesystem::temp_directory_path() / "koop-koopman-test.koop").string();
  a.save(path);

  Rng other_rng(7);
  KoopmanLqr<float> same("k", d, other_rng);
  nn::load_params(nn::Archive::load(path), same.params());
  for (std::size_t i = 0; i < policy.params().size(); ++i) CHECK(same.params()[i]->value == policy.params()[i]->value);

  KoopmanLqr<float>::Def bigger = d;
  bigger.latent_dim = 8;
  KoopmanLqr<float> different("k", bigger, other_rng);
  const Matrix<float> a_before = different.a.value;
  CHECK_THROWS_WITH_AS(nn::load_params(nn::Archive::load(path), different.params()), doctest::Contains("in the file"),
                       Error);
  CHECK(different.a.value == a_before);
  std::filesystem::remove(path);
}

TEST_CASE("wrong sizes and non-finite states give clear errors") {
  Rng rng(8);
  KoopmanLqr<double> policy("k", def_for(GoalMode::Latent), rng);
  Tape<double> t;
  CHECK_THROWS_WITH_AS(policy.policy(t, t.constant(Md::Ones(2, 4))), doctest::Contains("4 columns, the policy takes 5"),
                       Error);
  std::vector<double> x(5, 0.0), u(2), wrong(3);
  CHECK_THROWS_WITH_AS(policy.act(wrong, u), doctest::Contains("size 5"), Error);
  CHECK_THROWS_AS(policy.act(x, wrong), Error);
  x[2] = INFINITY;
  CHECK_THROWS_WITH_AS(policy.act(x, u), doctest::Contains("non-finite"), Error);
  Transitions<double> bad{t.constant(Md::Ones(3, 5)), t.constant(Md::Ones(2, 2)), t.constant(Md::Ones(3, 5))};
  CHECK_THROWS_WITH_AS(policy.fit_loss(t, bad), doctest::Contains("do not match"), Error);
  CHECK_THROWS_AS(goal_mode_from_name("somewhere"), Error);
  KoopmanLqr<double>::Def no_decoder = def_for(GoalMode::Latent);
  no_decoder.decoder = false;
  KoopmanLqr<double> p2("k", no_decoder, rng);
  CHECK_THROWS_WITH_AS(p2.recons_loss(t, t.constant(Md::Ones(1, 5))), doctest::Contains("decoder"), Error);
}

TEST_CASE("float training matches double to float precision, from one Def") {
  static_assert(std::is_same_v<KoopmanLqr<float>::Def, KoopmanLqr<double>::Def>);
  static_assert(std::is_same_v<KoopmanResidual<float>::Def, KoopmanResidual<double>::Def>);
  Rng rng_d(9), rng_f(9);
  const KoopmanLqrDef def = def_for(GoalMode::Latent);
  KoopmanLqr<double> pd("k", def, rng_d);
  KoopmanLqr<float> pf("k", def, rng_f);
  Md x = Rng(10).normal_matrix<double>(3, 5);
  Tape<double> td;
  Tape<float> tf;
  Md ud = pd.policy(td, td.constant(x)).value();
  Matrix<float> uf = pf.policy(tf, tf.constant(x.cast<float>())).value();
  CHECK_MAT_NEAR(uf.cast<double>(), ud, 1e-4);
}

TEST_CASE("the residual policy adds an MLP to the Koopman output, on the tape and in act") {
  Rng rng(11);
  KoopmanResidual<double>::Def rd;
  rd.koopman = def_for(GoalMode::Latent);
  rd.output_gain = 1.0;
  KoopmanResidual<double> policy("res", rd, rng);
  Md xs = rng.normal_matrix<double>(3, 5);
  Tape<double> t;
  Md u = policy.policy(t, t.constant(xs)).value();
  Md parts = policy.koopman.policy(t, t.constant(xs)).value() + policy.residual(t, t.constant(xs)).value();
  CHECK_MAT_NEAR(u, parts, 1e-14);
  std::vector<double> x(5), out(2);
  for (Index j = 0; j < 5; ++j) x[static_cast<std::size_t>(j)] = xs(0, j);
  policy.act(x, out);
  CHECK(out[0] == doctest::Approx(u(0, 0)).epsilon(1e-12));
  CHECK(out[1] == doctest::Approx(u(0, 1)).epsilon(1e-12));
  CHECK(policy.residual_params().size() == 6);
  CHECK(policy.params().size() == policy.network_params().size() + policy.koopman_params().size());
}

TEST_CASE("act_batch equals act row by row; act takes Eigen vectors as well as spans") {
  Rng rng(12);
  KoopmanLqr<double> policy("k", def_for(GoalMode::Latent), rng);
  Md xs = rng.normal_matrix<double>(7, 5), u(7, 2);
  policy.act_batch(xs, u);
  const Md by_span = act_batch(policy, xs);
  CHECK_MAT_NEAR(u, by_span, 1e-14);
  const Eigen::VectorXd x0 = xs.row(0).transpose();
  Eigen::VectorXd u0(2);
  policy.act(x0, u0);
  CHECK(u0 == by_span.row(0).transpose());
  Md us(2, 7);
  policy.act(xs.row(3).transpose(), us.col(3));  // a column of a matrix takes the action in place
  CHECK(us.col(3) == by_span.row(3).transpose());
  Eigen::VectorXd short_u(1);
  CHECK_THROWS_AS(policy.act(x0, short_u), Error);
  Md wrong(6, 2);
  CHECK_THROWS_AS(policy.act_batch(xs, wrong), Error);
}

TEST_CASE("writing a parameter's value directly, as a user would, makes act() use the new value") {
  for (GoalMode g : {GoalMode::Latent, GoalMode::State}) {
    Rng rng(13);
    KoopmanLqr<double> policy("k", def_for(g), rng);
    Md xs = rng.normal_matrix<double>(3, 5);
    policy.refresh();
    REQUIRE(policy.cache_fresh());
    const Md before = act_batch(policy, xs);
    // Each write, with no touch() and no refresh(): the cache must notice and act() must follow.
    std::vector<std::function<void()>> writes = {
        [&] { policy.a.value(0, 0) += 0.5; },
        [&] { policy.b.value(1, 1) -= 0.3; },
        [&] { policy.log_q.value(0, 2) = 1.5; },
        [&] { policy.log_r.value.setConstant(-0.7); },
        [&] { policy.goal.value.setConstant(0.25); },
    };
    if (g == GoalMode::State) writes.push_back([&] { policy.phi.layers[0].weight.value(0, 0) += 0.4; });
    Md previous = before;
    for (std::size_t i = 0; i < writes.size(); ++i) {
      CAPTURE(i);
      writes[i]();
      CHECK_FALSE(policy.cache_fresh());
      const Md now = act_batch(policy, xs);
      CHECK(policy.cache_fresh());
      Tape<double> t;
      CHECK_MAT_NEAR(now, policy.policy(t, t.constant(xs)).value(), 1e-12);
      CHECK(test::max_diff(now, previous) > 1e-9);
      previous = now;
    }
  }
}

TEST_CASE("a write that restores the old values leaves the cache fresh; the guard settings count too") {
  Rng rng(14);
  KoopmanLqr<double> policy("k", def_for(GoalMode::Latent), rng);
  policy.refresh();
  const double a00 = policy.a.value(0, 0);
  policy.a.value(0, 0) = a00 + 1;
  CHECK_FALSE(policy.cache_fresh());
  policy.a.value(0, 0) = a00;
  CHECK(policy.cache_fresh());
  policy.guard().clip_norm = 17;
  CHECK_FALSE(policy.cache_fresh());
}

TEST_CASE("the matrix setters write what the recursion reads, and the getters read it back") {
  Rng rng(15);
  KoopmanLqr<double> policy("k", def_for(GoalMode::Latent), rng);
  const Md a = rng.normal_matrix<double>(4, 4) * 0.3, b = rng.normal_matrix<double>(4, 2);
  policy.set_a(a);
  policy.set_b(b);
  policy.set_q_diagonal(Md{{1.0, 2.0, 3.0, 4.0}});
  policy.set_r_diagonal(Md{{0.5}, {0.25}});
  policy.set_goal(Md{{0.1, -0.2, 0.3, 0.0}});
  CHECK(policy.a_matrix() == a);
  CHECK(policy.b_matrix() == b);
  CHECK_MAT_NEAR(policy.q_matrix(), Md(Md{{1.0, 2.0, 3.0, 4.0}}.row(0).asDiagonal()), 1e-15);
  CHECK_MAT_NEAR(policy.log_q.value, Md(Md{{1.0, 2.0, 3.0, 4.0}}.array().log()), 1e-15);
  CHECK_MAT_NEAR(policy.r_matrix(), Md(Md{{0.5, 0.25}}.row(0).asDiagonal()), 1e-15);
  CHECK_MAT_NEAR(policy.goal.value, (Md{{0.1, -0.2, 0.3, 0.0}}), 0);
  policy.set_q(Md(Md{{2.0, 1.0, 1.0, 1.0}}.row(0).asDiagonal()));
  CHECK_MAT_NEAR(policy.log_q.value, (Md{{std::log(2.0), 0.0, 0.0, 0.0}}), 1e-15);

  // The recursion on a tape with exactly these matrices gives act()'s gains.
  Tape<double> t;
  const Md q = policy.q_matrix();
  RiccatiTerms<double> lqr = riccati<double>(t.constant(a), t.constant(b), t.constant(q),
                                             t.constant(policy.r_matrix()),
                                             t.constant(Md(q * policy.goal.value.transpose())), 5);
  policy.refresh();
  CHECK_MAT_NEAR(policy.cached_gain(), lqr.K0().value(), 1e-10);
  CHECK_MAT_NEAR(policy.cached_feedforward(), lqr.k0().value(), 1e-10);

  CHECK_THROWS_WITH_AS(policy.set_a(Md::Ones(3, 4)), doctest::Contains("k.set_a: the matrix is 3x4, it must be 4x4"),
                       Error);
  CHECK_THROWS_WITH_AS(policy.set_b(Md::Constant(4, 2, NAN)), doctest::Contains("k.set_b: the matrix has a NaN"),
                       Error);
  CHECK_THROWS_WITH_AS(policy.set_q_diagonal(Md{{1.0, 2.0, 3.0}}), doctest::Contains("k.set_q_diagonal"), Error);
  CHECK_THROWS_WITH_AS(policy.set_q_diagonal(Md{{1.0, 0.0, 3.0, 1.0}}), doctest::Contains("entry 1 is 0"), Error);
  CHECK_THROWS_WITH_AS(policy.set_q(Md::Ones(4, 4)), doctest::Contains("must be diagonal"), Error);
  CHECK_THROWS_WITH_AS(policy.set_r_diagonal(Md{{-1.0, 1.0}}), doctest::Contains("k.set_r_diagonal: entry 0"), Error);
  CHECK_THROWS_AS(policy.set_goal(Md::Ones(1, 5)), Error);
  CHECK(policy.a_matrix() == a);  // refused writes leave everything as it was
}

TEST_CASE("full-Q mode: set_q takes any SPD Q and q_matrix() returns it") {
  Rng rng(16);
  KoopmanLqr<double>::Def d = def_for(GoalMode::Origin);
  d.full_q = true;
  KoopmanLqr<double> policy("k", d, rng);
  const Md l = rng.normal_matrix<double>(4, 4);
  const Md q = l * l.transpose() + Md::Identity(4, 4);
  policy.set_q(q);
  CHECK_MAT_NEAR(policy.q_matrix(), q, 1e-12);
  policy.set_q_diagonal(Md{{1.0, 2.0, 3.0, 4.0}});
  CHECK_MAT_NEAR(policy.q_matrix(), Md(Md{{1.0, 2.0, 3.0, 4.0}}.row(0).asDiagonal()), 1e-12);
  CHECK_THROWS_WITH_AS(policy.set_q(-q), doctest::Contains("positive definite"), Error);
  CHECK_THROWS_WITH_AS(policy.set_goal(Md::Ones(1, 4)), doctest::Contains("'origin'"), Error);
}

TEST_CASE("least-squares mode: A and B come from the fit and cannot be set") {
  Rng rng(17);
  KoopmanLqr<double>::Def d = def_for(GoalMode::Origin);
  d.least_squares = true;
  KoopmanLqr<double> policy("k", d, rng);
  CHECK_THROWS_WITH_AS(policy.set_a(Md::Identity(4, 4)), doctest::Contains("least-squares"), Error);
  CHECK_THROWS_WITH_AS(policy.set_b(Md::Ones(4, 2)), doctest::Contains("least-squares"), Error);
  CHECK(policy.a_matrix().rows() == 4);
}
