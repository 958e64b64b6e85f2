#pragma once
// The PPO objective's terms on the tape, for one minibatch.

#include "koop/tape/ops.hpp"

namespace koop::rl {

template <class S>
struct PpoLossTerms {
  Var<S> policy;   ///< mean of max(-A r, -A clip(r, 1 - eps, 1 + eps)), r = exp(logp - old logp)
  Var<S> value;    ///< 0.5 mean of max((v - R)^2, (v_clipped - R)^2), or 0.5 mean (v - R)^2 without clipping
  Var<S> entropy;  ///< mean entropy of the Gaussian
  Var<S> ratio;    ///< r, for the KL estimate and the clip fraction
  Var<S> log_ratio;
};

/// The terms for new log-probs (N x 1, on the tape), the rollout's log-probs, advantages, values and returns
/// (N x 1 constants), new values (N x 1) and the log-std (1 x m).
template <class S>
PpoLossTerms<S> ppo_loss_terms(Var<S> new_logprob, Var<S> old_logprob, Var<S> advantages, Var<S> values,
                               Var<S> old_values, Var<S> returns, Var<S> log_std, S clip, bool clip_value) {
  PpoLossTerms<S> l;
  l.log_ratio = new_logprob - old_logprob;
  l.ratio = exp(l.log_ratio);
  // L_clip = mean(max(-A r, -A clip(r, 1 - eps, 1 + eps)))
  l.policy = mean(maximum(-(advantages * l.ratio), -(advantages * clamp(l.ratio, 1 - clip, 1 + clip))));
  if (clip_value) {
    // L_v = 0.5 mean(max((v - R)^2, (v_clipped - R)^2)), v_clipped = v_old + clip(v - v_old, -eps, eps)
    Var<S> clipped = old_values + clamp(values - old_values, -clip, clip);
    l.value = S(0.5) * mean(maximum(square(values - returns), square(clipped - returns)));
  } else {
    l.value = S(0.5) * mean(square(values - returns));
  }
  l.entropy = mean(gaussian_entropy(log_std));
  return l;
}

}  // namespace koop::rl
