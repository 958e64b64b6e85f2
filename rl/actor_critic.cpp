#include "koop/rl/actor_critic.hpp"

#include <fmt/format.h>

#include "koop/core/text.hpp"

namespace koop::rl {

PolicyKind policy_kind_from_name(const std::string& name) {
  if (name == "mlp") return PolicyKind::Mlp;
  if (name == "koopman") return PolicyKind::Koopman;
  if (name == "koopman-residual") return PolicyKind::KoopmanResidual;
  throw Error(fmt::format("unknown policy '{}' (known: mlp, koopman, koopman-residual)", shown(name)));
}

std::string policy_kind_name(PolicyKind k) {
  switch (k) {
    case PolicyKind::Mlp: return "mlp";
    case PolicyKind::Koopman: return "koopman";
    case PolicyKind::KoopmanResidual: return "koopman-residual";
  }
  return "?";
}

namespace {

template <class S>
typename koopman::KoopmanLqr<S>::Def koopman_def(const ActorCriticDef& d) {
  const auto& f = d.koopman;
  typename koopman::KoopmanLqr<S>::Def k;
  k.state_dim = d.obs_dim;
  k.action_dim = d.act_dim;
  k.latent_dim = f.latent_dim;
  k.horizon = f.horizon;
  k.phi_hidden = f.phi_hidden;
  k.activation = f.activation;
  k.decoder = f.decoder;
  k.decoder_hidden = f.decoder_hidden;
  k.goal = f.goal;
  k.learn_r = f.learn_r;
  k.full_q = f.full_q;
  k.least_squares = false;  // PPO's rollouts need a fixed policy; the least-squares fit is a batch-time option
  k.dynamics = f.dynamics;
  k.real_eigenvalues = f.real_eigenvalues;
  k.max_eigen_magnitude = f.max_eigen_magnitude;
  k.a_init_std = f.a_init_std;
  k.b_init_std = f.b_init_std;
  k.log_q_init = f.log_q_init;
  k.log_r_init = f.log_r_init;
  k.guard = f.guard;
  return k;
}

}  // namespace

template <class S>
ActorCritic<S>::ActorCritic(const ActorCriticDef& def, Rng& rng) : def_(def) {
  if (def.obs_dim <= 0 || def.act_dim <= 0)
    throw Error(fmt::format("policy: observation and action sizes must be positive (got {} and {})", def.obs_dim,
                            def.act_dim));
  if (def.squashed && !(def.log_std_min < def.log_std_max))
    throw Error(fmt::format("policy: log_std_min ({}) must be below log_std_max ({})", def.log_std_min, def.log_std_max));
  switch (def.kind) {
    case PolicyKind::Mlp: {
      // Squashed: one network with two heads side by side, the mean and the (pre-rescale) log-std.
      const Index outputs = def.squashed ? 2 * def.act_dim : def.act_dim;
      actor_mlp_ = nn::Mlp<S>("actor", nn::Mlp<S>::Def::layers(def.obs_dim, def.actor_hidden, outputs, def.activation,
                                                  def.actor_output_gain),
                              rng);
      break;
    }
    case PolicyKind::Koopman:
      koopman_ = std::make_unique<koopman::KoopmanLqr<S>>("actor", koopman_def<S>(def), rng);
      break;
    case PolicyKind::KoopmanResidual: {
      typename koopman::KoopmanResidual<S>::Def rd;
      rd.koopman = koopman_def<S>(def);
      rd.hidden = def.actor_hidden;
      rd.activation = def.activation;
      rd.output_gain = def.residual_output_gain;
      residual_ = std::make_unique<koopman::KoopmanResidual<S>>("actor", rd, rng);
      break;
    }
  }
  if (!def.squashed)
    critic_ = nn::Mlp<S>("critic", nn::Mlp<S>::Def::layers(def.obs_dim, def.critic_hidden, 1, def.activation), rng);
  // The squashed mlp kind's log-std is its network's second head; the others keep a state-independent one.
  if (!(def.squashed && def.kind == PolicyKind::Mlp))
    log_std_ = Param<S>("log_std", Matrix<S>::Constant(1, def.shared_log_std ? 1 : def.act_dim,
                                                        static_cast<S>(def.log_std_init)));
  if (def.squashed) {
    squash_low_ = Eigen::Array<S, 1, Eigen::Dynamic>::Constant(def.act_dim, S(-1));
    squash_half_range_ = Eigen::Array<S, 1, Eigen::Dynamic>::Constant(def.act_dim, S(1));
    if (def.action_low.size() == def.act_dim && def.action_high.size() == def.act_dim) {
      if (!def.action_low.allFinite() || !def.action_high.allFinite() ||
          (def.action_high.array() <= def.action_low.array()).any())
        throw Error("policy: a squashed policy needs finite action bounds with low < high");
      const Eigen::VectorXd half_range = 0.5 * (def.action_high - def.action_low);
      for (Index j = 0; j < def.act_dim; ++j) {
        squash_low_(j) = static_cast<S>(def.action_low(j));
        squash_half_range_(j) = static_cast<S>(half_range(j));
      }
    }
  }
}

namespace {

/// The squashed mlp kind's log-std head: lo + (hi - lo) (tanh(raw) + 1) / 2, smooth and bounded.
template <class S>
Var<S> rescaled_log_std(Var<S> raw, double lo, double hi) {
  return static_cast<S>(lo) + static_cast<S>(0.5 * (hi - lo)) * (tanh(raw) + S(1));
}

}  // namespace

template <class S>
typename ActorCritic<S>::ActorOut ActorCritic<S>::actor(Tape<S>& t, Var<S> obs, const koopman::Transitions<S>* fit_batch) {
  ActorOut out;
  if (koopman_) {
    out.koopman = koopman_->forward(t, obs, fit_batch);
    out.mean = out.koopman.u;
  } else if (residual_) {
    out.koopman = residual_->forward(t, obs, fit_batch);
    out.mean = out.koopman.u;
  } else if (def_.squashed) {
    const Var<S> heads = actor_mlp_(t, obs);
    const Index m = def_.act_dim;
    out.mean = slice(heads, 0, 0, heads.rows(), m);
    out.log_std = rescaled_log_std(slice(heads, 0, m, heads.rows(), m), def_.log_std_min, def_.log_std_max);
    return out;
  } else {
    out.mean = actor_mlp_(t, obs);
  }
  out.log_std = log_std(t);
  return out;
}

template <class S>
Var<S> ActorCritic<S>::log_std(Tape<S>& t) {
  if (def_.squashed && def_.kind == PolicyKind::Mlp)
    throw Error("policy: the squashed mlp policy's log-std depends on the state; use actor(t, obs).log_std");
  Var<S> p = t.param(log_std_);
  if (!def_.shared_log_std) return p;
  return t.filled(1, def_.act_dim, S(0)) + p;
}

template <class S>
Var<S> ActorCritic<S>::value(Tape<S>& t, Var<S> obs) {
  if (!has_value()) throw Error("policy: a squashed (SAC) policy has no value function");
  return critic_(t, obs);
}

template <class S>
void ActorCritic<S>::mean_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> mean) {
  if (koopman_) koopman_->act_batch(obs, mean);
  else if (residual_) residual_->act_batch(obs, mean);
  else if (def_.squashed) mean = actor_mlp_.infer(obs, actor_ws_).leftCols(def_.act_dim);
  else mean = actor_mlp_.infer(obs, actor_ws_);
}

