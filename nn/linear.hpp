#pragma once
// A dense layer and a multi-layer perceptron, on the tape and on a tape-free inference path.

#include <string>
#include <vector>

#include "koop/nn/activation.hpp"
#include "koop/nn/init.hpp"

namespace koop::nn {

/// Pointers to the parameters of a module, in a fixed order. Modules must not move once these are taken.
template <class S>
using ParamList = std::vector<Param<S>*>;

/// y = x W + b for a batch x of N x in rows.
template <class S>
class Linear {
 public:
  struct Def {
    Index in = 0;
    Index out = 0;
    Init init = Init::Orthogonal;
    double gain = 1.0;  ///< for Orthogonal and Xavier
    bool bias = true;
  };

  Linear() = default;
  /// A layer whose parameters are named `name`.weight and `name`.bias.
  Linear(const std::string& name, const Def& def, Rng& rng);

  /// The layer on the tape: N x in -> N x out.
  Var<S> operator()(Tape<S>& t, Var<S> x);
  /// The layer without a tape: y = x W + b (y must be N x out; no allocation).
  void infer(const Eigen::Ref<const Matrix<S>>& x, Eigen::Ref<Matrix<S>> y) const;
  /// The same for one input of in() values into out() values (y must not alias x; no size checks): from 256 inputs
  /// on, each output is the dot product of x with one column of W, taken in turn, so W is read as one contiguous
  /// stream. Its last bits may differ from a batch's row (another summation order).
  void infer_one(const S* x, S* y) const;
  /// Appends this layer's parameters.
  void collect(ParamList<S>& out);

  Index in() const { return weight.rows(); }
  Index out() const { return weight.cols(); }

  Param<S> weight;  ///< in x out
  Param<S> bias;    ///< 1 x out (0 x 0 without bias)
};

/// Linear layers with an activation between them (and optionally after the last).
template <class S>
class Mlp {
 public:
  struct Def {
    std::vector<Index> widths;  ///< input, hidden..., output
    Activation hidden = Activation::Tanh;
    Activation output = Activation::Identity;
    Init init = Init::Orthogonal;
    double hidden_gain = 1.4142135623730951;  ///< sqrt(2), as for tanh/relu nets in PPO practice
    double output_gain = 1.0;

    /// widths = {in, hidden..., out}, with the given hidden activation and output-layer gain.
    static Def layers(Index in, const std::vector<Index>& hidden, Index out, Activation act = Activation::Tanh,
                      double out_gain = 1.0) {
      Def d;
      d.widths.push_back(in);
      d.widths.insert(d.widths.end(), hidden.begin(), hidden.end());
      d.widths.push_back(out);
      d.hidden = act;
      d.output_gain = out_gain;
      return d;
    }
  };

  /// Reusable buffers for infer(); sized on first use for a batch size, then allocation-free.
  struct Workspace {
    std::vector<Matrix<S>> h;
  };

  Mlp() = default;
  /// A network whose layers are named `name`.0, `name`.1, ...
  Mlp(const std::string& name, const Def& def, Rng& rng);

  /// The network on the tape.
  Var<S> operator()(Tape<S>& t, Var<S> x);
  /// The network without a tape; the result lives in the workspace until its next use.
  const Matrix<S>& infer(const Eigen::Ref<const Matrix<S>>& x, Workspace& ws) const;
  /// Appends every layer's parameters.
  void collect(ParamList<S>& out);

  Index in() const { return layers.front().in(); }
  Index out() const { return layers.back().out(); }

  std::vector<Linear<S>> layers;
  Activation hidden = Activation::Tanh;
  Activation output = Activation::Identity;
};

}  // namespace koop::nn
