#pragma once
// The Gaussian policy over three kinds of mean network that share one interface — an MLP, the Koopman LQR
// policy, and the Koopman residual policy — with a state-independent log-std, and an MLP value function (PPO).
// Squashed (SAC): actions are tanh of the Gaussian sample mapped onto the env's bounds, the mlp kind's log-std is a
// second head of its network, and there is no value function (SAC's Q critics live in the learner).

#include <memory>
#include <string>
#include <vector>

#include "koop/koopman/residual.hpp"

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
  bool squashed = false;        ///< SAC's tanh-squashed Gaussian (see the top of this file)
  double log_std_min = -5;      ///< squashed mlp kind: the log-std head's range (tanh-rescaled into it)
  double log_std_max = 2;
  Eigen::VectorXd action_low, action_high;  ///< squashed: the env's bounds tanh(u) maps onto (filled from the env)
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
    Var<S> log_std;  ///< N x act for the squashed mlp kind, else the 1 x act row of log_std()
    koopman::KoopmanForward<S> koopman;
  };

  /// Builds every network; parameter names start with "actor.", "critic." and "log_std".
  ActorCritic(const ActorCriticDef& def, Rng& rng);
  ActorCritic(const ActorCritic&) = delete;
  ActorCritic& operator=(const ActorCritic&) = delete;

  /// Mean actions for a batch of observations (N x obs -> N x act). Koopman kinds given the transitions from `obs`
  /// that their fit loss will use encode x and x' in one pass (KoopmanLqr::forward).
  ActorOut actor(Tape<S>& t, Var<S> obs, const koopman::Transitions<S>* fit_batch = nullptr);
  /// The log-std as a 1 x act row.
  Var<S> log_std(Tape<S>& t);
  /// State values (N x 1); throws koop::Error for a squashed policy (it has no value function).
  Var<S> value(Tape<S>& t, Var<S> obs);
  /// Whether there is a value function (every policy but a squashed one).
  bool has_value() const { return !def_.squashed; }

  /// Mean actions without a tape, through each kind's real-time path (cached gains for Koopman kinds).
  void mean_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> mean);
  /// Values without a tape (N x 1).
  void value_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> values);
  /// The Gaussian's mean and log-std for a batch without a tape (both N x act; before the squash, if any).
  void distribution_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> mean,
                          Eigen::Ref<Matrix<S>> log_std);
  /// Squashed policies: u -> low + (tanh(u) + 1) (high - low) / 2 in place, row by row (the env's action).
  void squash_to_env(Eigen::Ref<Matrix<S>> u) const;
  /// The current standard deviations (1 x act); for the squashed mlp kind (a state-dependent std) at obs = 0.
  Matrix<S> std_dev();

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
  /// A squashed policy's map of tanh(u) onto the bounds, low + (tanh(u) + 1) half_range: its low (1 x act).
  const Eigen::Array<S, 1, Eigen::Dynamic>& squash_low() const { return squash_low_; }
  /// The half range of that map (1 x act).
  const Eigen::Array<S, 1, Eigen::Dynamic>& squash_half_range() const { return squash_half_range_; }

 private:
  ActorCriticDef def_;
  nn::Mlp<S> actor_mlp_;
  std::unique_ptr<koopman::KoopmanLqr<S>> koopman_;
  std::unique_ptr<koopman::KoopmanResidual<S>> residual_;
  nn::Mlp<S> critic_;
  Param<S> log_std_;
  typename nn::Mlp<S>::Workspace actor_ws_, critic_ws_;
  Eigen::Array<S, 1, Eigen::Dynamic> squash_low_, squash_half_range_;
};

}  // namespace koop::rl
