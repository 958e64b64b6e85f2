// SAC, top to bottom. One iteration = steps_per_iteration env steps; after learning_starts, every train_freq steps
// gradient_steps updates on replay batches: critics, actor (with the Koopman losses), entropy coefficient, targets.
// The details that matter (against garage's torch SAC) are marked "detail:".

#include "koop/rl/sac.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "koop/nn/params.hpp"
#include "koop/tape/op_builder.hpp"
#include "koop/rl/sac_loss.hpp"

namespace koop::rl {

namespace {

using Clock = std::chrono::steady_clock;

nn::Mlp<float> make_q(const std::string& name, const envs::EnvSpec& spec, const SacConfig& c, Rng& rng) {
  return nn::Mlp<float>(name, nn::Mlp<float>::Def::layers(spec.obs_dim + spec.act_dim, c.critic_hidden, 1, c.activation),
                        rng);
}

nn::ParamList<float> params_of(nn::Mlp<float>& a, nn::Mlp<float>& b) {
  nn::ParamList<float> out;
  a.collect(out);
  b.collect(out);
  return out;
}

/// Actor groups: networks at policy_lr, Koopman matrices at koopman_lr, the residual MLP with weight decay.
std::vector<nn::ParamGroup<float>> actor_groups(ActorCritic<float>& policy, const SacConfig& c) {
  ParamGroups<float> g = policy.groups();
  std::vector<nn::ParamGroup<float>> groups{{"networks", g.networks, c.policy_lr, 0.0}};
  if (!g.koopman.empty()) groups.push_back({"koopman", g.koopman, c.koopman_lr, 0.0});
  if (!g.residual.empty()) groups.push_back({"residual", g.residual, c.policy_lr, c.residual_weight_decay});
  return groups;
}

void fill_normal(Rng& rng, Eigen::MatrixXf& m) {
  for (Index j = 0; j < m.cols(); ++j)
    for (Index i = 0; i < m.rows(); ++i) m(i, j) = static_cast<float>(rng.normal());
}

/// Sets requires_grad on every parameter of a list (the critics are constants inside the actor's loss).
void set_requires_grad(const nn::ParamList<float>& ps, bool on) {
  for (Param<float>* p : ps) p->requires_grad = on;
}

}  // namespace

Sac::Sac(envs::VecEnv& env, ActorCritic<float>& policy, const SacConfig& config, std::uint64_t seed)
    : env_(env),
      policy_(policy),
      config_(config),
      rng_(seed ^ 0x5ac5ac5ac0ffee01ull),
      q1_(make_q("q1", env.spec(), config, rng_)),
      q2_(make_q("q2", env.spec(), config, rng_)),
      q1_target_(q1_),
      q2_target_(q2_),
      critic_params_(params_of(q1_, q2_)),
      target_params_(params_of(q1_target_, q2_target_)),
      log_alpha_("log_alpha", Matrix<float>::Constant(1, 1, static_cast<float>(std::log(config.alpha_init)))),
      actor_opt_(actor_groups(policy, config), {0.9, 0.999, config.adam_eps, false}),
      critic_opt_(critic_params_, config.q_lr, {0.9, 0.999, config.adam_eps, false}),
      alpha_opt_(nn::ParamList<float>{&log_alpha_}, config.alpha_lr, {0.9, 0.999, config.adam_eps, false}),
      replay_(config.buffer_size, env.spec().obs_dim, env.spec().act_dim),
      obs_norm_(env.spec().obs_dim, 10.0, false),
      pool_(config.update_threads) {
  if (!policy.def().squashed) throw Error("sac: the policy must be squashed (ActorCriticDef::squashed)");
  if (config.num_envs != env.num_envs())
    throw Error(fmt::format("sac: config has {} envs but the vector env has {}", config.num_envs, env.num_envs()));
  if (config.steps_per_iteration % config.num_envs != 0)
    throw Error(fmt::format("sac: steps_per_iteration ({}) must be a multiple of num_envs ({})",
                            config.steps_per_iteration, config.num_envs));
  for (std::size_t i = 0; i < target_params_.size(); ++i) target_params_[i]->name += "_target";
  actor_params_ = actor_opt_.params();
  q1_.collect(q_params_[0]);
  q2_.collect(q_params_[1]);
  log_alpha_.grad = Matrix<float>::Zero(1, 1);
  // detail: the target entropy is -dim(A) unless set.
  target_entropy_ = config.auto_target_entropy ? -static_cast<double>(env.spec().act_dim) : config.target_entropy;
  const Index n = env.spec().obs_dim, m = env.spec().act_dim, e = env.num_envs();
  obs_raw_ = env.reset(seed);
  obs_.resize(e, n);
  obs_norm_.normalize(obs_raw_, obs_);
  mean_.resize(e, m);
  log_std_.resize(e, m);
  u_.resize(e, m);
  squashed_.resize(e, m);
  actions_env_.resize(e, m);
  noise_.resize(config.batch_size, m);
  noise_next_.resize(config.batch_size, m);
}

int Sac::num_iterations() const {
  return static_cast<int>(std::max<std::int64_t>(1, config_.total_steps / config_.steps_per_iteration));
}

double Sac::alpha() const { return std::exp(static_cast<double>(log_alpha_.value(0, 0))); }

IterationStats Sac::iterate() {
  IterationStats s;
  s.iteration = iteration_ + 1;
  s.policy_loss = s.value_loss = s.entropy = NAN;  // until the first update
  collect(s);
  ++iteration_;
  s.env_steps = env_steps_;
  s.alpha = alpha();
  s.updates_per_second = s.updates > 0 ? s.updates / std::max(s.update_seconds, 1e-9) : NAN;
  for (const Param<float>* p : critic_params_)
    if (!p->value.allFinite()) throw Error(fmt::format("the critic diverged: parameter {} is not finite", p->name));
  if (koopman::KoopmanLqr<float>* kp = policy_.koopman()) {
    const koopman::KoopmanLqr<float>::Diagnostics d = kp->diagnostics();
    s.spectral_radius_a = d.spectral_radius_a;
    s.s0_norm = d.s0_norm;
  }
  return s;
}

// ----- collect -----

void Sac::collect(IterationStats& s) {
  const Index e = env_.num_envs(), m = env_.spec().act_dim;
  const std::uint64_t guard_before = tape_.guard_stats().events(), non_finite_before = tape_.guard_stats().non_finite;
  double sums[8] = {0, 0, 0, 0, 0, 0, 0, 0};  // critic, actor, entropy, q, alpha loss, fit, recons, norm
  const auto t_start = Clock::now();
  for (int step = 0; step < config_.steps_per_iteration / e; ++step) {
    // detail: before learning_starts, uniform random actions in the squashed space (u = atanh(a) is stored);
    // then a = tanh(u), u ~ N(mean(s), std(s)).
    if (config_.random_start && env_steps_ < config_.learning_starts) {
      for (Index i = 0; i < e; ++i)
        for (Index j = 0; j < m; ++j) {
          const double a = std::clamp(rng_.uniform(-1.0, 1.0), -1.0 + 1e-6, 1.0 - 1e-6);
          u_(i, j) = static_cast<float>(std::atanh(a));
        }
    } else {
      policy_.distribution_batch(obs_, mean_, log_std_);
      for (Index i = 0; i < e; ++i)
        for (Index j = 0; j < m; ++j)
          u_(i, j) = mean_(i, j) + std::exp(log_std_(i, j)) * static_cast<float>(rng_.normal());
    }
    squashed_ = u_;
    policy_.squash_to_env(squashed_);  // detail: the env's action is tanh(u) mapped affinely onto its bounds
    actions_env_ = squashed_.cast<double>();
    const envs::VecStep& out = env_.step(actions_env_);
    for (Index i = 0; i < e; ++i) {
      // detail: a time-limit end bootstraps from the episode's real last observation (terminal only when the task
      // ended it); a physics error's zeroed observation is no successor, so that transition is not stored.
      if (out.physics_error(i)) {
        ++s.masked_transitions;
        continue;
      }
      const bool ended = out.terminated(i) || out.truncated(i);
      next_row_ = (ended ? out.final_observations.row(i) : out.observations.row(i)).cast<float>();
      replay_.add(obs_.row(i), u_.row(i), static_cast<float>(out.rewards(i)), next_row_, out.terminated(i));
    }
    for (const envs::EpisodeRecord& ep : out.finished) {
      s.episode_returns.push_back(ep.episode_return);
      s.episode_lengths.push_back(ep.length);
      s.physics_errors += ep.physics_error;
    }
    obs_raw_ = out.observations;
    obs_norm_.normalize(obs_raw_, obs_);
    env_steps_ += e;

    // detail: gradient_steps updates every train_freq steps once learning_starts steps are collected.
    if (env_steps_ < config_.learning_starts || replay_.size() < config_.batch_size) continue;
    if ((step + 1) % config_.train_freq != 0) continue;
    const auto t0 = Clock::now();
    for (int g = 0; g < config_.gradient_steps; ++g) {
      replay_.sample(rng_, config_.batch_size, batch_);
      IterationStats one;
      if (!update(batch_, one)) {
        ++s.skipped_updates;
        continue;
      }
      ++s.updates;
      const double vals[8] = {one.value_loss, one.policy_loss, one.entropy, one.q_mean,
                              one.alpha_loss, one.fit_loss, one.recons_loss, one.matrix_norm_loss};
      for (int k = 0; k < 8; ++k) sums[k] += vals[k];
    }
    s.update_seconds += seconds_since(t0);
  }
  s.rollout_seconds = seconds_since(t_start) - s.update_seconds;
  if (s.updates > 0) {
    double* outs[8] = {&s.value_loss, &s.policy_loss, &s.entropy, &s.q_mean,
                       &s.alpha_loss, &s.fit_loss, &s.recons_loss, &s.matrix_norm_loss};
    for (int k = 0; k < 8; ++k) *outs[k] = sums[k] / s.updates;
  }
  s.guard_events = tape_.guard_stats().events() - guard_before;
  s.non_finite_events = tape_.guard_stats().non_finite - non_finite_before;
}

// ----- update -----

namespace {

/// min(Q1, Q2)(s, a~) as one node of the actor's tape: the value `q` and its row-wise gradient in a~, `dq_da` (the
/// selected critic's row; at a tie the first), both computed on the critics' own tapes. Each row of a~ gets the
/// row's adjoint times its gradient row.
Var<float> min_q_node(Var<float> a, const Eigen::MatrixXf& q, const Eigen::MatrixXf* dq_da) {
  OpBuilder<float> t(a);
  Var<float> y = t.make("min_q", a.rows(), 1, {a});
  t.out(y) = q;
  return t.rule(y, [a, y, dq_da](OpBuilder<float>& t) {
    t.add_adj(a, (dq_da->array().colwise() * t.adj(y).col(0).array()).matrix());
  });
}

}  // namespace

bool Sac::update(const ReplayBatch& b, IterationStats& s) {
  Tape<float>& t = tape_;
  const float gamma = static_cast<float>(config_.gamma), alpha = static_cast<float>(this->alpha());
  const auto coef = [](double c) { return static_cast<float>(c); };
  koopman::KoopmanLqr<float>* kp = policy_.koopman();
  nn::Mlp<float>* critics[2] = {&q1_, &q2_};
  nn::Mlp<float>* targets[2] = {&q1_target_, &q2_target_};
  const Index n = b.obs.cols();

  // The actor's two passes read only its own parameters, which change at its step at the end, so both come first:
  // a' ~ pi(. | s') for the targets, without gradient, on a tape of its own, and a~ = tanh(mean + std eps) on s,
  // recorded for the actor's step (with the batch's exact (x, u, x') for the Koopman fit; the actor encodes x and
  // x' together). The mlp actor has no state of its own, so its two passes run side by side; the Koopman actors
  // share their solver's scratch and run them in turn. Either way the numbers are the same.
  t.reset();
  Tape<float>& nt = next_tape_;
  nt.reset();
  const std::uint64_t non_finite_at_start = t.guard_stats().non_finite,
                      next_non_finite_at_start = nt.guard_stats().non_finite;
  fill_normal(rng_, noise_next_);
  fill_normal(rng_, noise_);
  Var<float> log_pi_next;
  auto actor_next = [&] {
    NoGrad<float> no_grad(nt);
    typename ActorCritic<float>::ActorOut next = policy_.actor(nt, nt.constant(b.next_obs));
    Var<float> u_next = next.mean + exp(next.log_std) * nt.constant(noise_next_);
    log_pi_next = squashed_log_prob(u_next, next.mean, next.log_std);
    sa_next_.resize(b.obs.rows(), n + b.actions.cols());
    sa_next_ << b.next_obs, u_next.value().array().tanh().matrix();
  };
  Var<float> obs = t.constant(b.obs);
  koopman::Transitions<float> tr;
  const bool fits = kp && config_.fit_coef != 0;
  if (fits) tr = {obs, t.constant(b.actions), t.constant(b.next_obs)};
  typename ActorCritic<float>::ActorOut act;
  Var<float> u_new, log_pi, a_new;
  auto actor_now = [&] {
    act = policy_.actor(t, obs, fits ? &tr : nullptr);
    u_new = act.mean + exp(act.log_std) * t.constant(noise_);
    log_pi = squashed_log_prob(u_new, act.mean, act.log_std);
    a_new = tanh(u_new);
  };
  if (kp) {
    actor_next();
    actor_now();
  } else {
    auto both = [&](int i) { i == 0 ? actor_now() : actor_next(); };
    pool_.for_each(2, both);
  }

  // Soft target. detail: y = r + gamma (1 - terminal) (min(Q1', Q2')(s', a') - alpha log pi(a' | s')), a' from the
  // current actor and Q' the target critics; no gradient flows into y.
  if (nt.guard_stats().non_finite != next_non_finite_at_start) return false;
  auto target_q = [&](int i) { q_next_[i] = targets[i]->infer(sa_next_, target_ws_[i]); };
  pool_.for_each(2, target_q);
  y_ = (b.rewards.array() + gamma * (1.0f - b.terminals.array()) *
                                (q_next_[0].array().min(q_next_[1].array()) - alpha * log_pi_next.value().array()))
           .matrix();

  // Critics, one per worker on its own tape. detail: each regresses on y, mean (Q_i(s, a) - y)^2, with a = tanh(u)
  // of the stored u; a step whose loss or gradient is not finite is skipped as a whole.
  sa_.resize(b.obs.rows(), n + b.actions.cols());
  sa_ << b.obs, b.actions.array().tanh().matrix();
  critic_opt_.zero_grad();
  auto critic_step = [&](int i) {
    Tape<float>& qt = q_tapes_[i];
    qt.reset();
    Var<float> q = (*critics[i])(qt, qt.constant(sa_));
    Var<float> loss = critic_loss(q, qt.constant(y_));
    qt.backward(loss);
    q_loss_[i] = loss.item();
    q_mean_[i] = q.value().mean();
    q_finite_[i] = std::isfinite(q_loss_[i]) && nn::clip_grad_norm(q_params_[i], 0.0).finite;
  };
  pool_.for_each(2, critic_step);
  if (!q_finite_[0] || !q_finite_[1]) {
    critic_opt_.zero_grad();
    return false;
  }
  critic_opt_.step();
  s.value_loss = q_loss_[0] + q_loss_[1];
  s.q_mean = q_mean_[0];

  // Actor. detail: a~ = tanh(mean + std eps) reparameterised (above); each critic, a constant here, gives
  // min(Q1, Q2)(s, a~) its value and its gradient in a~ on its own worker; the Koopman losses on the batch's exact
  // (x, u, x') join.
  auto critic_gradient = [&](int i) {
    Tape<float>& qt = q_tapes_[i];
    qt.reset();
    set_requires_grad(q_params_[i], false);
    Var<float> a_leaf = qt.leaf(a_new.value(), true);
    Var<float> q = (*critics[i])(qt, concat({qt.constant(b.obs), a_leaf}, Dim::Cols));
    qt.backward(sum(q));  // the critic acts row by row: row r of the gradient is dQ(s_r, a_r) / da_r
    set_requires_grad(q_params_[i], true);
    q_new_[i] = q.value();
    dq_da_[i] = a_leaf.grad();
  };
  pool_.for_each(2, critic_gradient);
  dq_da_min_.resize(dq_da_[0].rows(), dq_da_[0].cols());
  for (Index r = 0; r < dq_da_min_.rows(); ++r)
    dq_da_min_.row(r) = q_new_[0](r, 0) <= q_new_[1](r, 0) ? dq_da_[0].row(r) : dq_da_[1].row(r);
  q_min_ = q_new_[0].cwiseMin(q_new_[1]);
  Var<float> min_q = min_q_node(a_new, q_min_, &dq_da_min_);
  Var<float> la = actor_loss(log_pi, min_q, alpha);
  Var<float> loss = la, fit, recons, norm;
  if (kp) {
    if (fits) loss += coef(config_.fit_coef) * (fit = kp->fit_loss(t, tr, &act.koopman));
    if (kp->def().decoder && config_.recons_coef != 0)
      loss += coef(config_.recons_coef) * (recons = kp->recons_loss(t, obs, &act.koopman));
    if (config_.matrix_norm_coef != 0) loss += coef(config_.matrix_norm_coef) * (norm = kp->matrix_norm_loss(t));
  }
  actor_opt_.zero_grad();
  t.backward(loss);
  if (!std::isfinite(loss.item()) || !nn::clip_grad_norm(actor_params_, 0.0).finite ||
      t.guard_stats().non_finite != non_finite_at_start) {
    actor_opt_.zero_grad();
    return false;
  }
  actor_opt_.step();
  const double mean_log_pi = log_pi.value().mean();
  s.policy_loss = la.item();
  s.entropy = -mean_log_pi;
  if (fit.valid()) s.fit_loss = fit.item();
  if (recons.valid()) s.recons_loss = recons.item();
  if (norm.valid()) s.matrix_norm_loss = norm.item();

  // Entropy coefficient. detail: J(log alpha) = -log alpha (log pi + target entropy), averaged over the batch; its
  // gradient is written directly (one scalar), then Adam steps log alpha.
  s.alpha_loss = -static_cast<double>(log_alpha_.value(0, 0)) * (mean_log_pi + target_entropy_);
  if (config_.autotune) {
    log_alpha_.grad(0, 0) = static_cast<float>(-(mean_log_pi + target_entropy_));
    alpha_opt_.step();
  }

  // Targets. detail: Polyak averaging theta' <- tau theta + (1 - tau) theta' after every gradient step.
  const float tau = static_cast<float>(config_.tau);
  for (std::size_t i = 0; i < critic_params_.size(); ++i) {
    Matrix<float>& target = target_params_[i]->value;
    target *= 1.0f - tau;
    target += tau * critic_params_[i]->value;
  }
  return true;
}

// ----- state -----

void Sac::save(nn::Archive& a) const { save(a, config_.save_replay_buffer); }

void Sac::save(nn::Archive& a, bool with_replay) const {
  actor_opt_.save_state(a, "sac/optim_actor/");
  critic_opt_.save_state(a, "sac/optim_critic/");
  alpha_opt_.save_state(a, "sac/optim_alpha/");
  nn::save_params(a, critic_params_, "sac/critic/");
  nn::save_params(a, target_params_, "sac/target/");
  a.put<float>("sac/log_alpha", log_alpha_.value);
  obs_norm_.save(a, "obs_norm/");
  replay_.save(a, "sac/replay/", with_replay);
  const std::array<std::uint64_t, 6> st = rng_.state();
  for (std::size_t i = 0; i < st.size(); ++i) a.put_int(fmt::format("sac/rng/{}", i), static_cast<std::int64_t>(st[i]));
  a.put_int("sac/iteration", iteration_);
  a.put_int("sac/env_steps", env_steps_);
  a.put<double>("sac/obs_raw", obs_raw_);
}

void Sac::load(const nn::Archive& a) {
  const Eigen::MatrixXd& obs = a.get<double>("sac/obs_raw");
  if (obs.rows() != obs_raw_.rows() || obs.cols() != obs_raw_.cols())
    throw Error(fmt::format("checkpoint holds {} envs x {} observations, this run has {} x {}", obs.rows(), obs.cols(),
                            obs_raw_.rows(), obs_raw_.cols()));
  const std::int64_t steps = a.get_int("sac/env_steps"), iteration = a.get_int("sac/iteration");
  if (steps != iteration * config_.steps_per_iteration)
    throw Error(fmt::format("the checkpoint's {} env steps do not match its iteration {}", steps, iteration));
  const Matrix<float>& log_alpha = a.get<float>("sac/log_alpha");
  if (log_alpha.rows() != 1 || log_alpha.cols() != 1) throw Error("entry 'sac/log_alpha' should hold one number");
  replay_.load(a, "sac/replay/");
  actor_opt_.load_state(a, "sac/optim_actor/");
  critic_opt_.load_state(a, "sac/optim_critic/");
  alpha_opt_.load_state(a, "sac/optim_alpha/");
  nn::load_params(a, critic_params_, "sac/critic/");
  nn::load_params(a, target_params_, "sac/target/");
  log_alpha_.value = log_alpha;
  std::array<std::uint64_t, 6> st{};
  for (std::size_t i = 0; i < st.size(); ++i) st[i] = static_cast<std::uint64_t>(a.get_int(fmt::format("sac/rng/{}", i)));
  rng_.set_state(st);
  iteration_ = static_cast<int>(iteration);
  env_steps_ = steps;
  obs_raw_ = obs;
  obs_norm_.normalize(obs_raw_, obs_);
}

}  // namespace koop::rl
