// `koop export`: writes a checkpoint's policy as a standalone C++ header, so a controller can run it without the
// tape, Eigen or koop (the header's text is made in policy_header.cpp).

#include <filesystem>
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "koop/core/abi_config.hpp"
#include "koop/core/atomic_file.hpp"
#include "koop/rl/run.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/policy_header.hpp"

namespace koop::cli {

namespace {

struct ExportArgs {
  std::string checkpoint, out;
  HeaderOptions header;
};

/// A network's layers with each weight matrix turned [output][input], as the header's loops read it.
ExportNetwork export_network(const nn::Mlp<float>& mlp, const std::string& name, const std::string& role) {
  ExportNetwork net{name, role, {}};
  for (std::size_t l = 0; l < mlp.layers.size(); ++l) {
    const nn::Linear<float>& layer = mlp.layers[l];
    ExportLayer e;
    e.in = static_cast<int>(layer.in());
    e.out = static_cast<int>(layer.out());
    for (Index o = 0; o < layer.out(); ++o)
      for (Index i = 0; i < layer.in(); ++i) e.weight.push_back(layer.weight.value(i, o));
    // A layer without bias adds nothing; zeros keep the header to one layer form and change no result.
    for (Index o = 0; o < layer.out(); ++o) e.bias.push_back(layer.bias.value.size() ? layer.bias.value(0, o) : 0.0);
    e.activation = nn::activation_name(l + 1 < mlp.layers.size() ? mlp.hidden : mlp.output);
    net.layers.push_back(std::move(e));
  }
  return net;
}

/// A vector's entries.
std::vector<double> column(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

/// What `koop eval --deterministic` computes from a loaded checkpoint, as plain numbers.
ExportedPolicy describe(rl::LoadedPolicy& p, const std::string& checkpoint) {
  ExportedPolicy e;
  e.env = p.config.env;
  e.kind = rl::policy_kind_name(p.config.policy.kind);
  e.checkpoint = checkpoint;
  e.version = KOOP_VERSION;
  e.obs_dim = p.spec.obs_dim;
  e.act_dim = p.spec.act_dim;
  e.act_low = column(p.spec.act_low);
  e.act_high = column(p.spec.act_high);
  e.normalize_obs = p.obs_norm->enabled();
  e.obs_mean = column(p.obs_norm->stats().mean());
  e.obs_var = column(p.obs_norm->stats().var());
  e.obs_var_epsilon = rl::ObsNormalizer::kVarEpsilon;
  e.obs_clip = p.obs_norm->clip();
  if (koopman::KoopmanLqr<float>* k = p.policy->koopman()) {
    if (!k->cache_fresh()) k->refresh();  // the gains act() would use
    e.koopman = true;
    e.latent_dim = static_cast<int>(k->def().latent_dim);
    e.network = export_network(k->phi, "phi", "the observable phi(x)");
    const Matrix<float>& gain = k->cached_gain();
    for (Index i = 0; i < gain.rows(); ++i)
      for (Index j = 0; j < gain.cols(); ++j) e.gain_k0.push_back(gain(i, j));
    const Matrix<float>& offset = k->cached_feedforward();
    for (Index i = 0; i < offset.rows(); ++i) e.offset_k0.push_back(offset(i, 0));
    if (const nn::Mlp<float>* r = p.policy->residual_mlp())
      e.residual = export_network(*r, "residual", "the residual MLP, added to u");
  } else {
    e.network = export_network(*p.policy->mean_mlp(), "actor", "the mean action");
    if (p.policy->def().squashed) {
      // SAC's mlp actor has a second head, the log-std: the deterministic action reads the mean head only.
      ExportLayer& last = e.network.layers.back();
      last.out = e.act_dim;
      last.weight.resize(static_cast<std::size_t>(last.out * last.in));
      last.bias.resize(static_cast<std::size_t>(last.out));
    }
  }
  if (p.policy->def().squashed) {
    e.squashed = true;
    for (int j = 0; j < e.act_dim; ++j) {
      e.squash_low.push_back(p.policy->squash_low()(j));
      e.squash_half_range.push_back(p.policy->squash_half_range()(j));
    }
  }
  return e;
}

int run_export(const ExportArgs& a) {
  check_namespace_name(a.header.namespace_name);
  std::error_code ec;
  if (std::filesystem::equivalent(a.checkpoint, a.out, ec))
    throw Error(fmt::format("-o {} is the checkpoint itself; name another file", a.out));
  rl::LoadedPolicy p = rl::load_policy(a.checkpoint);
  const ExportedPolicy e = describe(p, a.checkpoint);
  write_file_atomically(a.out, policy_header_text(e, a.header));
  std::cout << fmt::format("wrote {}: {} {} policy, {} observations -> {} actions, {}\n", a.out, e.env, e.kind,
                           e.obs_dim, e.act_dim, a.header.single_precision ? "float" : "double");
  return 0;
}

}  // namespace

void add_export(CLI::App& app, Runner& run) {
  auto a = std::make_shared<ExportArgs>();
  CLI::App* sub = app.add_subcommand("export", "write a trained policy as a standalone C++ header");
  sub->add_option("--checkpoint", a->checkpoint, "checkpoint file (RUN_DIR/checkpoints/best.koop)")->required();
  sub->add_option("-o,--out", a->out, "the header to write (e.g. policy.hpp)")->required();
  sub->add_option("--namespace", a->header.namespace_name, "C++ namespace of the header (default koop_policy)");
  sub->add_flag("--float", a->header.single_precision, "float weights and arithmetic instead of double");
  sub->callback([a, &run] { run = [a] { return run_export(*a); }; });
}

}  // namespace koop::cli
