// A complete training program on the public tape, nn and koopman API, as a researcher would write their own:
// 1. simulate transitions of a damped pendulum, 2. fit a Koopman model (fit + reconstruction losses),
// 3. train the Koopman policy by behaviour cloning against an LQR expert. Run: koopman_pendulum [iterations]
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "koop/koopman/koopman_lqr.hpp"
#include "koop/nn/optim.hpp"

using namespace koop;
using M = Matrix<double>;

// Damped pendulum, x = (angle, angular velocity), one explicit Euler step of 0.05 s.
M step(const M& x, const M& u) {
  M next(x.rows(), 2);
  next.col(1) = x.col(1) + 0.05 * (-9.81 * x.col(0).array().sin() - 0.5 * x.col(1).array() + u.col(0).array()).matrix();
  next.col(0) = x.col(0) + 0.05 * next.col(1);
  return next;
}

int main(int argc, char** argv) {
  const int iterations = argc > 1 ? std::atoi(argv[1]) : 300;
  Rng rng(0);

  // 1. Data: random states and torques, and where the pendulum goes.
  const Index n_samples = 2048;
  M x(n_samples, 2);
  x.col(0) = rng.uniform_matrix<double>(n_samples, 1, -1.5, 1.5);
  x.col(1) = rng.uniform_matrix<double>(n_samples, 1, -3.0, 3.0);
  M u = rng.uniform_matrix<double>(n_samples, 1, -2.0, 2.0);
  M x_next = step(x, u);

  // The expert: infinite-horizon LQR (a long horizon) for the pendulum linearised at rest.
  Tape<double> t;
  M a_lin{{1.0, 0.05}, {-9.81 * 0.05, 1.0 - 0.025}}, b_lin{{0.0}, {0.05}};
  koopman::RiccatiTerms<double> expert = koopman::riccati<double>(
      t.constant(a_lin), t.constant(b_lin), t.constant(M::Identity(2, 2)), t.constant(M::Constant(1, 1, 0.1)),
      t.constant(M::Zero(2, 1)), 500);
  const M expert_gain = expert.K0().value();
  const M u_expert = -x * expert_gain.transpose();
  std::printf("LQR expert gain K = [%.3f %.3f]\n", expert_gain(0, 0), expert_gain(0, 1));

  // 2. The Koopman model: phi lifts (angle, velocity) to k = 4 observables.
  koopman::KoopmanLqr<double>::Def def;
  def.state_dim = 2;
  def.action_dim = 1;
  def.latent_dim = 4;
  def.horizon = 20;
  def.goal = koopman::GoalMode::Origin;
  koopman::KoopmanLqr<double> policy("pendulum", def, rng);
  nn::Adam<double> adam({{"networks", policy.network_params(), 1e-3}, {"koopman", policy.koopman_params(), 1e-2}});

  const Index batch = 256;
  auto minibatch = [&](const M& m, Index start) { return t.constant(m.middleRows(start, batch)); };
  for (int it = 0; it <= iterations; ++it) {
    const Index start = (it * batch) % n_samples;
    t.reset();
    adam.zero_grad();
    koopman::Transitions<double> tr{minibatch(x, start), minibatch(u, start), minibatch(x_next, start)};
    Var<double> fit = policy.fit_loss(t, tr), recons = policy.recons_loss(t, tr.x);
    t.backward(fit + recons);
    adam.step();
    if (it % 100 == 0) std::printf("model   %4d  fit %.5f  recons %.5f\n", it, fit.item(), recons.item());
  }

  // 3. Behaviour cloning: the LQR in the learned latent space imitates the expert; the model losses stay on.
  for (int it = 0; it <= iterations; ++it) {
    const Index start = (it * batch) % n_samples;
    t.reset();
    adam.zero_grad();
    koopman::Transitions<double> tr{minibatch(x, start), minibatch(u, start), minibatch(x_next, start)};
    koopman::KoopmanForward<double> f = policy.forward(t, tr.x);
    Var<double> bc = mse(f.u, minibatch(u_expert, start));
    Var<double> loss = bc + 0.1 * (policy.fit_loss(t, tr, &f) + policy.recons_loss(t, tr.x));
    t.backward(loss);
    adam.step();
    if (it % 100 == 0) std::printf("clone   %4d  bc %.5f  loss %.5f\n", it, bc.item(), loss.item());
  }

  // The trained policy in a real-time loop: cached gains, no tape.
  double state[2] = {1.0, 0.0}, torque[1];
  for (int k = 0; k < 100; ++k) {
    policy.act(state, torque);
    M next = step(M{{state[0], state[1]}}, M{{torque[0]}});
    state[0] = next(0, 0);
    state[1] = next(0, 1);
  }
  std::printf("after 5 s under the learned policy: angle %.4f, velocity %.4f\n", state[0], state[1]);
  return std::abs(state[0]) < 0.2 ? 0 : 1;
}
