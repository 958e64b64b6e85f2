#include "koop/il/behaviour_cloning.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include <fmt/format.h>

#include "koop/core/rng.hpp"
#include "koop/nn/optim.hpp"

namespace koop::il {

namespace {

void check_counts(const char* fn, int rollouts, int steps) {
  if (rollouts < 1 || steps < 1)
    throw Error(fmt::format("{}: rollouts and steps must be positive, got {} and {}", fn, rollouts, steps));
}

void check_def(const CloneDef& d) {
  if (d.iterations < 1) throw Error(fmt::format("clone: iterations must be positive, got {}", d.iterations));
  if (d.batch_size < 1) throw Error(fmt::format("clone: batch_size must be positive, got {}", d.batch_size));
  for (double v : {d.learning_rate, d.koopman_lr, d.fit_coef, d.recons_coef, d.matrix_norm_coef})
    if (!(v >= 0 && std::isfinite(v)))
      throw Error("clone: learning rates and loss coefficients must be finite and non-negative");
}

/// Rows `rows` of m as float.
Matrix<float> gather(const Eigen::MatrixXd& m, const std::vector<Index>& rows) {
  Matrix<float> out(static_cast<Index>(rows.size()), m.cols());
  for (std::size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Index>(i)) = m.row(rows[i]).cast<float>();
  return out;
}

}  // namespace

ExpertDataset collect_expert(envs::Env& env, const Expert& expert, int rollouts, int steps, std::uint64_t seed) {
  check_counts("collect_expert", rollouts, steps);
  const Index n = env.spec().obs_dim, m = env.spec().act_dim;
  std::vector<Eigen::VectorXd> obs, act, next;
  ExpertDataset d;
  Rng rng(seed);
  Eigen::VectorXd o(n), a(m), o_next(n);
  for (int r = 0; r < rollouts; ++r) {
    env.reset_into(rng.next(), o);
    double total = 0;
    for (int t = 0; t < steps; ++t) {
      expert(o, a);
      const envs::StepInfo info = env.step_into(a, o_next);
      obs.push_back(o);
      act.push_back(a.cwiseMax(env.spec().act_low).cwiseMin(env.spec().act_high));  // what the env applied
      next.push_back(o_next);
      total += info.reward;
      o = o_next;
      if (info.done()) break;
    }
    d.returns.push_back(total);
  }
  const auto rows = static_cast<Index>(obs.size());
  d.obs.resize(rows, n);
  d.actions.resize(rows, m);
  d.next_obs.resize(rows, n);
  for (Index i = 0; i < rows; ++i) {
    d.obs.row(i) = obs[static_cast<std::size_t>(i)].transpose();
    d.actions.row(i) = act[static_cast<std::size_t>(i)].transpose();
    d.next_obs.row(i) = next[static_cast<std::size_t>(i)].transpose();
  }
  return d;
}

std::vector<double> evaluate_expert(envs::Env& env, const Expert& expert, int episodes, std::uint64_t seed) {
  check_counts("evaluate_expert", episodes, 1);
  const Index n = env.spec().obs_dim, m = env.spec().act_dim;
  Rng rng(seed);
  Eigen::VectorXd o(n), a(m);
  std::vector<double> returns;
  for (int e = 0; e < episodes; ++e) {
    env.reset_into(rng.next(), o);
    double total = 0;
    for (;;) {
      expert(o, a);
      const envs::StepInfo info = env.step_into(a, o);
      total += info.reward;
      if (info.done()) break;
    }
    returns.push_back(total);
  }
  return returns;
}

CloneResult clone(rl::ActorCritic<float>& policy, const ExpertDataset& data, const CloneDef& def,
                  const std::function<void(const CloneProgress&)>& progress) {
  check_def(def);
  const rl::ActorCriticDef& pd = policy.def();
  const Index rows = data.obs.rows();
  if (rows == 0 || data.obs.cols() != pd.obs_dim || data.actions.cols() != pd.act_dim ||
      data.actions.rows() != rows || data.next_obs.rows() != rows || data.next_obs.cols() != pd.obs_dim)
    throw Error(fmt::format("clone: the dataset ({} rows of {} observations, {} actions) does not fit a policy of {} "
                            "observations and {} actions",
                            rows, data.obs.cols(), data.actions.cols(), pd.obs_dim, pd.act_dim));
  const auto t0 = std::chrono::steady_clock::now();
  rl::ParamGroups<float> groups = policy.groups();
  nn::ParamList<float> networks = groups.networks;
  networks.insert(networks.end(), groups.residual.begin(), groups.residual.end());
  nn::Adam<float> adam({{"networks", networks, def.learning_rate}, {"koopman", groups.koopman, def.koopman_lr}}, {});
  koopman::KoopmanLqr<float>* km = policy.koopman();
  const bool recons = km && km->def().decoder && def.recons_coef > 0;

  Rng rng(def.seed);
  std::vector<Index> order(static_cast<std::size_t>(rows)), batch;
  std::iota(order.begin(), order.end(), Index{0});
  const Index batch_size = std::min(def.batch_size, rows);
  std::size_t cursor = order.size();
  Tape<float> t;
  CloneResult result;
  for (int it = 1; it <= def.iterations; ++it) {
    batch.clear();
    while (static_cast<Index>(batch.size()) < batch_size) {
      if (cursor == order.size()) {  // a fresh shuffle per pass over the data
        for (std::size_t i = order.size() - 1; i > 0; --i)
          std::swap(order[i], order[static_cast<std::size_t>(rng.below(i + 1))]);
        cursor = 0;
      }
      batch.push_back(order[cursor++]);
    }
    if (def.anneal_lr) adam.set_lr_scale(1.0 - static_cast<double>(it - 1) / def.iterations);
    t.reset();
    adam.zero_grad();
    koopman::Transitions<float> tr{t.constant(gather(data.obs, batch)), t.constant(gather(data.actions, batch)),
                                   t.constant(gather(data.next_obs, batch))};
    rl::ActorCritic<float>::ActorOut out = policy.actor(t, tr.x, km ? &tr : nullptr);
    Var<float> bc = mse(out.mean, tr.u), loss = bc;
    CloneProgress p;
    if (km) {
      Var<float> fit = km->fit_loss(t, tr, &out.koopman);
      p.fit_loss = fit.item();
      loss = add(loss, scale(fit, static_cast<float>(def.fit_coef)));
      if (recons) {
        Var<float> rec = km->recons_loss(t, tr.x, &out.koopman);
        p.recons_loss = rec.item();
        loss = add(loss, scale(rec, static_cast<float>(def.recons_coef)));
      }
      loss = add(loss, scale(km->matrix_norm_loss(t), static_cast<float>(def.matrix_norm_coef)));
    }
    if (!std::isfinite(loss.item())) throw Error(fmt::format("clone: the loss is not finite at iteration {}", it));
    t.backward(loss);
    adam.step();
    p.iteration = it;
    p.loss = loss.item();
    p.bc_loss = bc.item();
    if ((def.log_every > 0 && it % def.log_every == 0) || it == def.iterations) {
      result.log.push_back(p);
      if (progress) progress(p);
    }
  }
  // The whole dataset through the real-time path that evaluation uses.
  Matrix<float> mean(rows, pd.act_dim);
  policy.mean_batch(data.obs.cast<float>(), mean);
  result.final_bc_loss = (mean.cast<double>() - data.actions).squaredNorm() / static_cast<double>(mean.size());
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace koop::il
