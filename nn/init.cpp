#include "koop/nn/init.hpp"

#include <Eigen/QR>

#include <cmath>

namespace koop::nn {

template <class S>
Matrix<S> orthogonal(Index rows, Index cols, double gain, Rng& rng) {
  const bool tall = rows >= cols;
  Matrix<double> g = rng.normal_matrix<double>(tall ? rows : cols, tall ? cols : rows);
  Eigen::HouseholderQR<Matrix<double>> qr(g);
  Matrix<double> q = qr.householderQ() * Matrix<double>::Identity(g.rows(), g.cols());
  // Multiply each column by the sign of R's diagonal so the result is uniformly distributed.
  const Matrix<double>& r = qr.matrixQR();
  for (Index j = 0; j < q.cols(); ++j)
    if (r(j, j) < 0) q.col(j) *= -1;
  if (!tall) q.transposeInPlace();
  return (gain * q).template cast<S>();
}

template <class S>
Matrix<S> xavier_uniform(Index rows, Index cols, double gain, Rng& rng) {
  const double a = gain * std::sqrt(6.0 / static_cast<double>(rows + cols));
  return rng.uniform_matrix<S>(rows, cols, -a, a);
}

template Matrix<float> orthogonal<float>(Index, Index, double, Rng&);
template Matrix<double> orthogonal<double>(Index, Index, double, Rng&);
template Matrix<float> xavier_uniform<float>(Index, Index, double, Rng&);
template Matrix<double> xavier_uniform<double>(Index, Index, double, Rng&);

}  // namespace koop::nn
