#include "koop/tape/tape.hpp"

#include "koop/tape/op_builder.hpp"

#include <atomic>
#include <cstring>
#include <iostream>
#include <ostream>
#include <sstream>

#include <fmt/format.h>

namespace koop {

// ----- Var -----

template <class S>
Index Var<S>::rows() const {
  return tape().node(*this).rows;
}
template <class S>
Index Var<S>::cols() const {
  return tape().node(*this).cols;
}
template <class S>
ConstMatMap<S> Var<S>::value() const {
  const detail::Node<S>& n = tape().node(*this);
  return ConstMatMap<S>(n.value, n.rows, n.cols);
}
template <class S>
ConstMatMap<S> Var<S>::grad() const {
  const detail::Node<S>& n = tape().node(*this);
  if (!n.needs_grad) throw Error(fmt::format("Var::grad: node #{} ({}) does not require a gradient", id_, n.op));
  MatMap<S> g = OpBuilder<S>(*tape_).adj(*this);
  return ConstMatMap<S>(g.data(), g.rows(), g.cols());
}
template <class S>
S Var<S>::item() const {
  const detail::Node<S>& n = tape().node(*this);
  if (n.rows != 1 || n.cols != 1) throw Error(fmt::format("Var::item: node #{} ({}) is {}x{}, not 1x1", id_, n.op, n.rows, n.cols));
  return n.value[0];
}
template <class S>
bool Var<S>::requires_grad() const {
  return tape().node(*this).needs_grad;
}
template <class S>
const char* Var<S>::op() const {
  return tape().node(*this).op;
}
template <class S>
double Var<S>::guard_lambda() const {
  return tape().node(*this).lambda;
}
template <class S>
Tape<S>& Var<S>::tape() const {
  if (!tape_) throw Error("use of an empty Var (default-constructed, never assigned a node)");
  return *tape_;
}
template <class S>
bool Var<S>::valid() const {
  return tape_ && gen_ == tape_->generation() && id_ < tape_->size();
}

// ----- Tape -----

namespace {
std::atomic<std::uint64_t> g_next_tape_uid{1};
}

template <class S>
Tape<S>::Tape() : uid_(g_next_tape_uid.fetch_add(1)) {
  nodes_.reserve(256);
  inputs_.reserve(512);
  rules_.reserve(256);
  if constexpr (std::is_same_v<S, float>) guard_.max_condition = 1e6;
}

template <class S>
Tape<S>::~Tape() {
  destroy_rules();
}

template <class S>
void Tape<S>::check(Var<S> x, const char* what) const {
  if (!x.tape_) throw Error(fmt::format("{}: use of an empty Var", what));
  if (x.tape_ != this) throw Error(fmt::format("{}: node #{} belongs to another tape", what, x.id_));
  if (x.gen_ != generation_)
    throw Error(fmt::format("{}: stale Var #{} (made in tape generation {}, the tape was reset and is now at {})", what,
                            x.id_, x.gen_, generation_));
}

template <class S>
const detail::Node<S>& Tape<S>::node(Var<S> x) const {
  check(x, "Var");
  return nodes_[x.id_];
}

template <class S>
Var<S> Tape<S>::push(detail::Node<S> n) {
  // The node list grows (doubling) only while a tape records more than ever before: the moment to look at its size.
  if (nodes_.size() == nodes_.capacity()) [[unlikely]]
    check_size();
  auto id = static_cast<std::uint32_t>(nodes_.size());
  nodes_.push_back(n);
  return Var<S>(this, id, generation_);
}

template <class S>
Var<S> Tape<S>::leaf(const Eigen::Ref<const Matrix<S>>& m, bool requires_grad) {
  OpBuilder<S> b(*this);
  Var<S> y = b.leaf(m.rows(), m.cols(), requires_grad);
  b.out(y) = m;
  return b.done(y);
}

template <class S>
Var<S> Tape<S>::constant(const Eigen::Ref<const Matrix<S>>& m) {
  return leaf(m, false);
}

template <class S>
Var<S> Tape<S>::filled(Index rows, Index cols, S v) {
  OpBuilder<S> b(*this);
  Var<S> y = b.make("const", rows, cols, {});
  b.out(y).setConstant(v);
  return b.done(y);
}

template <class S>
Var<S> Tape<S>::param(Param<S>& p) {
  if (p.grad.rows() != p.value.rows() || p.grad.cols() != p.value.cols())
    p.grad = Matrix<S>::Zero(p.value.rows(), p.value.cols());
  detail::Node<S> n;
  n.op = "param";
  n.rows = p.value.rows();
  n.cols = p.value.cols();
  n.first_input = static_cast<std::uint32_t>(inputs_.size());
  n.param = &p;
  n.value = p.value.data();
  n.needs_grad = p.requires_grad && grad_enabled_;
  n.grad = n.needs_grad ? p.grad.data() : nullptr;
  n.grad_live = n.needs_grad;
  return OpBuilder<S>(*this).done(push(n));
}

template <class S>
void Tape<S>::backward(Var<S> y) {
  check(y, "backward");
  const detail::Node<S>& n = nodes_[y.id_];
  if (n.rows != 1 || n.cols != 1)
    throw Error(fmt::format("backward: output #{} ({}) is {}x{}; pass a seed of that shape or reduce it to 1x1", y.id_,
                            n.op, n.rows, n.cols));
  begin_backward(y);
  OpBuilder<S>(*this).adj(y)(0, 0) += S(1);
  walk_back(y);
}

template <class S>
void Tape<S>::backward(Var<S> y, const Eigen::Ref<const Matrix<S>>& seed) {
  check(y, "backward");
  if (seed.rows() != nodes_[y.id_].rows || seed.cols() != nodes_[y.id_].cols)
    throw Error(fmt::format("backward: seed is {}x{} but output #{} ({}) is {}x{}", seed.rows(), seed.cols(), y.id_,
                            nodes_[y.id_].op, nodes_[y.id_].rows, nodes_[y.id_].cols));
  begin_backward(y);
  OpBuilder<S>(*this).adj(y) += seed;
  walk_back(y);
}

template <class S>
void Tape<S>::begin_backward(Var<S> y) {
  // A pass from an output that nothing trainable reaches would leave every gradient at zero without a word: the
  // usual cause is a loss recorded under NoGrad, or one built from constants and detached values only.
  if (!nodes_[y.id_].needs_grad)
    throw Error(fmt::format("backward: output #{} ({}) depends on no parameter or leaf that requires a gradient "
                            "(recorded under NoGrad, or from constants only), so no gradient would change",
                            y.id_, nodes_[y.id_].op));
  for (std::uint32_t i = 0; i <= y.id_; ++i)
    if (!nodes_[i].param) nodes_[i].grad_live = false;
}

template <class S>
void Tape<S>::walk_back(Var<S> y) {
  OpBuilder<S> builder(*this);
  for (std::int64_t i = y.id_; i >= 0; --i) {
    const detail::Node<S>& n = nodes_[static_cast<std::size_t>(i)];
    if (n.rule == ~0u || !n.grad_live) continue;
    const Rule& r = rules_[n.rule];
    r.invoke(r.self, builder);
    if (anomaly_) anomaly_backward(static_cast<std::uint32_t>(i));
  }
}

template <class S>
void Tape<S>::destroy_rules() {
  for (const Rule& r : rules_)
    if (r.destroy) r.destroy(r.self);
}

template <class S>
void Tape<S>::check_size() {
  if (size_warned_ || size_warning_bytes_ == 0) return;
  const std::size_t bytes = reserved_bytes() + nodes_.capacity() * sizeof(detail::Node<S>) +
                            inputs_.capacity() * sizeof(std::uint32_t) + rules_.capacity() * sizeof(Rule);
  if (bytes <= size_warning_bytes_) return;
  size_warned_ = true;
  std::cerr << fmt::format(
      "koop: warning: a tape holds {:.0f} MB in {} nodes recorded since its last reset(); call reset() after each "
      "backward, or the tape grows every iteration (warned once per tape; Tape::set_size_warning sets the limit)\n",
      static_cast<double>(bytes) / 1e6, nodes_.size());
}

template <class S>
void Tape<S>::reset() {
  destroy_rules();
  nodes_.clear();
  inputs_.clear();
  rules_.clear();
  values_.rewind();
  closures_.rewind();
  ++generation_;
}

template <class S>
void Tape<S>::anomaly_forward(std::uint32_t id) const {
  const detail::Node<S>& n = nodes_[id];
  std::string ins;
  for (std::uint32_t k = 0; k < n.num_inputs; ++k) {
    const detail::Node<S>& in = nodes_[inputs_[n.first_input + k]];
    ins += fmt::format("{}#{} {} {}x{}", k ? ", " : "", inputs_[n.first_input + k], in.op, in.rows, in.cols);
  }
  throw AnomalyError(fmt::format("anomaly: op '{}' (node #{}, {}x{}) produced NaN/Inf in its value; inputs: [{}]", n.op,
                                 id, n.rows, n.cols, ins));
}

template <class S>
void Tape<S>::anomaly_backward(std::uint32_t id) const {
  const detail::Node<S>& n = nodes_[id];
  for (std::uint32_t k = 0; k < n.num_inputs; ++k) {
    const detail::Node<S>& in = nodes_[inputs_[n.first_input + k]];
    if (!in.grad_live || !in.grad) continue;
    if (!ConstMatMap<S>(in.grad, in.rows, in.cols).allFinite())
      throw AnomalyError(fmt::format(
          "anomaly: backward of op '{}' (node #{}, {}x{}) produced NaN/Inf in the adjoint of input {} (#{} {})", n.op,
          id, n.rows, n.cols, k, inputs_[n.first_input + k], in.op));
  }
}

template <class S>
void Tape<S>::print(std::ostream& os) const {
  os << fmt::format("tape<{}>: {} nodes, generation {}, {} KiB held\n", std::is_same_v<S, float> ? "float" : "double",
                    nodes_.size(), generation_, reserved_bytes() / 1024);
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    const detail::Node<S>& n = nodes_[i];
    std::string line = fmt::format("  #{:<4} {:<14} {:>11}", i, n.op, fmt::format("{}x{}", n.rows, n.cols));
    if (n.num_inputs) {
      line += " <-";
      for (std::uint32_t k = 0; k < n.num_inputs; ++k) line += fmt::format(" #{}", inputs_[n.first_input + k]);
    }
    if (n.param) line += fmt::format(" '{}'", n.param->name);
    if (n.needs_grad) line += " [grad]";
    if (n.lambda != 0) line += fmt::format(" lambda={:.3g}", n.lambda);
    os << line << '\n';
  }
}

