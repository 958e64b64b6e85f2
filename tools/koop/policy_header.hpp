#pragma once
// The text of the standalone C++ header `koop export` writes: a trained policy's deterministic action as plain
// loops over constexpr arrays. It is built from plain numbers, so this part knows nothing of the tape or Eigen.

#include <optional>
#include <string>
#include <vector>

namespace koop::cli {

/// One dense layer out = activation(W in + b), W stored row per output.
struct ExportLayer {
  int in = 0, out = 0;
  std::vector<double> weight;  ///< out x in, row-major: weight[o * in + i]
  std::vector<double> bias;    ///< out entries, or empty for a layer without bias
  std::string activation;      ///< identity, tanh, relu, elu, sigmoid or softplus
};

/// A chain of layers; `name` prefixes its arrays in the header ("actor", "phi", "residual").
struct ExportNetwork {
  std::string name;
  std::string role;  ///< one line for the header's comments
  std::vector<ExportLayer> layers;
};

/// Everything the header needs: the facts for its comment, the normaliser, the networks and the LQR gains.
struct ExportedPolicy {
  std::string env, kind, checkpoint, version;
  int obs_dim = 0, act_dim = 0;
  std::vector<double> act_low, act_high;  ///< the env's action bounds (env.step clips into them)
  bool normalize_obs = true;
  std::vector<double> obs_mean, obs_var;
  double obs_var_epsilon = 0, obs_clip = 0;
  ExportNetwork network;  ///< the mlp kind's actor, or the Koopman kinds' observable phi
  bool koopman = false;   ///< u = k0 - K0 phi(x), then plus the residual when there is one
  int latent_dim = 0;
  std::vector<double> gain_k0;    ///< K0, act_dim x latent_dim, row-major
  std::vector<double> offset_k0;  ///< k0, act_dim entries
  std::optional<ExportNetwork> residual;
  bool squashed = false;  ///< SAC: the action is squash_low + (tanh(u) + 1) squash_half_range, inside the bounds
  std::vector<double> squash_low, squash_half_range;  ///< act_dim entries each, when squashed
};

/// How the header is written.
struct HeaderOptions {
  std::string namespace_name = "koop_policy";
  bool single_precision = false;  ///< float arrays and arithmetic instead of double
};

/// Throws koop::Error unless `name` can name a C++ namespace: identifiers joined by "::", none a keyword or reserved.
void check_namespace_name(const std::string& name);

/// The header's full text. Throws koop::Error if a number would not print back to the same value.
std::string policy_header_text(const ExportedPolicy& policy, const HeaderOptions& options);

}  // namespace koop::cli
