#pragma once
// The reverse-mode tape: one node per matrix, nodes recorded in creation order (a topological order), storage
// from an arena that reset() rewinds. See DESIGN.md section 3 and tape/README.md.

#include "core/eigen.hpp"

#include <cstdint>
#include <initializer_list>
#include <iosfwd>
#include <new>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "tape/arena.hpp"
#include "core/error.hpp"

namespace koop {

using Index = Eigen::Index;
template <class S>
using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <class S>
using MatMap = Eigen::Map<Matrix<S>, Eigen::AlignedMax>;
template <class S>
using ConstMatMap = Eigen::Map<const Matrix<S>, Eigen::AlignedMax>;

template <class S>
class Tape;

/// A trainable matrix living outside any tape. Using it on a tape makes a leaf whose adjoint is added into
/// `grad`; gradients accumulate over backward passes until zero_grad(), as in PyTorch.
template <class S>
struct Param {
  std::string name;
  Matrix<S> value;
  Matrix<S> grad;
  bool requires_grad = true;
  /// Bumped by anything that changes `value` (optimisers, loaders), so caches built from it can tell they are stale.
  std::uint64_t version = 0;

  Param() = default;
  /// Creates a parameter with the given name and initial value, and a zero gradient.
  Param(std::string param_name, Matrix<S> init)
      : name(std::move(param_name)), value(std::move(init)), grad(Matrix<S>::Zero(value.rows(), value.cols())) {}

  /// Sets the accumulated gradient to zero.
  void zero_grad() { grad.setZero(); }
  /// Records that `value` changed.
  void touch() { ++version; }
  Index rows() const { return value.rows(); }
  Index cols() const { return value.cols(); }
};

/// A handle to one node of a tape. Cheap to copy; becomes stale (and throws on use) after the tape is reset.
template <class S>
class Var {
 public:
  Var() = default;

  /// Number of rows of the node's value.
  Index rows() const;
  /// Number of columns of the node's value.
  Index cols() const;
  /// The node's value.
  ConstMatMap<S> value() const;
  /// The node's adjoint after backward(); zero where backward did not reach it.
  ConstMatMap<S> grad() const;
  /// The value of a 1x1 node as a scalar.
  S item() const;
  /// Whether gradients flow through this node.
  bool requires_grad() const;
  /// The tape this node lives on.
  Tape<S>& tape() const;
  /// Position of the node on its tape.
  std::uint32_t id() const { return id_; }
  /// True if the handle refers to a node of the tape's current generation.
  bool valid() const;
  /// True if both handles refer to the same live node.
  bool is(const Var& other) const { return valid() && tape_ == other.tape_ && id_ == other.id_ && gen_ == other.gen_; }

 private:
  friend class Tape<S>;
  Var(Tape<S>* t, std::uint32_t id, std::uint32_t gen) : tape_(t), id_(id), gen_(gen) {}
  Tape<S>* tape_ = nullptr;
  std::uint32_t id_ = 0;
  std::uint32_t gen_ = 0;
};

/// Settings for guarded solves and inverses (see tape/ops_solve.cpp).
struct GuardConfig {
  /// Condition estimate above which a solve is regularised with lambda*I.
  double max_condition = 1e12;
  /// Frobenius-norm bound on each adjoint leaving a guarded node; larger adjoints are scaled down.
  double clip_norm = 1e6;
  /// Regularisation attempts before the last-resort lambda that makes any symmetric matrix definite.
  int max_tries = 8;
  bool operator==(const GuardConfig&) const = default;
};

/// Counters of guard events, kept across reset() until reset_guard_stats().
struct GuardStats {
  std::uint64_t solves = 0;       ///< guarded factorisations performed
  std::uint64_t regularized = 0;  ///< factorisations that needed lambda*I
  std::uint64_t clipped = 0;      ///< adjoints scaled down to clip_norm
  std::uint64_t non_finite = 0;   ///< non-finite values or adjoints met (adjoints are zeroed)
  double max_lambda = 0;          ///< largest lambda added
  double last_lambda = 0;         ///< lambda of the most recent guarded factorisation (0 if none)
  /// Total of the event counters (regularised + clipped + non-finite).
  std::uint64_t events() const { return regularized + clipped + non_finite; }
};

/// What a node stores; op authors reach it through Tape's accessors.
template <class S>
struct Node {
  S* value = nullptr;
  S* grad = nullptr;
  Index rows = 0;
  Index cols = 0;
  const char* op = "";
  Param<S>* param = nullptr;  // set on parameter leaves: value and grad alias the parameter's storage
  std::uint32_t first_input = 0;
  std::uint32_t num_inputs = 0;
  std::uint32_t rule = ~0u;  // index of the backward rule, or ~0u for none
  bool needs_grad = false;
  bool grad_live = false;  // adjoint written during the current backward pass
  double lambda = 0;       // regulariser added by a guarded op
};

/// Thrown by anomaly mode when an op produces a NaN or Inf.
class AnomalyError : public Error {
 public:
  using Error::Error;
};

/// A linear tape of matrix nodes for reverse-mode differentiation.
template <class S>
class Tape {
 public:
  using Scalar = S;