template <class S>
void ActorCritic<S>::distribution_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> mean,
                                        Eigen::Ref<Matrix<S>> log_std) {
  if (def_.squashed && def_.kind == PolicyKind::Mlp) {
    const Matrix<S>& heads = actor_mlp_.infer(obs, actor_ws_);
    const Index m = def_.act_dim;
    mean = heads.leftCols(m);
    const S lo = static_cast<S>(def_.log_std_min), half = static_cast<S>(0.5 * (def_.log_std_max - def_.log_std_min));
    log_std = (lo + half * (heads.rightCols(m).array().tanh() + S(1))).matrix();
    return;
  }
  mean_batch(obs, mean);
  const Matrix<S> row = def_.shared_log_std ? Matrix<S>::Constant(1, def_.act_dim, log_std_.value(0, 0)) : log_std_.value;
  log_std = row.replicate(obs.rows(), 1);
}

template <class S>
void ActorCritic<S>::squash_to_env(Eigen::Ref<Matrix<S>> u) const {
  if (!def_.squashed) throw Error("policy: squash_to_env() is for squashed (SAC) policies");
  for (Index i = 0; i < u.rows(); ++i)
    u.row(i) = (squash_low_ + (u.row(i).array().tanh() + S(1)) * squash_half_range_).matrix();
}

template <class S>
void ActorCritic<S>::value_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> values) {
  values = critic_.infer(obs, critic_ws_);
}

template <class S>
Matrix<S> ActorCritic<S>::std_dev() {
  if (def_.squashed && def_.kind == PolicyKind::Mlp) {
    Matrix<S> zero = Matrix<S>::Zero(1, def_.obs_dim), mean(1, def_.act_dim), log_std(1, def_.act_dim);
    distribution_batch(zero, mean, log_std);
    return log_std.array().exp();
  }
  Matrix<S> s = log_std_.value.array().exp();
  if (def_.shared_log_std) return Matrix<S>::Constant(1, def_.act_dim, s(0, 0));
  return s;
}

template <class S>
ParamGroups<S> ActorCritic<S>::groups() {
  ParamGroups<S> g;
  if (koopman_) {
    g.networks = koopman_->network_params();
    g.koopman = koopman_->koopman_params();
  } else if (residual_) {
    g.networks = residual_->koopman.network_params();
    g.koopman = residual_->koopman_params();
    g.residual = residual_->residual_params();
  } else {
    actor_mlp_.collect(g.networks);
  }
  if (has_value()) critic_.collect(g.networks);
  if (log_std_.value.size() > 0) g.networks.push_back(&log_std_);
  return g;
}

template <class S>
nn::ParamList<S> ActorCritic<S>::critic_params() {
  nn::ParamList<S> out;
  if (has_value()) critic_.collect(out);
  return out;
}

template <class S>
nn::ParamList<S> ActorCritic<S>::params() {
  ParamGroups<S> g = groups();
  nn::ParamList<S> all = g.networks;
  all.insert(all.end(), g.koopman.begin(), g.koopman.end());
  all.insert(all.end(), g.residual.begin(), g.residual.end());
  return all;
}

template class ActorCritic<float>;
template class ActorCritic<double>;

}  // namespace koop::rl
