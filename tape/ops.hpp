#pragma once
// The op set of the tape. Each op computes its value and registers a backward rule that adds the local
// partials into its inputs' adjoints; the rules are in ops_*.cpp (written with tape/op_builder.hpp). Batches are
// N x n (one row per sample).
//
// Binary elementwise ops broadcast like NumPy in two dimensions: each operand's rows (cols) either match the
// result's or are 1. So a 1 x n bias adds to every row, an N x 1 column scales every column, a 1 x 1 scales all.
// One operand at most may stretch: an N x 1 against a 1 x M (an outer sum or product, what a column of predictions
// against a row of targets gives by mistake) is refused; spell it out with broadcast_to.

#include <initializer_list>
#include <type_traits>
#include <vector>

#include "koop/tape/tape.hpp"

namespace koop {

/// Axis a reduction collapses: Rows sums down the rows (N x n -> 1 x n), Cols across the columns (N x n -> N x 1).
enum class Dim { Rows, Cols };

/// A scalar argument of an op; excluded from template deduction so that `x * 2` works for any Var<S>.
template <class S>
using Same = std::type_identity_t<S>;

// ----- linear algebra -----
/// Matrix product a b.
template <class S> Var<S> matmul(Var<S> a, Var<S> b);
/// x W + b, with x N x in, W in x out and b 1 x out broadcast over rows (one node: a dense layer).
template <class S> Var<S> affine(Var<S> x, Var<S> w, Var<S> b);
/// tanh(x W + b) as one node (a tanh layer): the values and gradients of tanh(affine(x, w, b)), bit for bit.
template <class S> Var<S> affine_tanh(Var<S> x, Var<S> w, Var<S> b);
/// Transpose.
template <class S> Var<S> transpose(Var<S> x);
/// (M + M^T) / 2.
template <class S> Var<S> symmetrize(Var<S> m);
/// A k-vector (k x 1 or 1 x k) to a k x k diagonal matrix.
template <class S> Var<S> diag(Var<S> v);
/// The diagonal of a square matrix as a k x 1 column.
template <class S> Var<S> diag_part(Var<S> m);

// ----- guarded solves (tape/ops_solve.cpp): M is symmetrised; see GuardConfig -----
/// X = sym(M)^-1 Y for symmetric positive definite M, regularised with lambda*I when M is indefinite,
/// singular or ill-conditioned; the adjoints leaving the node are clipped to guard().clip_norm.
template <class S> Var<S> solve_spd(Var<S> m, Var<S> y);
/// sym(M)^-1, guarded as solve_spd.
template <class S> Var<S> inverse_spd(Var<S> m);
/// log det sym(M) (1 x 1), guarded as solve_spd.
template <class S> Var<S> logdet_spd(Var<S> m);
/// X = M^-1 Y for a general square M (partial-pivot LU), regularised with lambda*I when M is (near) singular.
template <class S> Var<S> solve(Var<S> m, Var<S> y);
/// M^-1 for a general square M, guarded as solve.
template <class S> Var<S> inverse(Var<S> m);

// ----- elementwise binary, with broadcasting -----
/// a + b.
template <class S> Var<S> add(Var<S> a, Var<S> b);
/// a - b.
template <class S> Var<S> sub(Var<S> a, Var<S> b);
/// Elementwise a * b.
template <class S> Var<S> mul(Var<S> a, Var<S> b);
/// Elementwise a / b.
template <class S> Var<S> div(Var<S> a, Var<S> b);
/// s - x for a scalar s (one node, "rsub").
template <class S> Var<S> sub(Same<S> s, Var<S> x);
/// s / x elementwise for a scalar s (one node, "rdiv").
template <class S> Var<S> div(Same<S> s, Var<S> x);
/// Elementwise minimum; at ties the gradient goes to a.
template <class S> Var<S> minimum(Var<S> a, Var<S> b);
/// Elementwise maximum; at ties the gradient goes to a.
template <class S> Var<S> maximum(Var<S> a, Var<S> b);

// ----- elementwise unary -----
/// s x.
template <class S> Var<S> scale(Var<S> x, Same<S> s);
/// x + s.
template <class S> Var<S> shift(Var<S> x, Same<S> s);
/// -x.
template <class S> Var<S> neg(Var<S> x);
/// e^x.
template <class S> Var<S> exp(Var<S> x);
/// Natural logarithm.
template <class S> Var<S> log(Var<S> x);
/// tanh x.
template <class S> Var<S> tanh(Var<S> x);
/// sin x.
template <class S> Var<S> sin(Var<S> x);
/// cos x.
template <class S> Var<S> cos(Var<S> x);
/// max(x, 0); gradient 0 at 0.
template <class S> Var<S> relu(Var<S> x);
/// x for x > 0, alpha (e^x - 1) otherwise.
template <class S> Var<S> elu(Var<S> x, Same<S> alpha = 1);
/// 1 / (1 + e^-x).
template <class S> Var<S> sigmoid(Var<S> x);
/// log(1 + e^x), computed without overflow.
template <class S> Var<S> softplus(Var<S> x);
/// x^2.
template <class S> Var<S> square(Var<S> x);
/// Square root.
template <class S> Var<S> sqrt(Var<S> x);
/// |x|; gradient 0 at 0.
template <class S> Var<S> abs(Var<S> x);
/// x^p for a constant exponent p.
template <class S> Var<S> pow(Var<S> x, Same<S> p);
/// x limited to [lo, hi]; gradient 0 outside.
template <class S> Var<S> clamp(Var<S> x, Same<S> lo, Same<S> hi);
/// The value of x with no gradient flowing back (stop-gradient).
template <class S> Var<S> detach(Var<S> x);

// ----- reductions and shape -----
/// Sum of all elements (1 x 1).
template <class S> Var<S> sum(Var<S> x);
/// Sum along one axis.
template <class S> Var<S> sum(Var<S> x, Dim d);
/// Mean of all elements (1 x 1).
template <class S> Var<S> mean(Var<S> x);
/// Mean along one axis.
template <class S> Var<S> mean(Var<S> x, Dim d);
/// Stacks the parts along an axis: Dim::Rows stacks vertically (equal cols), Dim::Cols side by side (equal rows).
template <class S> Var<S> concat(const std::vector<Var<S>>& parts, Dim d);
/// concat() with the parts listed inline: concat({a, b}, Dim::Cols).
template <class S> Var<S> concat(std::initializer_list<Var<S>> parts, Dim d);
/// The rows x cols block of x starting at (row, col).
template <class S> Var<S> slice(Var<S> x, Index row, Index col, Index rows, Index cols);
/// x repeated to rows x cols: each of its dimensions equals the target's or is 1 (an explicit broadcast).
template <class S> Var<S> broadcast_to(Var<S> x, Index rows, Index cols);

// ----- probability and losses -----
/// Log-density of x under a diagonal Gaussian, one value per row (N x 1). mean N x m; log_std 1 x m or N x m.
template <class S> Var<S> gaussian_log_prob(Var<S> x, Var<S> mean, Var<S> log_std);
/// Entropy of a diagonal Gaussian, one value per row of log_std (rows x 1).
template <class S> Var<S> gaussian_entropy(Var<S> log_std);
/// Mean squared error mean((a - b)^2) over all elements (1 x 1). One of a and b may broadcast to the other's shape
/// as in sub; an N x 1 against a 1 x N (both stretching) is refused.
template <class S> Var<S> mse(Var<S> a, Var<S> b);

// ----- operators: a b and a / b are elementwise (matmul is spelled out); scalars may stand on either side -----
/// a + b with broadcasting.
template <class S> Var<S> operator+(Var<S> a, Var<S> b) { return add(a, b); }
/// a - b with broadcasting.
template <class S> Var<S> operator-(Var<S> a, Var<S> b) { return sub(a, b); }
/// Elementwise a * b with broadcasting.
template <class S> Var<S> operator*(Var<S> a, Var<S> b) { return mul(a, b); }
/// Elementwise a / b with broadcasting.
template <class S> Var<S> operator/(Var<S> a, Var<S> b) { return div(a, b); }
/// -a.
template <class S> Var<S> operator-(Var<S> a) { return neg(a); }
/// a + s.
template <class S> Var<S> operator+(Var<S> a, Same<S> s) { return shift(a, s); }
/// s + a.
template <class S> Var<S> operator+(Same<S> s, Var<S> a) { return shift(a, s); }
/// a - s.
template <class S> Var<S> operator-(Var<S> a, Same<S> s) { return shift(a, -s); }
/// s - a.
template <class S> Var<S> operator-(Same<S> s, Var<S> a) { return sub(s, a); }
/// a s.
template <class S> Var<S> operator*(Var<S> a, Same<S> s) { return scale(a, s); }
/// s a.
template <class S> Var<S> operator*(Same<S> s, Var<S> a) { return scale(a, s); }
/// a / s, as a (1 / s).
template <class S> Var<S> operator/(Var<S> a, Same<S> s) { return scale(a, S(1) / s); }
/// s / a elementwise.
template <class S> Var<S> operator/(Same<S> s, Var<S> a) { return div(s, a); }
/// a = a + b.
template <class S> Var<S>& operator+=(Var<S>& a, Var<S> b) { return a = add(a, b); }
/// a = a - b.
template <class S> Var<S>& operator-=(Var<S>& a, Var<S> b) { return a = sub(a, b); }
/// a = a * b elementwise.
template <class S> Var<S>& operator*=(Var<S>& a, Var<S> b) { return a = mul(a, b); }
/// a = a / b elementwise.
template <class S> Var<S>& operator/=(Var<S>& a, Var<S> b) { return a = div(a, b); }
/// a = a + s.
template <class S> Var<S>& operator+=(Var<S>& a, Same<S> s) { return a = shift(a, s); }
/// a = a - s.
template <class S> Var<S>& operator-=(Var<S>& a, Same<S> s) { return a = shift(a, -s); }
/// a = a s.
template <class S> Var<S>& operator*=(Var<S>& a, Same<S> s) { return a = scale(a, s); }
/// a = a / s, as a (1 / s).
template <class S> Var<S>& operator/=(Var<S>& a, Same<S> s) { return a = scale(a, S(1) / s); }

}  // namespace koop
