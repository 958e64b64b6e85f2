// PPO, top to bottom. One iteration = rollout (the real-time inference path, no tape) + GAE + update epochs of
// minibatch gradient steps on the tape. The details that matter (against CleanRL's ppo_continuous_action.py) are marked "detail:".

#include "koop/rl/ppo.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <numeric>

#include <fmt/format.h>

#include "koop/nn/params.hpp"
#include "koop/rl/gae.hpp"
#include "koop/rl/ppo_loss.hpp"

namespace koop::rl {

namespace {

using Clock = std::chrono::steady_clock;

/// Parameter groups: networks at the base rate, Koopman matrices at theirs, the residual MLP with weight decay.
std::vector<nn::ParamGroup<float>> optimiser_groups(ActorCritic<float>& policy, const PpoConfig& c) {
  ParamGroups<float> g = policy.groups();
  std::vector<nn::ParamGroup<float>> groups{{"networks", g.networks, c.learning_rate, 0.0}};
  if (!g.koopman.empty()) groups.push_back({"koopman", g.koopman, c.koopman_lr, 0.0});
  if (!g.residual.empty()) groups.push_back({"residual", g.residual, c.learning_rate, c.residual_weight_decay});
  return groups;
}

/// The gradient-clipping groups: actor networks (and log-std), critic, Koopman matrices, residual MLP.
std::vector<nn::ParamList<float>> clip_groups(ActorCritic<float>& policy) {
  ParamGroups<float> g = policy.groups();
  const nn::ParamList<float> critic = policy.critic_params();
  nn::ParamList<float> actor;
  for (Param<float>* p : g.networks)
    if (std::find(critic.begin(), critic.end(), p) == critic.end()) actor.push_back(p);
  return {actor, critic, g.koopman, g.residual};
}

/// log N(a; mean, std) summed over action dimensions, row by row (the same formula as the tape's op).
void gaussian_log_prob_rows(const Eigen::MatrixXf& a, const Eigen::MatrixXf& mean, const Eigen::RowVectorXf& std_dev,
                            Eigen::Ref<Eigen::VectorXf> out) {
  const float half_log_2pi = 0.5f * std::log(2.0f * std::numbers::pi_v<float>);
  const float log_std_sum = std_dev.array().log().sum();
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    const float quad = ((a.row(i) - mean.row(i)).array() / std_dev.array()).square().sum();
    out(i) = -0.5f * quad - log_std_sum - half_log_2pi * static_cast<float>(a.cols());
  }
}

}  // namespace

void use_shuffled_fit_pairs(const Eigen::MatrixXf& obs, Eigen::MatrixXf& next, Eigen::MatrixXf& mask) {
  const Index rows = obs.rows();
  if (rows == 0) return;
  next.topRows(rows - 1) = obs.bottomRows(rows - 1);
  mask.setOnes();
  mask(rows - 1, 0) = 0;
}

Ppo::Ppo(envs::VecEnv& env, ActorCritic<float>& policy, const PpoConfig& config, std::uint64_t seed)
    : env_(env),
      policy_(policy),
      config_(config),
      optimizer_(optimiser_groups(policy, config), {0.9, 0.999, config.adam_eps, false}),
      params_(policy.params()),
      clip_groups_(clip_groups(policy)),
      obs_norm_(env.spec().obs_dim, config.obs_clip, config.normalize_obs),
      reward_scaler_(env.num_envs(), config.gamma, config.reward_clip, config.scale_reward),
      rng_(seed ^ 0x5eedc0ffee123457ull) {
  std::size_t grouped = 0;
  for (const nn::ParamList<float>& g : clip_groups_) grouped += g.size();
  if (grouped != params_.size())  // the global clip combines the groups' norms: they must cover every parameter once
    throw Error(fmt::format("ppo: the clip groups hold {} parameters, the policy {}", grouped, params_.size()));
  if (config.num_envs != env.num_envs())
    throw Error(fmt::format("ppo: config has {} envs but the vector env has {}", config.num_envs, env.num_envs()));
  const Index batch = steps_per_iteration();
  if (config.num_minibatches < 1 || batch % config.num_minibatches != 0)
    throw Error(fmt::format("ppo: the batch of {} steps does not split into {} minibatches", batch,
                            config.num_minibatches));
  const Index n = env.spec().obs_dim, m = env.spec().act_dim, e = env.num_envs(), t = config.num_steps;
  obs_raw_ = env.reset(seed);
  obs_norm_.update(obs_raw_);
  obs_.resize(e, n);
  obs_norm_.normalize(obs_raw_, obs_);
  buf_obs_.resize(batch, n);
  buf_next_obs_.resize(batch, n);
  buf_actions_.resize(batch, m);
  buf_clipped_.resize(batch, m);
  buf_logprob_.resize(batch);
  buf_fit_mask_.resize(batch);
  for (Eigen::MatrixXd* b : {&buf_rewards_, &buf_values_, &buf_terminated_, &buf_truncated_, &buf_truncated_values_})
    b->setZero(t, e);
}

