#pragma once
// The op author's side of the tape. Every op records its node through an OpBuilder: the library's rule table
// (tape/ops_*.cpp), the fused Riccati node (koopman/riccati.cpp) and custom_op (tape/custom_op.hpp) alike. An op
// is its value and a closure adding the local partials into its inputs' adjoints:
//
//   template <class S>
//   Var<S> twice(Var<S> x) {
//     OpBuilder t(x);                                    // the builder of x's tape
//     Var<S> y = t.make("twice", x.rows(), x.cols(), {x});
//     t.out(y) = S(2) * t.val(x);                        // the value
//     return t.rule(y, [x, y](OpBuilder<S>& t) {         // runs in backward, only if y needs a gradient
//       t.add_adj(x, S(2) * t.adj(y));
//     });
//   }
//
// The maps handed out here are plain Eigen maps, unchecked in release builds: the rule table is trusted and hot.
// Code from outside the library should prefer custom_op, whose views check every write.

#include <cstdint>
#include <initializer_list>
#include <new>
#include <span>
#include <type_traits>
#include <utility>

#include "koop/tape/tape.hpp"

namespace koop {

/// Records nodes on a tape, reads their values, writes adjoints in backward rules, lends arena storage and the
/// guard settings and counters. Cheap to copy (one pointer); a backward rule receives one by reference.
template <class S>
class OpBuilder {
 public:
  /// The builder of tape t.
  explicit OpBuilder(Tape<S>& t) : t_(&t) {}
  /// The builder of the tape x lives on; throws koop::Error if x is empty.
  explicit OpBuilder(Var<S> x) : t_(&x.tape()) {}

  /// The tape being built.
  Tape<S>& tape() const { return *t_; }

  // ----- recording a node -----
  /// Records a rows x cols node whose value the caller fills through out(), after checking every input (`op`
  /// names the caller in errors and must live as long as the tape's generation: a literal, or intern()).
  Var<S> make(const char* op, Index rows, Index cols, std::span<const Var<S>> inputs);
  /// make() with the inputs listed inline.
  Var<S> make(const char* op, Index rows, Index cols, std::initializer_list<Var<S>> inputs) {
    return make(op, rows, cols, std::span<const Var<S>>(inputs.begin(), inputs.size()));
  }
  /// A rows x cols leaf without inputs whose value the caller fills through out().
  Var<S> leaf(Index rows, Index cols, bool requires_grad);
  /// Writable value of a node being computed.
  MatMap<S> out(Var<S> y) const {
    const detail::Node<S>& n = node(y);
    return MatMap<S>(n.value, n.rows, n.cols);
  }
  /// Registers the backward rule of y (only if y needs a gradient) and finishes y; returns y. The rule is called
  /// as backward(OpBuilder<S>&) and is destroyed when the tape is reset.
  template <class F>
  Var<S> rule(Var<S> y, F&& backward);
  /// Finishes a node that has no backward rule (anomaly mode checks its value here); returns y.
  Var<S> done(Var<S> y) const {
    if (t_->anomaly_) {
      const detail::Node<S>& n = node(y);
      if (!ConstMatMap<S>(n.value, n.rows, n.cols).allFinite()) t_->anomaly_forward(y.id_);
    }
    return y;
  }

  // ----- reading nodes -----
  /// Value of a node.
  ConstMatMap<S> val(Var<S> x) const {
    const detail::Node<S>& n = node(x);
    return ConstMatMap<S>(n.value, n.rows, n.cols);
  }
  /// Whether an adjoint must be computed for x.
  bool needs(Var<S> x) const { return node(x).needs_grad; }
  /// Number of inputs of node y.
  std::uint32_t num_inputs(Var<S> y) const { return node(y).num_inputs; }
  /// The i-th input of node y (i < num_inputs(y), unchecked).
  Var<S> input(Var<S> y, std::uint32_t i) const {
    return Var<S>(t_, t_->inputs_[node(y).first_input + i], t_->generation_);
  }
  /// Name of the op that made node y.
  const char* op_name(Var<S> y) const { return node(y).op; }
  /// Throws koop::Error if x is empty, from another tape or stale; `op` names the caller.
  void check(Var<S> x, const char* op) const { t_->check(x, op); }

  // ----- adjoints, in a backward rule -----
  /// Adjoint of a node, zeroed on first use in a backward pass; for partial updates (a block, a diagonal).
  MatMap<S> adj(Var<S> x) const;
  /// Adds the matrix expression e to x's adjoint; the first contribution of a backward pass is assigned instead,
  /// which spares the zeroing pass adj() makes (most adjoints have one contribution).
  template <class E>
  void add_adj(Var<S> x, const Eigen::MatrixBase<E>& e) const;

  // ----- storage and guards -----
  /// Arena storage for n scalars, 64-byte aligned, valid until reset() (e.g. a factorisation kept for backward).
  S* scratch(Index n) const { return static_cast<S*>(t_->values_.allocate(sizeof(S) * static_cast<std::size_t>(n))); }
  /// Copies `text` into the arena; the result lives until reset().
  const char* intern(const char* text) const;
  /// Guard settings of the tape.
  const GuardConfig& guard() const { return t_->guard_; }
  /// Guard counters of the tape, for guarded ops to update.
  GuardStats& guard_stats() const { return t_->stats_; }
  /// Records the regulariser a guarded op added to y (printed, and read by Var::guard_lambda()).
  void set_lambda(Var<S> y, double lambda) const { node(y).lambda = lambda; }

 private:
  detail::Node<S>& node(Var<S> x) const { return t_->nodes_[x.id_]; }
  Tape<S>* t_;
};

// ----- template members -----

template <class S>
template <class F>
Var<S> OpBuilder<S>::rule(Var<S> y, F&& backward) {
  using Fn = std::decay_t<F>;
  static_assert(alignof(Fn) <= 64, "backward closures must not need more than 64-byte alignment");
  static_assert(std::is_invocable_v<Fn&, OpBuilder<S>&>, "a backward rule is called as rule(OpBuilder<S>&)");
  detail::Node<S>& n = node(y);
  if (n.needs_grad) {
    void* mem = t_->closures_.allocate(sizeof(Fn), alignof(Fn));
    typename Tape<S>::Rule r;
    r.self = new (mem) Fn(std::forward<F>(backward));
    r.invoke = [](void* self, OpBuilder<S>& t) { (*static_cast<Fn*>(self))(t); };
    r.destroy = nullptr;
    if constexpr (!std::is_trivially_destructible_v<Fn>) r.destroy = [](void* self) { static_cast<Fn*>(self)->~Fn(); };
    n.rule = static_cast<std::uint32_t>(t_->rules_.size());
    t_->rules_.push_back(r);
  }
  return done(y);
}

template <class S>
template <class E>
void OpBuilder<S>::add_adj(Var<S> x, const Eigen::MatrixBase<E>& e) const {
  detail::Node<S>& n = node(x);
  if (!n.grad) n.grad = scratch(n.rows * n.cols);
  MatMap<S> g(n.grad, n.rows, n.cols);
  if (n.grad_live) {
    g.noalias() += e;
  } else {
    g.noalias() = e;
    n.grad_live = true;
  }
}

extern template class OpBuilder<float>;
extern template class OpBuilder<double>;

}  // namespace koop