  Tape();
  ~Tape();
  Tape(const Tape&) = delete;
  Tape& operator=(const Tape&) = delete;

  // ----- recording -----
  /// A leaf holding a copy of `m`; no gradient flows into it.
  Var<S> constant(const Eigen::Ref<const Matrix<S>>& m);
  /// A leaf holding a copy of `m`; if requires_grad, its adjoint is readable through Var::grad().
  Var<S> leaf(const Eigen::Ref<const Matrix<S>>& m, bool requires_grad);
  /// A rows x cols leaf whose value the caller writes through out(); for ops that copy values in without a temporary.
  Var<S> leaf(Index rows, Index cols, bool requires_grad);
  /// A rows x cols constant filled with `v`.
  Var<S> filled(Index rows, Index cols, S v);
  /// A 1x1 constant.
  Var<S> scalar(S v) { return filled(1, 1, v); }
  /// A leaf that reads the parameter's value in place and adds its adjoint into p.grad during backward.
  Var<S> param(Param<S>& p);

  /// Seeds the 1x1 node y with 1 and walks the tape backwards.
  void backward(Var<S> y);
  /// Seeds y with `seed` (same shape as y) and walks the tape backwards.
  void backward(Var<S> y, const Eigen::Ref<const Matrix<S>>& seed);

  /// Forgets every node and rewinds the arena; handles made before become stale.
  void reset();

  // ----- state -----
  /// Number of nodes recorded since the last reset.
  std::size_t size() const { return nodes_.size(); }
  /// Incremented by every reset().
  std::uint32_t generation() const { return generation_; }
  /// A number no other tape of this process has.
  std::uint64_t uid() const { return uid_; }
  /// False inside a NoGrad scope.
  bool grad_enabled() const { return grad_enabled_; }
  /// Enables or disables gradient recording (prefer the NoGrad guard).
  void set_grad_enabled(bool on) { grad_enabled_ = on; }
  /// Turns anomaly mode on: every value and adjoint is checked and the first op making NaN/Inf throws AnomalyError.
  void set_anomaly(bool on) { anomaly_ = on; }
  /// Whether anomaly mode is on.
  bool anomaly() const { return anomaly_; }
  /// Guard settings, read by guarded ops when they run.
  GuardConfig& guard() { return guard_; }
  /// Guard event counters.
  const GuardStats& guard_stats() const { return stats_; }
  /// Sets the guard counters to zero.
  void reset_guard_stats() { stats_ = GuardStats{}; }
  /// Bytes the arenas hold from the heap.
  std::size_t reserved_bytes() const { return values_.reserved_bytes() + closures_.reserved_bytes(); }
  /// Writes one line per node: id, op, shape, inputs, parameter name, guard lambda.
  void print(std::ostream& os) const;
  /// The printout as a string.
  std::string to_string() const;