template <class S>
std::string Tape<S>::to_string() const {
  std::ostringstream os;
  print(os);
  return os.str();
}

// ----- OpBuilder -----

template <class S>
Var<S> OpBuilder<S>::make(const char* op, Index rows, Index cols, std::span<const Var<S>> inputs) {
  Tape<S>& t = *t_;
  detail::Node<S> n;
  n.op = op;
  n.rows = rows;
  n.cols = cols;
  n.first_input = static_cast<std::uint32_t>(t.inputs_.size());
  n.num_inputs = static_cast<std::uint32_t>(inputs.size());
  bool any = false;
  for (const Var<S>& x : inputs) {
    t.check(x, op);
    t.inputs_.push_back(x.id_);
    any = any || t.nodes_[x.id_].needs_grad;
  }
  n.needs_grad = any && t.grad_enabled_;
  n.value = scratch(rows * cols);
  return t.push(n);
}

template <class S>
Var<S> OpBuilder<S>::leaf(Index rows, Index cols, bool requires_grad) {
  if (rows < 0 || cols < 0) throw Error(fmt::format("leaf: negative shape {}x{}", rows, cols));
  Tape<S>& t = *t_;
  detail::Node<S> n;
  n.op = requires_grad ? "leaf" : "const";
  n.rows = rows;
  n.cols = cols;
  n.first_input = static_cast<std::uint32_t>(t.inputs_.size());
  n.needs_grad = requires_grad && t.grad_enabled_;
  n.value = scratch(rows * cols);
  return t.push(n);
}

template <class S>
MatMap<S> OpBuilder<S>::adj(Var<S> x) const {
  detail::Node<S>& n = node(x);
  if (!n.grad) n.grad = scratch(n.rows * n.cols);
  if (!n.grad_live) {
    std::memset(static_cast<void*>(n.grad), 0, sizeof(S) * static_cast<std::size_t>(n.rows * n.cols));
    n.grad_live = true;
  }
  return MatMap<S>(n.grad, n.rows, n.cols);
}

template <class S>
const char* OpBuilder<S>::intern(const char* text) const {
  std::size_t len = std::strlen(text);
  char* copy = static_cast<char*>(t_->closures_.allocate(len + 1, 1));
  std::memcpy(copy, text, len + 1);
  return copy;
}

template class OpBuilder<float>;
template class OpBuilder<double>;
template class Tape<float>;
template class Tape<double>;
template class Var<float>;
template class Var<double>;

}  // namespace koop
