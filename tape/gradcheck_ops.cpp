// The gradcheck cases for every op of the tape. Inputs stay away from kinks (relu and abs at 0, clamp edges),
// and the guarded solves are checked on both branches: well-conditioned, and regularised on purpose.

#include <fmt/format.h>

#include "koop/tape/gradcheck.hpp"
#include "koop/tape/ops.hpp"

namespace koop {

namespace {

using V = Var<double>;
using Vs = const std::vector<V>&;

/// Runs f with a guard that regularises anything with condition above 1e3, and insists that it did.
V guarded(Tape<double>& t, const std::function<V()>& f) {
  t.guard().max_condition = 1e3;
  const auto before = t.guard_stats().regularized;
  V y = f();
  if (t.guard_stats().regularized == before) throw Error("the guard did not engage on the near-singular input");
  return y;
}

/// Entries with |x| in [0.2, 1.5] but at least 0.1 away from the clamp edges +-0.5.
InputSpec away_from_clamp_edges(Index rows, Index cols) {
  return {rows, cols, [](Rng& g, Index r, Index c) {
            Matrix<double> m(r, c);
            for (Index j = 0; j < c; ++j)
              for (Index i = 0; i < r; ++i) {
                double x;
                do x = g.uniform(-1.5, 1.5);
                while (std::abs(std::abs(x) - 0.5) < 0.1);
                m(i, j) = x;
              }
            return m;
          }};
}

}  // namespace

void register_tape_cases(GradcheckRegistry& r) {
  auto check = [&](std::string name, std::vector<InputSpec> in, OpFunction f) {
    r.add(op_case(std::move(name), std::move(in), std::move(f)));
  };
  const auto N = normal_input;
  const auto P = [](Index rows, Index cols) { return uniform_input(rows, cols, 0.5, 2.0); };

  // linear algebra
  check("matmul", {N(4, 3), N(3, 5)}, [](Tape<double>&, Vs x) { return matmul(x[0], x[1]); });
  check("affine", {N(6, 3), N(3, 4), N(1, 4)}, [](Tape<double>&, Vs x) { return affine(x[0], x[1], x[2]); });
  check("affine_tanh", {N(6, 3), N(3, 4), N(1, 4)}, [](Tape<double>&, Vs x) { return affine_tanh(x[0], x[1], x[2]); });
  check("transpose", {N(3, 5)}, [](Tape<double>&, Vs x) { return transpose(x[0]); });
  check("symmetrize", {N(4, 4)}, [](Tape<double>&, Vs x) { return symmetrize(x[0]); });
  check("diag", {N(4, 1)}, [](Tape<double>&, Vs x) { return diag(x[0]); });
  check("diag_part", {N(4, 4)}, [](Tape<double>&, Vs x) { return diag_part(x[0]); });

  // binary, including each broadcast form
  check("add", {N(5, 3), N(5, 3)}, [](Tape<double>&, Vs x) { return add(x[0], x[1]); });
  check("add[row]", {N(5, 3), N(1, 3)}, [](Tape<double>&, Vs x) { return add(x[0], x[1]); });
  check("add[col]", {N(5, 1), N(5, 3)}, [](Tape<double>&, Vs x) { return add(x[0], x[1]); });
  check("add[scalar]", {N(5, 3), N(1, 1)}, [](Tape<double>&, Vs x) { return add(x[0], x[1]); });
  check("sub", {N(5, 3), N(1, 3)}, [](Tape<double>&, Vs x) { return sub(x[0], x[1]); });
  check("mul", {N(5, 3), N(5, 3)}, [](Tape<double>&, Vs x) { return mul(x[0], x[1]); });
  check("mul[row]", {N(5, 3), N(1, 3)}, [](Tape<double>&, Vs x) { return mul(x[0], x[1]); });
  check("mul[col]", {N(5, 3), N(5, 1)}, [](Tape<double>&, Vs x) { return mul(x[0], x[1]); });
  check("div", {N(5, 3), P(5, 3)}, [](Tape<double>&, Vs x) { return div(x[0], x[1]); });
  check("div[row]", {N(5, 3), P(1, 3)}, [](Tape<double>&, Vs x) { return div(x[0], x[1]); });
  check("div[col]", {N(5, 3), P(5, 1)}, [](Tape<double>&, Vs x) { return div(x[0], x[1]); });
  check("div[scalar]", {P(1, 1), N(5, 3)}, [](Tape<double>&, Vs x) { return div(x[0], x[1] * x[1] + 0.5); });
  check("minimum", {N(5, 3), N(5, 3)}, [](Tape<double>&, Vs x) { return minimum(x[0], x[1]); });
  check("maximum", {N(5, 3), N(1, 3)}, [](Tape<double>&, Vs x) { return maximum(x[0], x[1]); });
  check("broadcast_to[row]", {N(1, 3)}, [](Tape<double>&, Vs x) { return broadcast_to(x[0], 5, 3); });
  check("broadcast_to[col]", {N(4, 1)}, [](Tape<double>&, Vs x) { return broadcast_to(x[0], 4, 2); });
  check("broadcast_to[outer]", {N(4, 1), N(1, 3)},
        [](Tape<double>&, Vs x) { return mul(broadcast_to(x[0], 4, 3), x[1]); });

  // unary
  check("scale", {N(4, 3)}, [](Tape<double>&, Vs x) { return scale(x[0], -1.7); });
  check("shift", {N(4, 3)}, [](Tape<double>&, Vs x) { return shift(x[0], 0.3); });
  check("neg", {N(4, 3)}, [](Tape<double>&, Vs x) { return neg(x[0]); });
  check("rsub", {N(4, 3)}, [](Tape<double>&, Vs x) { return sub(0.7, x[0]); });
  check("rdiv", {P(4, 3)}, [](Tape<double>&, Vs x) { return div(1.3, x[0]); });
  check("exp", {N(4, 3)}, [](Tape<double>&, Vs x) { return exp(x[0]); });
  check("log", {P(4, 3)}, [](Tape<double>&, Vs x) { return log(x[0]); });
  check("tanh", {N(4, 3)}, [](Tape<double>&, Vs x) { return tanh(x[0]); });
  check("sin", {N(4, 3)}, [](Tape<double>&, Vs x) { return sin(x[0]); });
  check("cos", {N(4, 3)}, [](Tape<double>&, Vs x) { return cos(x[0]); });
  check("relu", {away_from_zero_input(4, 3)}, [](Tape<double>&, Vs x) { return relu(x[0]); });
  check("elu", {away_from_zero_input(4, 3)}, [](Tape<double>&, Vs x) { return elu(x[0], 0.7); });
  check("sigmoid", {N(4, 3)}, [](Tape<double>&, Vs x) { return sigmoid(x[0]); });
  check("softplus", {N(4, 3)}, [](Tape<double>&, Vs x) { return softplus(x[0]); });
  check("square", {N(4, 3)}, [](Tape<double>&, Vs x) { return square(x[0]); });
  check("sqrt", {P(4, 3)}, [](Tape<double>&, Vs x) { return sqrt(x[0]); });
  check("abs", {away_from_zero_input(4, 3)}, [](Tape<double>&, Vs x) { return abs(x[0]); });
  check("pow", {P(4, 3)}, [](Tape<double>&, Vs x) { return pow(x[0], 2.5); });
  check("clamp", {away_from_clamp_edges(4, 3)}, [](Tape<double>&, Vs x) { return clamp(x[0], -0.5, 0.5); });

  // reductions and shape
  check("sum", {N(4, 3)}, [](Tape<double>&, Vs x) { return sum(x[0]); });
  check("sum[rows]", {N(4, 3)}, [](Tape<double>&, Vs x) { return sum(x[0], Dim::Rows); });
  check("sum[cols]", {N(4, 3)}, [](Tape<double>&, Vs x) { return sum(x[0], Dim::Cols); });
  check("mean", {N(4, 3)}, [](Tape<double>&, Vs x) { return mean(x[0]); });
  check("mean[rows]", {N(4, 3)}, [](Tape<double>&, Vs x) { return mean(x[0], Dim::Rows); });
  check("mean[cols]", {N(4, 3)}, [](Tape<double>&, Vs x) { return mean(x[0], Dim::Cols); });
  check("concat[rows]", {N(2, 3), N(4, 3)}, [](Tape<double>&, Vs x) { return concat(x, Dim::Rows); });
  check("concat[cols]", {N(3, 2), N(3, 1), N(3, 4)}, [](Tape<double>&, Vs x) { return concat(x, Dim::Cols); });
  check("slice", {N(5, 4)}, [](Tape<double>&, Vs x) { return slice(x[0], 1, 2, 3, 2); });

  // probability and losses
  check("gaussian_log_prob", {N(5, 3), N(5, 3), uniform_input(1, 3, -1, 0.5)},
      [](Tape<double>&, Vs x) { return gaussian_log_prob(x[0], x[1], x[2]); });
  check("gaussian_log_prob[per-row std]", {N(5, 3), N(5, 3), uniform_input(5, 3, -1, 0.5)},
      [](Tape<double>&, Vs x) { return gaussian_log_prob(x[0], x[1], x[2]); });
  check("gaussian_entropy", {N(2, 3)}, [](Tape<double>&, Vs x) { return gaussian_entropy(x[0]); });
  check("mse", {N(5, 3), N(5, 3)}, [](Tape<double>&, Vs x) { return mse(x[0], x[1]); });
  check("mse[row]", {N(5, 3), N(1, 3)}, [](Tape<double>&, Vs x) { return mse(x[0], x[1]); });

  // guarded solves: the plain branch on well-conditioned inputs ...
  const InputSpec spd = symmetric_input({3.0, 1.5, 0.7, 0.4});
  check("solve_spd", {spd, N(4, 2)}, [](Tape<double>&, Vs x) { return solve_spd(x[0], x[1]); });
  check("solve_spd[asymmetric M]", {N(4, 4), N(4, 2)}, [](Tape<double>&, Vs x) {
    Tape<double>& t = x[0].tape();
    return solve_spd(add(x[0], t.constant(8.0 * Matrix<double>::Identity(4, 4))), x[1]);
  });
  check("inverse_spd", {spd}, [](Tape<double>&, Vs x) { return inverse_spd(x[0]); });
  check("logdet_spd", {spd}, [](Tape<double>&, Vs x) { return logdet_spd(x[0]); });
  check("solve", {N(4, 4), N(4, 2)}, [](Tape<double>&, Vs x) {
    Tape<double>& t = x[0].tape();
    return solve(add(x[0], t.constant(4.0 * Matrix<double>::Identity(4, 4))), x[1]);
  });
  check("inverse", {N(3, 3)}, [](Tape<double>&, Vs x) {
    Tape<double>& t = x[0].tape();
    return inverse(add(x[0], t.constant(4.0 * Matrix<double>::Identity(3, 3))));
  });
  // ... and the regularised branch on near-singular and indefinite ones.
  const InputSpec near_singular = symmetric_input({2.0, 1.0, 0.5, 1e-5});
  const InputSpec indefinite = symmetric_input({2.0, 1.0, 0.5, -0.3});
  check("solve_spd[guarded]", {near_singular, N(4, 2)},
      [](Tape<double>& t, Vs x) { return guarded(t, [&] { return solve_spd(x[0], x[1]); }); });
  check("solve_spd[indefinite]", {indefinite, N(4, 2)},
      [](Tape<double>& t, Vs x) { return guarded(t, [&] { return solve_spd(x[0], x[1]); }); });
  check("inverse_spd[guarded]", {near_singular},
      [](Tape<double>& t, Vs x) { return guarded(t, [&] { return inverse_spd(x[0]); }); });
  check("logdet_spd[guarded]", {near_singular},
      [](Tape<double>& t, Vs x) { return guarded(t, [&] { return logdet_spd(x[0]); }); });
  check("solve[guarded]", {near_singular, N(4, 2)},
      [](Tape<double>& t, Vs x) { return guarded(t, [&] { return solve(x[0], x[1]); }); });
  check("inverse[guarded]", {near_singular},
      [](Tape<double>& t, Vs x) { return guarded(t, [&] { return inverse(x[0]); }); });
}

}  // namespace koop