int Ppo::num_iterations() const {
  return static_cast<int>(std::max<std::int64_t>(1, config_.total_steps / steps_per_iteration()));
}

IterationStats Ppo::iterate() {
  IterationStats s;
  s.iteration = iteration_ + 1;
  // detail: learning rate annealed linearly to 0 over the run, for every parameter group alike.
  s.lr_scale = config_.anneal_lr ? 1.0 - static_cast<double>(iteration_) / num_iterations() : 1.0;
  optimizer_.set_lr_scale(s.lr_scale);
  auto t0 = Clock::now();
  rollout(s);
  s.rollout_seconds = seconds_since(t0);
  t0 = Clock::now();
  update(s);
  s.update_seconds = seconds_since(t0);
  s.updates_per_second = s.updates / std::max(s.update_seconds, 1e-9);
  ++iteration_;
  s.env_steps = iteration_ * steps_per_iteration();
  return s;
}

// ----- rollout -----

void Ppo::rollout(IterationStats& s) {
  const Index e = env_.num_envs(), n = env_.spec().obs_dim, m = env_.spec().act_dim;
  const Eigen::RowVectorXf std_dev = policy_.std_dev().row(0);
  const Eigen::RowVectorXf low = env_.spec().act_low.cast<float>().transpose();
  const Eigen::RowVectorXf high = env_.spec().act_high.cast<float>().transpose();
  Eigen::MatrixXf mean(e, m), actions(e, m), values(e, 1), final_norm(e, n), final_values(e, 1);
  Eigen::VectorXf logprob(e);
  for (int step = 0; step < config_.num_steps; ++step) {
    const Index row = step * e;
    buf_obs_.middleRows(row, e) = obs_;
    policy_.mean_batch(obs_, mean);
    policy_.value_batch(obs_, values);
    // detail: a Gaussian around the mean with a state-independent std; the unclipped sample is stored, and the
    // env clips it to its bounds.
    for (Index i = 0; i < e; ++i)
      for (Index j = 0; j < m; ++j) actions(i, j) = mean(i, j) + std_dev(j) * static_cast<float>(rng_.normal());
    gaussian_log_prob_rows(actions, mean, std_dev, logprob);
    buf_actions_.middleRows(row, e) = actions;
    buf_clipped_.middleRows(row, e) = actions.cwiseMax(low.replicate(e, 1)).cwiseMin(high.replicate(e, 1));
    buf_logprob_.segment(row, e) = logprob;
    buf_values_.row(step) = values.col(0).cast<double>().transpose();

    const envs::VecStep& out = env_.step(actions.cast<double>());
    buf_fit_mask_.segment(row, e).setOnes();
    for (const envs::EpisodeRecord& ep : out.finished) {
      s.episode_returns.push_back(ep.episode_return);
      s.episode_lengths.push_back(ep.length);
      s.physics_errors += ep.physics_error;
      // detail: a physics error zeroes the final observation; it is no successor of x, so the fit loss skips it.
      if (ep.physics_error) {
        buf_fit_mask_(row + ep.env_index) = 0;
        ++s.masked_transitions;
      }
    }
    Eigen::VectorXd rewards = out.rewards;
    // detail: rewards divided by the running std of the discounted return, then clipped.
    reward_scaler_.scale(rewards, out.terminated || out.truncated);
    buf_rewards_.row(step) = rewards.transpose();
    buf_terminated_.row(step) = out.terminated.cast<double>().transpose();
    buf_truncated_.row(step) = out.truncated.cast<double>().transpose();

    // detail: observations standardised by running statistics (updated with every new observation), clipped.
    obs_raw_ = out.observations;
    obs_norm_.update(obs_raw_);
    obs_norm_.normalize(obs_raw_, obs_);
    buf_next_obs_.middleRows(row, e) = obs_;
    if ((out.terminated || out.truncated).any()) {
      obs_norm_.normalize(out.final_observations, final_norm);
      policy_.value_batch(final_norm, final_values);
      for (Index i = 0; i < e; ++i) {
        if (!out.terminated(i) && !out.truncated(i)) continue;
        buf_next_obs_.row(row + i) = final_norm.row(i);  // the transition's real successor, not the reset state
        buf_truncated_values_(step, i) = final_values(i, 0);
      }
    }
  }
}

