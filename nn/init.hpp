#pragma once
// Weight initialisers. Weights are in x out (a layer computes x W + b for a batch x of N x in rows).

#include "koop/core/rng.hpp"
#include "koop/tape/tape.hpp"

namespace koop::nn {

/// How a layer's weights are drawn.
enum class Init {
  Orthogonal,  ///< orthogonal columns (or rows), scaled by the gain; biases 0
  Xavier,      ///< U(-a, a), a = gain * sqrt(6 / (in + out)); biases 0
  Uniform,     ///< U(-1/sqrt(in), 1/sqrt(in)) for weights and biases
};

/// A rows x cols matrix with orthonormal columns (rows >= cols) or rows (rows < cols), times gain.
template <class S>
Matrix<S> orthogonal(Index rows, Index cols, double gain, Rng& rng);
/// A rows x cols matrix drawn U(-a, a) with a = gain * sqrt(6 / (rows + cols)).
template <class S>
Matrix<S> xavier_uniform(Index rows, Index cols, double gain, Rng& rng);

}  // namespace koop::nn
