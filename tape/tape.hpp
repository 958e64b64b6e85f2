#pragma once
// The reverse-mode tape as a training program sees it: one node per matrix, nodes recorded in creation order (a
// topological order), storage from an arena that reset() rewinds. Ops are in tape/ops.hpp; the op author's side
// of the tape is OpBuilder in tape/op_builder.hpp. See docs/design.md §3 and tape/README.md.

#include "koop/core/eigen.hpp"

#include <cstdint>
#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

#include "koop/tape/arena.hpp"
#include "koop/core/error.hpp"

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
template <class S>
class OpBuilder;

/// A trainable matrix living outside any tape. Using it on a tape makes a leaf whose adjoint is added into
/// `grad`; gradients accumulate over backward passes until zero_grad(), as in PyTorch. `value` may be written
/// directly: caches built from parameters (KoopmanLqr's gains) compare the values they were built from, so no
/// call is needed after a write.
template <class S>
struct Param {
  std::string name;
  Matrix<S> value;
  Matrix<S> grad;
  bool requires_grad = true;
  /// A counter that optimisers, loaders and setters bump when they change `value`; informational (e.g. for a
  /// caller that wants to know whether a step happened), nothing in the library relies on it for correctness.
  std::uint64_t version = 0;

  Param() = default;
  /// Creates a parameter with the given name and initial value, and a zero gradient.
  Param(std::string param_name, Matrix<S> init)
      : name(std::move(param_name)), value(std::move(init)), grad(Matrix<S>::Zero(value.rows(), value.cols())) {}

  /// Sets the accumulated gradient to zero.
  void zero_grad() { grad.setZero(); }
  /// Bumps `version`.
  void touch() { ++version; }
  /// Number of rows of the value.
  Index rows() const { return value.rows(); }
  /// Number of columns of the value.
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
  /// Name of the op that made the node ("param", "matmul", a custom op's name, ...).
  const char* op() const;
  /// The lambda a guarded op (solve_spd, inverse, ...) added to its matrix to make it solvable; 0 if none.
  double guard_lambda() const;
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
  friend class OpBuilder<S>;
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

/// Thrown by anomaly mode when an op produces a NaN or Inf.
class AnomalyError : public Error {
 public:
  using Error::Error;
};

namespace detail {
/// What a node stores; op authors reach it only through OpBuilder.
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
}  // namespace detail

/// A linear tape of matrix nodes for reverse-mode differentiation: what a training program records on. Ops
/// (tape/ops.hpp) add nodes; writing a new op goes through OpBuilder (tape/op_builder.hpp) or custom_op.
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
  /// A rows x cols constant filled with `v`.
  Var<S> filled(Index rows, Index cols, S v);
  /// A 1x1 constant.
  Var<S> scalar(S v) { return filled(1, 1, v); }
  /// A leaf that reads the parameter's value in place and adds its adjoint into p.grad during backward.
  Var<S> param(Param<S>& p);

  /// Seeds the 1x1 node y with 1 and walks the tape backwards; throws koop::Error if y needs no gradient. Each call
  /// adds into the parameters' `grad` (a second backward doubles it, where PyTorch would refuse): zero_grad() between
  /// steps. The nodes' own adjoints (Var::grad) start from zero at every call.
  void backward(Var<S> y);
  /// Seeds y with `seed` (same shape as y) and walks the tape backwards; throws as backward(y) does.
  void backward(Var<S> y, const Eigen::Ref<const Matrix<S>>& seed);

  /// Forgets every node and rewinds the arena; handles made before become stale.
  void reset();

  // ----- modes -----
  /// False inside a NoGrad scope.
  bool grad_enabled() const { return grad_enabled_; }
  /// Enables or disables gradient recording (prefer the NoGrad guard).
  void set_grad_enabled(bool on) { grad_enabled_ = on; }
  /// Turns anomaly mode on: every value and adjoint is checked and the first op making NaN/Inf throws AnomalyError.
  void set_anomaly(bool on) { anomaly_ = on; }
  /// Whether anomaly mode is on.
  bool anomaly() const { return anomaly_; }

  // ----- guarded solves -----
  /// Guard settings, read by guarded ops when they run.
  GuardConfig& guard() { return guard_; }
  /// Guard event counters.
  const GuardStats& guard_stats() const { return stats_; }
  /// Sets the guard counters to zero.
  void reset_guard_stats() { stats_ = GuardStats{}; }

  // ----- state and printing -----
  /// Number of nodes recorded since the last reset.
  std::size_t size() const { return nodes_.size(); }
  /// Incremented by every reset().
  std::uint32_t generation() const { return generation_; }
  /// A number no other tape of this process has.
  std::uint64_t uid() const { return uid_; }
  /// Bytes the arenas hold from the heap.
  std::size_t reserved_bytes() const { return values_.reserved_bytes() + closures_.reserved_bytes(); }
  /// Sets the size (bytes, checked as the node list grows) past which the tape warns once on stderr that it is
  /// never reset; 0 never warns. 1 GiB unless set.
  void set_size_warning(std::size_t bytes) { size_warning_bytes_ = bytes; }
  /// Whether this tape has printed its size warning.
  bool size_warned() const { return size_warned_; }
  /// Writes one line per node: id, op, shape, inputs, parameter name, guard lambda.
  void print(std::ostream& os) const;
  /// The printout as a string.
  std::string to_string() const;

 private:
  friend class OpBuilder<S>;
  friend class Var<S>;
  struct Rule {
    void (*invoke)(void* self, OpBuilder<S>& t);
    void (*destroy)(void* self);
    void* self;
  };
  void check(Var<S> x, const char* what) const;
  const detail::Node<S>& node(Var<S> x) const;
  Var<S> push(detail::Node<S> n);
  void begin_backward(Var<S> y);
  void walk_back(Var<S> y);
  void destroy_rules();
  void check_size();
  [[noreturn]] void anomaly_forward(std::uint32_t id) const;
  void anomaly_backward(std::uint32_t id) const;

  std::vector<detail::Node<S>> nodes_;
  std::vector<std::uint32_t> inputs_;
  std::vector<Rule> rules_;
  Arena values_;
  Arena closures_;
  GuardConfig guard_;
  GuardStats stats_;
  std::uint32_t generation_ = 1;
  std::uint64_t uid_;
  std::size_t size_warning_bytes_ = std::size_t{1} << 30;
  bool size_warned_ = false;
  bool grad_enabled_ = true;
  bool anomaly_ = false;
};

/// Within its scope nothing on the tape records a gradient (values are still computed).
template <class S>
class NoGrad {
 public:
  /// Turns recording off on `t` until the guard goes out of scope.
  explicit NoGrad(Tape<S>& t) : tape_(t), previous_(t.grad_enabled()) { t.set_grad_enabled(false); }
  ~NoGrad() { tape_.set_grad_enabled(previous_); }
  NoGrad(const NoGrad&) = delete;
  NoGrad& operator=(const NoGrad&) = delete;

 private:
  Tape<S>& tape_;
  bool previous_;
};

extern template class Tape<float>;
extern template class Tape<double>;
extern template class Var<float>;
extern template class Var<double>;

}  // namespace koop
