#pragma once
// The Gaussian policy over three kinds of mean network that share one interface — an MLP, the Koopman LQR
// policy, and the Koopman residual policy — with a state-independent log-std, and an MLP value function.

#include <memory>
#include <string>
#include <vector>

#include "koopman/residual.hpp"

namespace koop::rl {

enum class PolicyKind { Mlp, Koopman, KoopmanResidual };

/// "mlp", "koopman" or "koopman-residual"; throws koop::Error listing them.
PolicyKind policy_kind_from_name(const std::string& name);
/// The name of a policy kind.
std::string policy_kind_name(PolicyKind k);

struct ActorCriticDef {
  PolicyKind kind = PolicyKind::Mlp;
  Index obs_dim = 0;
  Index act_dim = 0;
  std::vector<Index> actor_hidden = {64, 64};   ///< the mlp policy (and the residual of koopman-residual)
  std::vector<Index> critic_hidden = {64, 64};
  nn::Activation activation = nn::Activation::Tanh;
  double actor_output_gain = 0.01;  ///< orthogonal-init gain of the mlp policy's last layer
  double log_std_init = 0;
  bool shared_log_std = false;  ///< one log-std for every action dimension (as the paper's code) instead of one each
  typename koopman::KoopmanLqr<float>::Def koopman;  ///< state_dim and action_dim are filled in from obs/act dims
  double residual_output_gain = 0.01;
};

/// The trainable pieces of a policy, grouped for the optimiser.
template <class S>
struct ParamGroups {
  nn::ParamList<S> networks;  ///< actor, critic, phi, decoder, log-std
  nn::ParamList<S> koopman;   ///< A, B, Q, R, goal (their own learning rate)
  nn::ParamList<S> residual;  ///< the residual MLP of koopman-residual (its own weight decay)
};

template <class S>
class ActorCritic {
 public:
  /// The actor's output on the tape: the action mean and, for Koopman kinds, the full Koopman forward pass.
  struct ActorOut {
    Var<S> mean;
    koopman::KoopmanForward<S> koopman;
  };

  /// Builds every network; parameter names start with "actor.", "critic." and "log_std".
  ActorCritic(const ActorCriticDef& def, Rng& rng);
  ActorCritic(const ActorCritic&) = delete;
  ActorCritic& operator=(const ActorCritic&) = delete;

  /// Mean actions for a batch of observations (N x obs -> N x act).
  ActorOut actor(Tape<S>& t, Var<S> obs);
  /// The log-std as a 1 x act row.
  Var<S> log_std(Tape<S>& t);
  /// State values (N x 1).
  Var<S> value(Tape<S>& t, Var<S> obs);

  /// Mean actions without a tape, through each kind's real-time path (cached gains for Koopman kinds).
  void mean_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> mean);
  /// Values without a tape (N x 1).
  void value_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> values);
  /// The current standard deviations (1 x act).
  Matrix<S> std_dev() const;

  /// The Koopman module for Koopman kinds (null for mlp): its auxiliary losses join the PPO objective.
  koopman::KoopmanLqr<S>* koopman() { return koopman_ ? koopman_.get() : residual_ ? &residual_->koopman : nullptr; }
  /// The mlp kind's mean network (null for the Koopman kinds), for code that reads the weights (koop export).
  const nn::Mlp<S>* mean_mlp() const { return koopman_ || residual_ ? nullptr : &actor_mlp_; }
  /// The residual MLP added to the Koopman action by koopman-residual (null for the other kinds).
  const nn::Mlp<S>* residual_mlp() const { return residual_ ? &residual_->residual : nullptr; }
  /// Parameters grouped for the optimiser.
  ParamGroups<S> groups();
  /// The critic's parameters (also in groups().networks).
  nn::ParamList<S> critic_params();
  /// Every parameter, in a fixed order (for checkpoints).
  nn::ParamList<S> params();
  const ActorCriticDef& def() const { return def_; }

 private:
  ActorCriticDef def_;
  nn::Mlp<S> actor_mlp_;
  std::unique_ptr<koopman::KoopmanLqr<S>> koopman_;
  std::unique_ptr<koopman::KoopmanResidual<S>> residual_;
  nn::Mlp<S> critic_;
  Param<S> log_std_;
  typename nn::Mlp<S>::Workspace actor_ws_, critic_ws_;
};

}  // namespace koop::rl
