// tape/README.md's op written with OpBuilder: a function template at namespace scope, then used.
#include "koop/tape/op_builder.hpp"
#include "koop/tape/ops.hpp"
// @includes
using namespace koop;

// @snippet

int main() {
  Tape<double> t;
  Var<double> y = twice(t.constant(Matrix<double>::Ones(2, 2)));
  t.backward(sum(y));
  return 0;
}
