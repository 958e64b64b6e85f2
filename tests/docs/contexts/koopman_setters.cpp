// koopman/README.md's setters, on a policy with k = 4 latent states and m = 1 action.
#include "koop/koopman/koopman_lqr.hpp"
// @includes
using namespace koop;

int main() {
  Rng rng(0);
  koopman::KoopmanLqr<double>::Def def;
  def.state_dim = 2;
  def.action_dim = 1;
  def.latent_dim = 4;
  koopman::KoopmanLqr<double> policy("p", def, rng);
  const Matrix<double> A = Matrix<double>::Identity(4, 4), B = Matrix<double>::Ones(4, 1),
                       Q = Matrix<double>::Identity(4, 4), g = Matrix<double>::Zero(1, 4);
  // @snippet
  (void)q;
  return 0;
}
