#pragma once
// Adding an op from outside the library: a forward lambda that fills the output from the inputs, and a
// backward lambda that adds the inputs' adjoints given the output's. Both see the node through an OpContext.
//
//   Var<double> y = custom_op<double>(t, "cube", {x}, rows, cols,
//       [](OpContext<double>& c) { c.out() = c.in(0).array().cube().matrix(); },
//       [](OpContext<double>& c) { c.grad_in(0).array() += 3 * c.in(0).array().square() * c.grad_out().array(); });

#include <utility>

#include "tape/tape.hpp"

namespace koop {

/// What a custom op's forward and backward lambdas see of their node.
template <class S>
class OpContext {
 public:
  OpContext(Tape<S>& t, Var<S> y) : tape_(t), y_(y) {}
  /// Number of inputs.
  std::uint32_t inputs() const { return tape_.node(y_).num_inputs; }
  /// Value of input i.
  ConstMatMap<S> in(std::uint32_t i) const { return tape_.val(input(i)); }
  /// The output value (writable in forward).
  MatMap<S> out() { return tape_.out(y_); }
  /// The output's adjoint (backward only).
  ConstMatMap<S> grad_out() {
    MatMap<S> g = tape_.adj(y_);
    return ConstMatMap<S>(g.data(), g.rows(), g.cols());
  }
  /// Whether input i needs an adjoint.
  bool needs(std::uint32_t i) const { return tape_.needs(input(i)); }
  /// Adjoint of input i, to add into (backward only; check needs(i) first to skip work).
  MatMap<S> grad_in(std::uint32_t i) { return tape_.adj(input(i)); }
  /// The tape, for scratch storage and guard counters.
  Tape<S>& tape() { return tape_; }

 private:
  Var<S> input(std::uint32_t i) const {
    if (i >= inputs()) throw Error("custom op: input index out of range");
    return tape_.input(y_, i);
  }
  Tape<S>& tape_;
  Var<S> y_;
};

/// Records a user-defined op with a rows x cols output. `name` is copied; the lambdas receive an OpContext<S>&.
template <class S, class Forward, class Backward>
Var<S> custom_op(Tape<S>& t, const char* name, std::initializer_list<Var<S>> inputs, Index rows, Index cols,
                 Forward&& forward, Backward&& backward) {
  if (rows < 0 || cols < 0) throw Error(std::string(name) + ": negative output shape");
  Var<S> y = t.make(t.intern(name), rows, cols, inputs);
  OpContext<S> ctx(t, y);
  forward(ctx);
  return t.rule(y, [y, bw = std::forward<Backward>(backward)](Tape<S>& tape) mutable {
    OpContext<S> c(tape, y);
    bw(c);
  });
}

}  // namespace koop