  // ----- for op authors: the rule table and custom ops are written with these -----
  /// Records a node of the given shape whose value the caller fills through out(); checks every input.
  Var<S> make(const char* op, Index rows, Index cols, std::span<const Var<S>> inputs);
  /// make() with the inputs listed inline.
  Var<S> make(const char* op, Index rows, Index cols, std::initializer_list<Var<S>> inputs) {
    return make(op, rows, cols, std::span<const Var<S>>(inputs.begin(), inputs.size()));
  }
  /// Writable value of a node being computed.
  MatMap<S> out(Var<S> y) { return map(nodes_[y.id_].value, y.id_); }
  /// Value of a node.
  ConstMatMap<S> val(Var<S> x) const {
    const Node<S>& n = nodes_[x.id_];
    return ConstMatMap<S>(n.value, n.rows, n.cols);
  }
  /// Adjoint of a node, zeroed on first use in a backward pass.
  MatMap<S> adj(Var<S> x);
  /// Adds the matrix expression e to x's adjoint; the first contribution of a backward pass is assigned instead, which
  /// spares the zeroing pass adj() makes (most adjoints have one contribution).
  template <class E>
  void add_adj(Var<S> x, const Eigen::MatrixBase<E>& e);
  /// Whether an adjoint must be computed for x.
  bool needs(Var<S> x) const { return nodes_[x.id_].needs_grad; }
  /// Registers the backward rule of y (only if y needs a gradient) and finishes it; returns y.
  template <class F>
  Var<S> rule(Var<S> y, F&& backward);
  /// Finishes a node that has no backward rule; returns y.
  Var<S> done(Var<S> y);
  /// Arena storage for n scalars, valid until reset() (e.g. a factorisation kept for backward).
  S* scratch(Index n) { return static_cast<S*>(values_.allocate(sizeof(S) * static_cast<std::size_t>(n))); }
  /// Copies `text` into the arena; the result lives until reset().
  const char* intern(const char* text);
  /// The node behind a handle, after checking the handle belongs to this tape's current generation.
  const Node<S>& node(Var<S> x) const;
  /// The i-th input of node y.
  Var<S> input(Var<S> y, std::uint32_t i) const;
  /// Records the regulariser a guarded op added to y.
  void set_lambda(Var<S> y, double lambda) { nodes_[y.id_].lambda = lambda; }
  /// Guard counters, for guarded ops to update.
  GuardStats& guard_stats_mut() { return stats_; }
  /// Throws koop::Error if x is empty, from another tape or stale; `what` names the caller.
  void check(Var<S> x, const char* what) const;

 private:
  struct Rule {
    void (*invoke)(void* self, Tape& t);
    void (*destroy)(void* self);
    void* self;
  };
  MatMap<S> map(S* p, std::uint32_t id) { return MatMap<S>(p, nodes_[id].rows, nodes_[id].cols); }
  Var<S> push(Node<S> n);
  bool begin_backward(Var<S> y);
  void walk_back(Var<S> y);
  void destroy_rules();
  [[noreturn]] void anomaly_forward(std::uint32_t id) const;
  void anomaly_backward(std::uint32_t id) const;

  std::vector<Node<S>> nodes_;
  std::vector<std::uint32_t> inputs_;
  std::vector<Rule> rules_;
  Arena values_;
  Arena closures_;
  GuardConfig guard_;
  GuardStats stats_;
  std::uint32_t generation_ = 1;
  std::uint64_t uid_;
  bool grad_enabled_ = true;
  bool anomaly_ = false;
};

/// Within its scope nothing on the tape records a gradient (values are still computed).
template <class S>
class NoGrad {
 public:
  explicit NoGrad(Tape<S>& t) : tape_(t), previous_(t.grad_enabled()) { t.set_grad_enabled(false); }
  ~NoGrad() { tape_.set_grad_enabled(previous_); }
  NoGrad(const NoGrad&) = delete;
  NoGrad& operator=(const NoGrad&) = delete;

 private:
  Tape<S>& tape_;
  bool previous_;
};

// ----- template members -----

template <class S>
template <class F>
Var<S> Tape<S>::rule(Var<S> y, F&& backward) {
  using Fn = std::decay_t<F>;
  static_assert(alignof(Fn) <= 64, "backward closures must not need more than 64-byte alignment");
  Node<S>& n = nodes_[y.id_];
  if (n.needs_grad) {
    void* mem = closures_.allocate(sizeof(Fn), alignof(Fn));
    Rule r;
    r.self = new (mem) Fn(std::forward<F>(backward));
    r.invoke = [](void* self, Tape& t) { (*static_cast<Fn*>(self))(t); };
    r.destroy = nullptr;
    if constexpr (!std::is_trivially_destructible_v<Fn>) r.destroy = [](void* self) { static_cast<Fn*>(self)->~Fn(); };
    n.rule = static_cast<std::uint32_t>(rules_.size());
    rules_.push_back(r);
  }
  return done(y);
}

template <class S>
Var<S> Tape<S>::done(Var<S> y) {
  if (anomaly_) {
    const Node<S>& n = nodes_[y.id_];
    if (!ConstMatMap<S>(n.value, n.rows, n.cols).allFinite()) anomaly_forward(y.id_);
  }
  return y;
}

template <class S>
template <class E>
void Tape<S>::add_adj(Var<S> x, const Eigen::MatrixBase<E>& e) {
  Node<S>& n = nodes_[x.id_];
  if (!n.grad) n.grad = scratch(n.rows * n.cols);
  MatMap<S> g = map(n.grad, x.id_);
  if (n.grad_live) {
    g.noalias() += e;
  } else {
    g.noalias() = e;
    n.grad_live = true;
  }
}

extern template class Tape<float>;
extern template class Tape<double>;
extern template class Var<float>;
extern template class Var<double>;

}  // namespace koop
