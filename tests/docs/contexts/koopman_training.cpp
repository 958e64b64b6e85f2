// README.md's Koopman training lines, with the declarations of tools/examples/koopman_pendulum.cpp they use.
#include "koop/koopman/koopman_lqr.hpp"
#include "koop/nn/optim.hpp"
#include "koop/tape/ops.hpp"
// @includes
using namespace koop;

int main() {
  Rng rng(0);
  Tape<double> t;
  koopman::KoopmanLqr<double>::Def def;
  def.state_dim = 2;
  def.action_dim = 1;
  Var<double> x = t.constant(Matrix<double>::Zero(8, 2)), expert_u = t.constant(Matrix<double>::Zero(8, 1));
  koopman::Transitions<double> batch{x, expert_u, x};
  double state[2] = {1.0, 0.0}, torque[1];
  // @snippet
  return 0;
}