// ----- update -----

void Ppo::update(IterationStats& s) {
  const Index e = env_.num_envs(), batch = steps_per_iteration(), m = env_.spec().act_dim;
  const Index mb_size = batch / config_.num_minibatches;
  const Index n = env_.spec().obs_dim;

  // detail: GAE with bootstrapping from V(final obs) when the time limit ended an episode.
  GaeInput in{buf_rewards_, buf_values_, buf_terminated_, buf_truncated_, buf_truncated_values_, {}};
  Eigen::MatrixXf last_values(e, 1);
  policy_.value_batch(obs_, last_values);
  in.last_values = last_values.col(0).cast<double>();
  GaeOutput g = gae(in, config_.gamma, config_.gae_lambda, config_.bootstrap_truncation);
  // Step-major T x N matrices flattened to rows t * N + env (transpose, then column-major order).
  auto flatten = [](const Eigen::MatrixXd& tn) {
    Eigen::MatrixXd nt = tn.transpose();
    return Eigen::Map<const Eigen::VectorXd>(nt.data(), nt.size()).cast<float>().eval();
  };
  buf_advantages_ = flatten(g.advantages);
  buf_returns_ = flatten(g.returns);
  buf_old_values_ = flatten(buf_values_);

  std::vector<Index> order(static_cast<std::size_t>(batch));
  std::iota(order.begin(), order.end(), Index{0});
  Eigen::MatrixXf mb_obs(mb_size, n), mb_next(mb_size, n), mb_act(mb_size, m), mb_clipped(mb_size, m);
  Eigen::MatrixXf mb_logprob(mb_size, 1), mb_adv(mb_size, 1), mb_ret(mb_size, 1), mb_oldv(mb_size, 1);
  Eigen::MatrixXf mb_mask(mb_size, 1);
  const bool any_masked = s.masked_transitions > 0 || config_.fit_shuffled_pairs;
  koopman::KoopmanLqr<float>* kp = policy_.koopman();
  const float clip = static_cast<float>(config_.clip_coef);
  const std::uint64_t guard_before = tape_.guard_stats().events();
  const std::uint64_t non_finite_before = tape_.guard_stats().non_finite;
  double group_norm_sums[4] = {0, 0, 0, 0};
  int clipped = 0;
  int updates = 0;
  bool stop = false;

  for (int epoch = 0; epoch < config_.update_epochs && !stop; ++epoch) {
    for (Index i = batch - 1; i > 0; --i) std::swap(order[static_cast<std::size_t>(i)], order[rng_.below(i + 1)]);
    for (Index start = 0; start < batch; start += mb_size) {
      for (Index r = 0; r < mb_size; ++r) {
        const Index k = order[static_cast<std::size_t>(start + r)];
        mb_obs.row(r) = buf_obs_.row(k);
        mb_next.row(r) = buf_next_obs_.row(k);
        mb_act.row(r) = buf_actions_.row(k);
        mb_clipped.row(r) = buf_clipped_.row(k);
        mb_logprob(r, 0) = buf_logprob_(k);
        mb_adv(r, 0) = buf_advantages_(k);
        mb_ret(r, 0) = buf_returns_(k);
        mb_oldv(r, 0) = buf_old_values_(k);
        mb_mask(r, 0) = buf_fit_mask_(k);
      }
      // Off by default: the official code's pairing of the Koopman fit (see PpoConfig::fit_shuffled_pairs).
      if (config_.fit_shuffled_pairs) use_shuffled_fit_pairs(mb_obs, mb_next, mb_mask);
      // detail: advantages standardised per minibatch.
      if (config_.norm_adv) {
        const float mu = mb_adv.mean();
        const float sd = std::sqrt((mb_adv.array() - mu).square().sum() / static_cast<float>(std::max<Index>(1, mb_size - 1)));
        mb_adv = ((mb_adv.array() - mu) / (sd + 1e-8f)).matrix();
      }

      Tape<float>& t = tape_;
      t.reset();
      const std::uint64_t non_finite_at_start = t.guard_stats().non_finite;
      optimizer_.zero_grad();
      Var<float> obs = t.constant(mb_obs);
      // The minibatch's transitions (x, clipped u, x') for the Koopman fit; the actor encodes x and x' together.
      koopman::Transitions<float> tr;
      const bool fits = kp && config_.fit_coef != 0;
      if (fits) tr = {obs, t.constant(mb_clipped), t.constant(mb_next)};
      typename ActorCritic<float>::ActorOut actor = policy_.actor(t, obs, fits ? &tr : nullptr);
      Var<float> log_std = policy_.log_std(t);
      Var<float> new_logprob = gaussian_log_prob(t.constant(mb_act), actor.mean, log_std);
      // detail: the clipped surrogate and the value loss clipped around the rollout's values (ppo_loss.hpp).
      PpoLossTerms<float> terms =
          ppo_loss_terms(new_logprob, t.constant(mb_logprob), t.constant(mb_adv), policy_.value(t, obs),
                         t.constant(mb_oldv), t.constant(mb_ret), log_std, clip, config_.clip_vloss);
      const auto coef = [](double c) { return static_cast<float>(c); };
      Var<float> loss = terms.policy - coef(config_.ent_coef) * terms.entropy + coef(config_.vf_coef) * terms.value;
      // The Koopman auxiliary losses (paper Eq. 20) on this minibatch's transitions (x, clipped u, x').
      Var<float> fit, recons, norm;
      if (kp) {
        if (fits) {
          fit = kp->fit_loss(t, tr, &actor.koopman, any_masked ? t.constant(mb_mask) : Var<float>{});
          loss += coef(config_.fit_coef) * fit;
        }
        if (kp->def().decoder && config_.recons_coef != 0) {
          recons = kp->recons_loss(t, obs, &actor.koopman);
          loss += coef(config_.recons_coef) * recons;
        }
        if (config_.matrix_norm_coef != 0) {
          norm = kp->matrix_norm_loss(t);
          loss += coef(config_.matrix_norm_coef) * norm;
        }
      }
      t.backward(loss);
      if (gradient_hook_) gradient_hook_(t);
      // detail: the gradient norm of each group before clipping (logged), then one global clip over every
      // parameter (or, with clip_per_group, one clip per group).
      double group_norms[4] = {0, 0, 0, 0}, total_sq = 0;
      bool finite = std::isfinite(loss.item()), any_clipped = false;
      for (std::size_t g = 0; g < clip_groups_.size(); ++g) {
        if (clip_groups_[g].empty()) continue;
        const nn::GradNorm gg = nn::clip_grad_norm(clip_groups_[g], config_.clip_per_group ? config_.max_grad_norm : 0.0);
        group_norms[g] = gg.norm;
        total_sq += gg.norm * gg.norm;
        finite = finite && gg.finite;
        any_clipped = any_clipped || gg.clipped;
      }
      if (finite && !config_.clip_per_group) {
        // The groups partition the parameters, so their norms combine into the global one: no second pass.
        const nn::GradNorm gn = nn::clip_grad_norm(params_, config_.max_grad_norm, std::sqrt(total_sq));
        finite = gn.finite;
        any_clipped = gn.clipped;
      }
      // detail: skip the whole step when the loss or a gradient is not finite, or when a guarded solve or the
      // Riccati node met a non-finite value: they zero such adjoints, and the gradient left would be partial.
      if (!finite || t.guard_stats().non_finite != non_finite_at_start) {
        ++s.skipped_updates;
        optimizer_.zero_grad();
        continue;
      }
      optimizer_.step();
      for (int g = 0; g < 4; ++g) group_norm_sums[g] += group_norms[g];
      clipped += any_clipped;

      const Eigen::ArrayXf r = terms.ratio.value().col(0).array(), lr = terms.log_ratio.value().col(0).array();
      const double kl = ((r - 1) - lr).mean();
      ++updates;
      s.policy_loss += terms.policy.item();
      s.value_loss += terms.value.item();
      s.entropy += terms.entropy.item();
      s.approx_kl += kl;
      s.clip_fraction += ((r - 1).abs() > clip).cast<float>().mean();
      s.grad_norm += std::sqrt(total_sq);
      if (fit.valid()) s.fit_loss += fit.item();
      if (recons.valid()) s.recons_loss += recons.item();
      if (norm.valid()) s.matrix_norm_loss += norm.item();
      // detail: optional early stop once the policy moved too far from the rollout's.
      if (config_.target_kl > 0 && kl > config_.target_kl) {
        stop = true;
        break;
      }
    }
  }
  if (updates > 0) {
    for (double* x : {&s.policy_loss, &s.value_loss, &s.entropy, &s.approx_kl, &s.clip_fraction, &s.grad_norm,
                      &s.fit_loss, &s.recons_loss, &s.matrix_norm_loss})
      *x /= updates;
    double* group_out[4] = {&s.grad_norm_actor, &s.grad_norm_critic, &s.grad_norm_koopman, &s.grad_norm_residual};
    for (std::size_t g = 0; g < 4; ++g)
      if (!clip_groups_[g].empty()) *group_out[g] = group_norm_sums[g] / updates;
    s.grad_clipped_fraction = static_cast<double>(clipped) / updates;
  }
  s.updates = updates;
  s.guard_events = tape_.guard_stats().events() - guard_before;
  s.non_finite_events = tape_.guard_stats().non_finite - non_finite_before;
  if (kp) {
    const koopman::KoopmanLqr<float>::Diagnostics d = kp->diagnostics();
    s.spectral_radius_a = d.spectral_radius_a;
    s.s0_norm = d.s0_norm;
  }
  const Eigen::ArrayXf y = buf_returns_.array(), pred = buf_old_values_.array();
  const float var_y = (y - y.mean()).square().mean();
  s.explained_variance = var_y > 0 ? 1.0 - ((y - pred) - (y - pred).mean()).square().mean() / var_y : 0.0;
}

