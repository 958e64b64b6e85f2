#include "koop/koopman/fit_mse.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "koop/tape/op_builder.hpp"
#include "koop/tape/products.hpp"

namespace koop::koopman {

template <class S>
Var<S> linear_fit_mse(Var<S> z, Var<S> z_next, Var<S> u, Var<S> a, Var<S> b, Var<S> mask) {
  OpBuilder<S> t(z);
  for (const Var<S>& v : {z, z_next, u, a, b}) t.check(v, "linear_fit_mse");
  const Index n = z.rows(), k = z.cols(), m = u.cols();
  if (z_next.rows() != n || z_next.cols() != k || u.rows() != n || a.rows() != k || a.cols() != k ||
      b.rows() != k || b.cols() != m)
    throw Error(fmt::format("linear_fit_mse: z {}x{}, z' {}x{}, u {}x{}, A {}x{}, B {}x{} do not fit together", n, k,
                            z_next.rows(), z_next.cols(), u.rows(), m, a.rows(), a.cols(), b.rows(), b.cols()));
  const bool masked = mask.valid();
  if (masked) {
    t.check(mask, "linear_fit_mse");
    if (mask.rows() != n || mask.cols() != 1)
      throw Error(fmt::format("linear_fit_mse: the mask is {}x{}, the batch has {} rows", mask.rows(), mask.cols(), n));
    if (t.needs(mask)) throw Error("linear_fit_mse: the mask must be a constant");
  }
  // d = z' - (z A^T + u B^T), kept for the backward pass.
  MatMap<S> d(t.scratch(n * k), n, k);
  product_into(d, t.val(z), t.val(a).transpose());
  product_into(d, t.val(u), t.val(b).transpose(), Accumulate::Add);
  d = t.val(z_next) - d;
  S rows = static_cast<S>(n), sum_sq = 0;
  if (masked) {
    const ConstMatMap<S> w = t.val(mask);
    rows = std::max(S(1), w.sum());
    sum_sq = (d.rowwise().squaredNorm().array() * w.col(0).array()).sum();
  } else {
    sum_sq = d.squaredNorm();
  }
  const S scale = S(1) / (rows * static_cast<S>(k));
  Var<S> y = masked ? t.make("linear_fit_mse", 1, 1, {z, z_next, u, a, b, mask})
                    : t.make("linear_fit_mse", 1, 1, {z, z_next, u, a, b});
  t.out(y)(0, 0) = sum_sq * scale;
  const ConstMatMap<S> residual(d.data(), n, k);
  return t.rule(y, [z, z_next, u, a, b, mask, y, residual, scale](OpBuilder<S>& t) {
    // The adjoint of the prediction z A^T + u B^T is -2 scale w d (rows weighted by the mask): one N x k matrix g
    // that every input's adjoint is a product with.
    MatMap<S> g(t.scratch(residual.size()), residual.rows(), residual.cols());
    g = (S(2) * scale * t.adj(y)(0, 0)) * residual;
    if (mask.valid()) g.array().colwise() *= t.val(mask).col(0).array();
    if (t.needs(z_next)) t.adj(z_next) += g;
    if (t.needs(z)) product_into(t.adj(z), g, t.val(a), Accumulate::Subtract);
    if (t.needs(u)) product_into(t.adj(u), g, t.val(b), Accumulate::Subtract);
    if (t.needs(a)) product_into(t.adj(a), g.transpose(), t.val(z), Accumulate::Subtract);
    if (t.needs(b)) product_into(t.adj(b), g.transpose(), t.val(u), Accumulate::Subtract);
  });
}

template Var<float> linear_fit_mse<float>(Var<float>, Var<float>, Var<float>, Var<float>, Var<float>, Var<float>);
template Var<double> linear_fit_mse<double>(Var<double>, Var<double>, Var<double>, Var<double>, Var<double>,
                                            Var<double>);

}  // namespace koop::koopman
