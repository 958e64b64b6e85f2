// tape/README.md's training lines: a least-squares fit of xs to ys.
#include "koop/tape/ops.hpp"
// @includes
using namespace koop;

int main() {
  const Matrix<double> xs = Matrix<double>::Ones(4, 3), ys = Matrix<double>::Zero(4, 2);
  // @snippet
  return 0;
}
