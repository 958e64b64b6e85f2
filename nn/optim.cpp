#include "koop/nn/optim.hpp"

#include <cmath>
#include <set>

#include <fmt/format.h>

namespace koop::nn {

namespace {

constexpr std::int64_t kMaxSteps = std::int64_t{1} << 53;  // a step count from a file, far beyond any run

template <class S>
std::vector<std::vector<Matrix<S>>> zeros_like(const std::vector<ParamGroup<S>>& groups) {
  std::vector<std::vector<Matrix<S>>> out;
  for (const ParamGroup<S>& g : groups) {
    out.emplace_back();
    for (const Param<S>* p : g.params) out.back().push_back(Matrix<S>::Zero(p->rows(), p->cols()));
  }
  return out;
}

/// Checks that every `slot` of every parameter exists in the archive with the parameter's shape.
template <class S>
void check_state(const Archive& a, const std::vector<ParamGroup<S>>& groups, const std::string& prefix,
                 std::initializer_list<const char*> slots) {
  if (!a.has(prefix + "steps")) throw Error(fmt::format("optimiser state '{}steps' is missing from the file", prefix));
  for (const ParamGroup<S>& g : groups)
    for (const Param<S>* p : g.params)
      for (const char* slot : slots) {
        const std::string key = fmt::format("{}{}/{}", prefix, slot, p->name);
        if (!a.has(key)) throw Error(fmt::format("optimiser state '{}' is missing from the file", key));
        const Matrix<S>& m = a.get<S>(key);
        if (m.rows() != p->rows() || m.cols() != p->cols())
          throw Error(fmt::format("optimiser state '{}' is {}x{} but the parameter is {}x{}", key, m.rows(), m.cols(),
                                  p->rows(), p->cols()));
      }
}

/// Throws, naming the parameter, if a parameter's value or gradient no longer has the shape its optimiser state was
/// made for (a parameter resized after the optimiser was built would be stepped out of bounds). Checked for every
/// parameter before any is stepped, so a refused step changes nothing.
template <class S>
void check_shapes(const std::vector<ParamGroup<S>>& groups, const std::vector<std::vector<Matrix<S>>>& state,
                  const char* optimiser) {
  for (std::size_t gi = 0; gi < groups.size(); ++gi)
    for (std::size_t k = 0; k < groups[gi].params.size(); ++k) {
      const Param<S>& p = *groups[gi].params[k];
      const Matrix<S>& s = state[gi][k];
      if (p.value.rows() != s.rows() || p.value.cols() != s.cols() || p.grad.rows() != s.rows() ||
          p.grad.cols() != s.cols())
        throw Error(fmt::format("{}: parameter '{}' is {}x{} (gradient {}x{}) but was {}x{} when the optimiser was "
                                "made; make a new optimiser after resizing a parameter",
                                optimiser, p.name, p.value.rows(), p.value.cols(), p.grad.rows(), p.grad.cols(),
                                s.rows(), s.cols()));
    }
}

}  // namespace

template <class S>
Optimizer<S>::Optimizer(std::vector<ParamGroup<S>> groups) : groups_(std::move(groups)) {
  std::set<std::string> names;
  for (const ParamGroup<S>& g : groups_)
    for (const Param<S>* p : g.params)
      if (!names.insert(p->name).second)
        throw Error(fmt::format("optimiser: parameter '{}' appears twice (names must be unique)", p->name));
}

template <class S>
void Optimizer<S>::zero_grad() {
  for (ParamGroup<S>& g : groups_)
    for (Param<S>* p : g.params) p->zero_grad();
}

template <class S>
ParamList<S> Optimizer<S>::params() const {
  ParamList<S> out;
  for (const ParamGroup<S>& g : groups_) out.insert(out.end(), g.params.begin(), g.params.end());
  return out;
}

// ----- Adam -----

template <class S>
Adam<S>::Adam(std::vector<ParamGroup<S>> groups, const AdamDef& def)
    : Optimizer<S>(std::move(groups)), def_(def), m_(zeros_like(this->groups_)), v_(zeros_like(this->groups_)) {}

template <class S>
Adam<S>::Adam(ParamList<S> params, double lr, const AdamDef& def)
    : Adam(std::vector<ParamGroup<S>>{{"all", std::move(params), lr, 0.0}}, def) {}

template <class S>
void Adam<S>::step() {
  check_shapes(this->groups_, m_, "Adam");
  const std::int64_t t = ++this->steps_;
  const double bc1 = 1 - std::pow(def_.beta1, static_cast<double>(t));
  const double bc2 = 1 - std::pow(def_.beta2, static_cast<double>(t));
  const auto b1 = static_cast<S>(def_.beta1), b2 = static_cast<S>(def_.beta2);
  for (std::size_t gi = 0; gi < this->groups_.size(); ++gi) {
    ParamGroup<S>& g = this->groups_[gi];
    const double lr = g.lr * this->lr_scale_;
    for (std::size_t k = 0; k < g.params.size(); ++k) {
      Param<S>& p = *g.params[k];
      if (!p.requires_grad) continue;
      // L2 decay joins the gradient (without changing p.grad); AdamW decays the weights directly.
      const auto l2 = static_cast<S>(def_.decoupled_weight_decay ? 0.0 : g.weight_decay);
      if (def_.decoupled_weight_decay && g.weight_decay != 0) p.value *= static_cast<S>(1 - lr * g.weight_decay);
      auto grad = p.grad.array() + l2 * p.value.array();
      auto m = m_[gi][k].array(), v = v_[gi][k].array();
      m = b1 * m + (1 - b1) * grad;
      v = b2 * v + (1 - b2) * grad.square();
      const auto step_size = static_cast<S>(lr / bc1);
      const auto inv_sqrt_bc2 = static_cast<S>(1 / std::sqrt(bc2));
      p.value.array() -= step_size * m / (v.sqrt() * inv_sqrt_bc2 + static_cast<S>(def_.eps));
      p.touch();
    }
  }
}

template <class S>
void Adam<S>::save_state(Archive& a, const std::string& prefix) const {
  a.put_int(prefix + "steps", this->steps_);
  for (std::size_t gi = 0; gi < this->groups_.size(); ++gi)
    for (std::size_t k = 0; k < this->groups_[gi].params.size(); ++k) {
      const std::string& name = this->groups_[gi].params[k]->name;
      a.put(fmt::format("{}m/{}", prefix, name), m_[gi][k]);
      a.put(fmt::format("{}v/{}", prefix, name), v_[gi][k]);
    }
}

template <class S>
void Adam<S>::load_state(const Archive& a, const std::string& prefix) {
  check_state(a, this->groups_, prefix, {"m", "v"});
  const std::int64_t steps = a.get_int(prefix + "steps");
  if (steps < 0 || steps > kMaxSteps)
    throw Error(fmt::format("'{}steps' is {}, outside 0 to {}", prefix, steps, kMaxSteps));
  for (std::size_t gi = 0; gi < this->groups_.size(); ++gi)
    for (const Param<S>* p : this->groups_[gi].params)
      if ((a.get<S>(fmt::format("{}v/{}", prefix, p->name)).array() < 0).any())
        throw Error(fmt::format("'{}v/{}' holds a negative second moment", prefix, p->name));
  this->steps_ = steps;
  for (std::size_t gi = 0; gi < this->groups_.size(); ++gi)
    for (std::size_t k = 0; k < this->groups_[gi].params.size(); ++k) {
      const std::string& name = this->groups_[gi].params[k]->name;
      m_[gi][k] = a.get<S>(fmt::format("{}m/{}", prefix, name));
      v_[gi][k] = a.get<S>(fmt::format("{}v/{}", prefix, name));
    }
}

// ----- SGD -----

template <class S>
Sgd<S>::Sgd(std::vector<ParamGroup<S>> groups, const SgdDef& def)
    : Optimizer<S>(std::move(groups)), def_(def), velocity_(zeros_like(this->groups_)) {}

template <class S>
Sgd<S>::Sgd(ParamList<S> params, double lr, const SgdDef& def)
    : Sgd(std::vector<ParamGroup<S>>{{"all", std::move(params), lr, 0.0}}, def) {}

template <class S>
void Sgd<S>::step() {
  check_shapes(this->groups_, velocity_, "SGD");
  ++this->steps_;
  for (std::size_t gi = 0; gi < this->groups_.size(); ++gi) {
    ParamGroup<S>& g = this->groups_[gi];
    const auto lr = static_cast<S>(g.lr * this->lr_scale_);
    for (std::size_t k = 0; k < g.params.size(); ++k) {
      Param<S>& p = *g.params[k];
      if (!p.requires_grad) continue;
      Matrix<S>& vel = velocity_[gi][k];
      vel = static_cast<S>(def_.momentum) * vel + p.grad + static_cast<S>(g.weight_decay) * p.value;
      p.value -= lr * vel;
      p.touch();
    }
  }
}

template <class S>
void Sgd<S>::save_state(Archive& a, const std::string& prefix) const {
  a.put_int(prefix + "steps", this->steps_);
  for (std::size_t gi = 0; gi < this->groups_.size(); ++gi)
    for (std::size_t k = 0; k < this->groups_[gi].params.size(); ++k)
      a.put(fmt::format("{}velocity/{}", prefix, this->groups_[gi].params[k]->name), velocity_[gi][k]);
}

template <class S>
void Sgd<S>::load_state(const Archive& a, const std::string& prefix) {
  check_state(a, this->groups_, prefix, {"velocity"});
  const std::int64_t steps = a.get_int(prefix + "steps");
  if (steps < 0 || steps > kMaxSteps)
    throw Error(fmt::format("'{}steps' is {}, outside 0 to {}", prefix, steps, kMaxSteps));
  this->steps_ = steps;
  for (std::size_t gi = 0; gi < this->groups_.size(); ++gi)
    for (std::size_t k = 0; k < this->groups_[gi].params.size(); ++k)
      velocity_[gi][k] = a.get<S>(fmt::format("{}velocity/{}", prefix, this->groups_[gi].params[k]->name));
}

template class Optimizer<float>;
template class Optimizer<double>;
template class Adam<float>;
template class Adam<double>;
template class Sgd<float>;
template class Sgd<double>;

}  // namespace koop::nn
