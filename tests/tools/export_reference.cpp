// The reference side of export_test.sh: koop's own deterministic actions for a checkpoint, computed the way
// `koop eval --deterministic` computes them (rl::load_policy, then rl::PolicyActor), on states drawn around the
// checkpoint's normaliser statistics, half of them far beyond its clip range (or around the env's declared
// observation bounds when the run trained without normalisation).
// Usage: export_reference CHECKPOINT STATES_OUT ACTIONS_OUT [COUNT]

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "koop/rl/evaluate.hpp"
#include "koop/rl/run.hpp"

namespace {

/// Writes one row of numbers, each printed so that it reads back exactly.
void write_row(std::FILE* f, const Eigen::VectorXd& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) std::fprintf(f, "%s%.17g", i ? " " : "", v(i));
  std::fputc('\n', f);
}

int run(const std::string& checkpoint, const std::string& states_path, const std::string& actions_path, int count) {
  koop::rl::LoadedPolicy p = koop::rl::load_policy(checkpoint);
  const Eigen::Index n = p.spec.obs_dim, m = p.spec.act_dim;
  koop::rl::PolicyActor actor(*p.policy, *p.obs_norm, n, m);
  // Where states are drawn, per entry: with the normaliser, +-3 std around its mean (the clip never acts) for
  // half the states and +-4 clip ranges (far past it on both sides) for the rest; without one, the env's declared
  // bounds for half and a quarter of their width beyond them for the rest (+-10 where a bound is infinite).
  Eigen::VectorXd centre(n), inner(n), outer(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (p.obs_norm->enabled()) {
      const double std_dev = std::sqrt(p.obs_norm->stats().var()(i) + koop::rl::ObsNormalizer::kVarEpsilon);
      const double clip = std::min(p.obs_norm->clip(), 1e3);
      centre(i) = p.obs_norm->stats().mean()(i);
      inner(i) = 3 * std_dev;
      outer(i) = 4 * clip * std_dev;
    } else {
      const double low = p.spec.obs_low(i), high = p.spec.obs_high(i);
      const bool finite = std::isfinite(low) && std::isfinite(high);
      centre(i) = finite ? (low + high) / 2 : 0;
      inner(i) = finite ? (high - low) / 2 : 10;
      outer(i) = finite ? 0.75 * (high - low) : 10;
    }
  }
  koop::Rng gen(20240601);
  std::FILE* states = std::fopen(states_path.c_str(), "w");
  std::FILE* actions = std::fopen(actions_path.c_str(), "w");
  if (!states || !actions) {
    std::fprintf(stderr, "export_reference: cannot write %s or %s\n", states_path.c_str(), actions_path.c_str());
    return 1;
  }
  koop::Rng unused_noise(1);  // deterministic acting draws nothing
  Eigen::VectorXd obs(n), action(m);
  Eigen::MatrixXf normalised(1, n);
  int clipped = 0;  // states with an entry the normaliser clips, so the test can tell it covered them
  for (int s = 0; s < count; ++s) {
    for (Eigen::Index i = 0; i < n; ++i) obs(i) = centre(i) + (s < count / 2 ? inner(i) : outer(i)) * gen.uniform(-1, 1);
    actor.act(obs, true, unused_noise, action);
    write_row(states, obs);
    write_row(actions, action);
    p.obs_norm->normalize(obs.transpose(), normalised);
    clipped += p.obs_norm->enabled() && (normalised.array().abs() >= static_cast<float>(p.obs_norm->clip())).any();
  }
  std::printf("%d states, %d of them clipped by the normaliser\n", count, clipped);
  const bool ok = std::fclose(states) == 0 && std::fclose(actions) == 0;
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4 && argc != 5) {
    std::fprintf(stderr, "usage: export_reference CHECKPOINT STATES_OUT ACTIONS_OUT [COUNT]\n");
    return 2;
  }
  try {
    return run(argv[1], argv[2], argv[3], argc == 5 ? std::atoi(argv[4]) : 1000);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "export_reference: %s\n", e.what());
    return 1;
  }
}
