#pragma once
// Optimisers with parameter groups: each group has its own learning rate and weight decay (the Koopman
// matrices train at 0.01 while the networks use 2.5e-4). A global scale multiplies every group's rate, which is
// what a learning-rate schedule sets.

#include <memory>
#include <string>
#include <vector>

#include "koop/nn/archive.hpp"
#include "koop/nn/linear.hpp"

namespace koop::nn {

/// Parameters that share a learning rate and a weight decay.
template <class S>
struct ParamGroup {
  std::string name;
  ParamList<S> params;
  double lr = 1e-3;
  double weight_decay = 0;
};

template <class S>
class Optimizer {
 public:
  explicit Optimizer(std::vector<ParamGroup<S>> groups);
  virtual ~Optimizer() = default;

  /// Updates every parameter from its gradient and bumps its version.
  virtual void step() = 0;
  /// Writes the optimiser state (step count, moments) under prefix.
  virtual void save_state(Archive& a, const std::string& prefix = "optim/") const = 0;
  /// Reads state written by save_state for the same parameters; all-or-nothing, throws koop::Error on mismatch.
  virtual void load_state(const Archive& a, const std::string& prefix = "optim/") = 0;

  /// Sets every gradient to zero.
  void zero_grad();
  /// Multiplies every group's learning rate by `scale` from the next step on.
  void set_lr_scale(double scale) { lr_scale_ = scale; }
  /// The current learning-rate multiplier.
  double lr_scale() const { return lr_scale_; }
  /// The groups, in construction order.
  const std::vector<ParamGroup<S>>& groups() const { return groups_; }
  /// Every parameter of every group.
  ParamList<S> params() const;
  /// Number of steps taken.
  std::int64_t steps() const { return steps_; }

 protected:
  std::vector<ParamGroup<S>> groups_;
  double lr_scale_ = 1.0;
  std::int64_t steps_ = 0;
};

/// Adam's settings besides the per-group learning rate and weight decay (PyTorch's defaults).
struct AdamDef {
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  bool decoupled_weight_decay = false;  ///< AdamW: decay the weights directly instead of adding to the gradient
};

/// SGD's settings besides the per-group learning rate and weight decay.
struct SgdDef {
  double momentum = 0;
};

/// Adam (and AdamW when decoupled_weight_decay is set), with PyTorch's update formula.
///
///   nn::Adam<double> opt(policy.params(), 1e-3);                           // one group
///   nn::Adam<double> opt({{"networks", nets, 2.5e-4}, {"koopman", mats, 1e-2}});  // groups
///   nn::Adam<double> opt(policy.params(), 1e-3, {.eps = 1e-5});             // other settings by name
template <class S>
class Adam : public Optimizer<S> {
 public:
  using Def = AdamDef;
  /// Adam over parameter groups, each with its own learning rate and weight decay.
  explicit Adam(std::vector<ParamGroup<S>> groups, const AdamDef& def = {});
  /// Adam over one group "all" with learning rate lr and no weight decay.
  Adam(ParamList<S> params, double lr, const AdamDef& def = {});
  /// One step of every parameter; throws koop::Error, changing nothing, if a parameter was resized since.
  void step() override;
  void save_state(Archive& a, const std::string& prefix = "optim/") const override;
  void load_state(const Archive& a, const std::string& prefix = "optim/") override;

 private:
  Def def_;
  std::vector<std::vector<Matrix<S>>> m_, v_;  // per group, per parameter
};

/// SGD with optional momentum; weight decay is added to the gradient.
template <class S>
class Sgd : public Optimizer<S> {
 public:
  using Def = SgdDef;
  /// SGD over parameter groups, each with its own learning rate and weight decay.
  explicit Sgd(std::vector<ParamGroup<S>> groups, const SgdDef& def = {});
  /// SGD over one group "all" with learning rate lr and no weight decay.
  Sgd(ParamList<S> params, double lr, const SgdDef& def = {});
  /// One step of every parameter; throws koop::Error, changing nothing, if a parameter was resized since.
  void step() override;
  void save_state(Archive& a, const std::string& prefix = "optim/") const override;
  void load_state(const Archive& a, const std::string& prefix = "optim/") override;

 private:
  Def def_;
  std::vector<std::vector<Matrix<S>>> velocity_;
};

}  // namespace koop::nn