// ----- state -----

void Ppo::save(nn::Archive& a) const {
  optimizer_.save_state(a, "optim/");
  obs_norm_.save(a, "obs_norm/");
  reward_scaler_.save(a, "reward_scale/");
  const std::array<std::uint64_t, 6> st = rng_.state();
  for (std::size_t i = 0; i < st.size(); ++i) a.put_int(fmt::format("ppo/rng/{}", i), static_cast<std::int64_t>(st[i]));
  a.put_int("ppo/iteration", iteration_);
  a.put<double>("ppo/obs_raw", obs_raw_);
}

void Ppo::load(const nn::Archive& a) {
  const Eigen::MatrixXd& obs = a.get<double>("ppo/obs_raw");
  if (obs.rows() != obs_raw_.rows() || obs.cols() != obs_raw_.cols())
    throw Error(fmt::format("checkpoint holds {} envs x {} observations, this run has {} x {}", obs.rows(), obs.cols(),
                            obs_raw_.rows(), obs_raw_.cols()));
  optimizer_.load_state(a, "optim/");
  obs_norm_.load(a, "obs_norm/");
  reward_scaler_.load(a, "reward_scale/");
  std::array<std::uint64_t, 6> st{};
  for (std::size_t i = 0; i < st.size(); ++i) st[i] = static_cast<std::uint64_t>(a.get_int(fmt::format("ppo/rng/{}", i)));
  rng_.set_state(st);
  iteration_ = static_cast<int>(a.get_int("ppo/iteration"));
  obs_raw_ = obs;
  obs_norm_.normalize(obs_raw_, obs_);
}

}  // namespace koop::rl
