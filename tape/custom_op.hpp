#pragma once
// Adding an op from outside the library: a forward lambda that fills the output from the inputs, and a
// backward lambda that adds the inputs' adjoints given the output's. Both see the node through an OpContext,
// whose views check every size and index in every build (tape/op_view.hpp): a forward that writes a result of the
// wrong shape throws koop::Error naming the op instead of writing past the node.
//
//   Var<double> y = custom_op(t, "cube", {x}, x.rows(), x.cols(),
//       [](OpContext<double>& c) { c.out() = c.in(0).array().cube(); },
//       [](OpContext<double>& c) { c.grad_in(0).array() += 3 * c.in(0).array().square() * c.grad_out().array(); });
//
// custom_op records its node through OpBuilder (tape/op_builder.hpp), as the library's own ops do.

#include <cstdint>
#include <initializer_list>
#include <limits>
#include <utility>

#include "koop/tape/op_builder.hpp"
#include "koop/tape/op_view.hpp"

namespace koop {

namespace detail {
/// Throws koop::Error: `op`: input i requested of an op with n inputs.
[[noreturn]] void throw_input_error(const char* op, std::uint32_t i, std::uint32_t n);
/// Throws koop::Error: `op`: negative output shape.
[[noreturn]] void throw_custom_shape_error(const char* op, Index rows, Index cols);
}  // namespace detail

/// What a custom op's forward and backward lambdas see of their node.
template <class S>
class OpContext {
 public:
  /// The context of node y, recorded by builder b.
  OpContext(const OpBuilder<S>& b, Var<S> y) : b_(b), y_(y), op_(b.op_name(y)) {}
  /// Number of inputs.
  std::uint32_t inputs() const { return b_.num_inputs(y_); }
  /// Value of input i.
  ReadView<S> in(std::uint32_t i) const { return ReadView<S>(b_.val(input(i)), {op_, "input", to_int(i)}); }
  /// The output, to write in forward.
  WriteView<S> out() { return WriteView<S>(b_.out(y_), {op_, "output", -1}); }
  /// The output's value, to read (in backward, say).
  ReadView<S> out_value() const { return ReadView<S>(b_.val(y_), {op_, "output", -1}); }
  /// The output's adjoint (backward only).
  ReadView<S> grad_out() const {
    MatMap<S> g = b_.adj(y_);
    return ReadView<S>(ConstMatMap<S>(g.data(), g.rows(), g.cols()), {op_, "output adjoint", -1});
  }
  /// Whether input i needs an adjoint.
  bool needs(std::uint32_t i) const { return b_.needs(input(i)); }
  /// Adjoint of input i, to add into (backward only; check needs(i) first to skip work).
  WriteView<S> grad_in(std::uint32_t i) { return WriteView<S>(b_.adj(input(i)), {op_, "input adjoint", to_int(i)}); }
  /// The op's name.
  const char* name() const { return op_; }
  /// The builder, for arena scratch storage and the guard settings and counters.
  const OpBuilder<S>& builder() const { return b_; }
  /// The tape.
  Tape<S>& tape() const { return b_.tape(); }

 private:
  static int to_int(std::uint32_t i) { return static_cast<int>(i); }
  Var<S> input(std::uint32_t i) const {
    if (i >= inputs()) detail::throw_input_error(op_, i, inputs());
    return b_.input(y_, i);
  }
  OpBuilder<S> b_;
  Var<S> y_;
  const char* op_;
};

/// Records a user-defined op with a rows x cols output. `name` is copied; the lambdas receive an OpContext<S>&.
/// The output starts as NaN, so an element the forward does not write is visible (anomaly mode names the op).
template <class S, class Forward, class Backward>
Var<S> custom_op(Tape<S>& t, const char* name, std::initializer_list<Var<S>> inputs, Index rows, Index cols,
                 Forward&& forward, Backward&& backward) {
  if (rows < 0 || cols < 0) detail::throw_custom_shape_error(name, rows, cols);
  OpBuilder<S> b(t);
  Var<S> y = b.make(b.intern(name), rows, cols, inputs);
  b.out(y).setConstant(std::numeric_limits<S>::quiet_NaN());  // an element forward leaves unwritten shows up
  OpContext<S> ctx(b, y);
  forward(ctx);
  return b.rule(y, [y, bw = std::forward<Backward>(backward)](OpBuilder<S>& builder) mutable {
    OpContext<S> c(builder, y);
    bw(c);
  });
}

}  // namespace koop
