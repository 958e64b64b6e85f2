#pragma once
// Activations, on the tape and on plain Eigen arrays for the inference path (the two must agree).

#include <string>
#include <string_view>

#include "koop/tape/ops.hpp"

namespace koop::nn {

enum class Activation { Identity, Tanh, Relu, Elu, Sigmoid, Softplus };

/// The activation called `name` ("identity", "tanh", "relu", "elu", "sigmoid", "softplus"); throws koop::Error.
Activation activation_from_name(std::string_view name);
/// The name of an activation.
std::string activation_name(Activation a);

/// a(x) on the tape.
template <class S>
Var<S> activate(Activation a, Var<S> x) {
  switch (a) {
    case Activation::Identity: return x;
    case Activation::Tanh: return tanh(x);
    case Activation::Relu: return relu(x);
    case Activation::Elu: return elu(x);
    case Activation::Sigmoid: return sigmoid(x);
    case Activation::Softplus: return softplus(x);
  }
  return x;
}

/// a(x) in place on a plain matrix, with the same formulas as the tape ops.
template <class S, class M>
void activate_in_place(Activation a, M&& x) {
  auto X = x.array();
  switch (a) {
    case Activation::Identity: break;
    case Activation::Tanh: X = X.tanh(); break;
    case Activation::Relu: X = X.max(S(0)); break;
    case Activation::Elu: X = (X > S(0)).select(X, X.exp() - S(1)); break;
    case Activation::Sigmoid: X = S(1) / (S(1) + (-X).exp()); break;
    case Activation::Softplus: X = X.max(S(0)) + (-X.abs()).exp().log1p(); break;
  }
}

}  // namespace koop::nn
