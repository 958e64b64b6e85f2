#include "rl/actor_critic.hpp"

#include <fmt/format.h>

namespace koop::rl {

PolicyKind policy_kind_from_name(const std::string& name) {
  if (name == "mlp") return PolicyKind::Mlp;
  if (name == "koopman") return PolicyKind::Koopman;
  if (name == "koopman-residual") return PolicyKind::KoopmanResidual;
  throw Error(fmt::format("unknown policy '{}' (known: mlp, koopman, koopman-residual)", name));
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
  switch (def.kind) {
    case PolicyKind::Mlp:
      actor_mlp_ = nn::Mlp<S>("actor", nn::Mlp<S>::Def::layers(def.obs_dim, def.actor_hidden, def.act_dim, def.activation,
                                                  def.actor_output_gain),
                              rng);
      break;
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
  critic_ = nn::Mlp<S>("critic", nn::Mlp<S>::Def::layers(def.obs_dim, def.critic_hidden, 1, def.activation), rng);
  log_std_ = Param<S>("log_std", Matrix<S>::Constant(1, def.shared_log_std ? 1 : def.act_dim,
                                                      static_cast<S>(def.log_std_init)));
}

template <class S>
typename ActorCritic<S>::ActorOut ActorCritic<S>::actor(Tape<S>& t, Var<S> obs) {
  ActorOut out;
  if (koopman_) {
    out.koopman = koopman_->forward(t, obs);
    out.mean = out.koopman.u;
  } else if (residual_) {
    out.koopman = residual_->forward(t, obs);
    out.mean = out.koopman.u;
  } else {
    out.mean = actor_mlp_(t, obs);
  }
  return out;
}

template <class S>
Var<S> ActorCritic<S>::log_std(Tape<S>& t) {
  Var<S> p = t.param(log_std_);
  if (!def_.shared_log_std) return p;
  return t.filled(1, def_.act_dim, S(0)) + p;
}

template <class S>
Var<S> ActorCritic<S>::value(Tape<S>& t, Var<S> obs) {
  return critic_(t, obs);
}

template <class S>
void ActorCritic<S>::mean_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> mean) {
  if (koopman_) koopman_->act_batch(obs, mean);
  else if (residual_) residual_->act_batch(obs, mean);
  else mean = actor_mlp_.infer(obs, actor_ws_);
}

template <class S>
void ActorCritic<S>::value_batch(const Eigen::Ref<const Matrix<S>>& obs, Eigen::Ref<Matrix<S>> values) {
  values = critic_.infer(obs, critic_ws_);
}

template <class S>
Matrix<S> ActorCritic<S>::std_dev() const {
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
  critic_.collect(g.networks);
  g.networks.push_back(&log_std_);
  return g;
}

template <class S>
nn::ParamList<S> ActorCritic<S>::critic_params() {
  nn::ParamList<S> out;
  critic_.collect(out);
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
