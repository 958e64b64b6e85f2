#include "koop/rl/config.hpp"

#include <toml++/toml.h>

#include <charconv>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include <fmt/format.h>

#include "koop/core/text.hpp"
#include "koop/rl/run_dir.hpp"

namespace koop::rl {

namespace {

/// A value as read from TOML or from a command line, before it is checked against the key's type.
struct Raw {
  enum Kind { Integer, Float, Boolean, Text, IntList } kind = Text;
  std::int64_t i = 0;
  double f = 0;
  bool b = false;
  std::string s;
  std::vector<std::int64_t> list;

  static Raw integer(std::int64_t v) {
    Raw r;
    r.kind = Integer;
    r.i = v;
    return r;
  }
  static Raw number(double v) {
    Raw r;
    r.kind = Float;
    r.f = v;
    return r;
  }
  static Raw boolean(bool v) {
    Raw r;
    r.kind = Boolean;
    r.b = v;
    return r;
  }
  static Raw text(std::string v) {
    Raw r;
    r.s = std::move(v);
    return r;
  }
  static Raw ints() {
    Raw r;
    r.kind = IntList;
    return r;
  }
};

/// One configuration key: its allowed values (for messages and --list-keys), how to set it from a raw value, and
/// how to write it as TOML.
struct Field {
  std::string key;
  std::string allowed;
  std::function<void(const Raw&)> set;  // throws a message without location; the caller adds it
  std::function<std::string()> show;
};

[[noreturn]] void type_error(const std::string& expected) { throw Error(fmt::format("must be {}", expected)); }

double as_float(const Raw& r, const std::string& allowed) {
  if (r.kind == Raw::Float) return r.f;
  if (r.kind == Raw::Integer) return static_cast<double>(r.i);
  type_error(allowed);
}

std::int64_t as_int(const Raw& r, const std::string& allowed) {
  if (r.kind != Raw::Integer) type_error(allowed);
  return r.i;
}

std::string int_range(std::int64_t min, std::int64_t max) { return fmt::format("an integer in [{}, {}]", min, max); }

/// An integer key. The value is range-checked as a 64-bit integer before it is narrowed into `T`, so nothing wraps.
template <class T>
Field int_field(std::string key, T& ref, std::int64_t min, std::int64_t max) {
  if (!std::in_range<T>(min) || !std::in_range<T>(max))
    throw std::logic_error(fmt::format("config key {}: range [{}, {}] does not fit its type", key, min, max));
  const std::string allowed = int_range(min, max);
  return {key, allowed,
          [&ref, min, max, allowed](const Raw& r) {
            const std::int64_t v = as_int(r, allowed);
            if (v < min || v > max) throw Error(fmt::format("must be {} (got {})", allowed, v));
            ref = static_cast<T>(v);
          },
          [&ref] { return fmt::format("{}", ref); }};
}

/// The interval a float key accepts; an infinite end means unbounded on that side (values are always finite).
struct Interval {
  double lo, hi;
  bool lo_open = false, hi_open = false;
  std::string note = "";  ///< appended to the description, e.g. what a special value means

  bool contains(double v) const {
    if (!std::isfinite(v)) return false;
    return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
  std::string describe() const {
    std::string d;
    if (std::isinf(lo) && std::isinf(hi))
      d = "a finite number";
    else if (std::isinf(lo))
      d = fmt::format("a number {} {}", hi_open ? "below" : "at most", hi);
    else if (std::isinf(hi))
      d = fmt::format("a finite number {} {}", lo_open ? "greater than" : "at least", lo);
    else
      d = fmt::format("a number in {}{}, {}{}", lo_open ? '(' : '[', lo, hi, hi_open ? ')' : ']');
    return note.empty() ? d : d + " " + note;
  }
};

constexpr double kInf = std::numeric_limits<double>::infinity();

Field float_field(std::string key, double& ref, Interval range) {
  const std::string allowed = range.describe();
  return {key, allowed,
          [&ref, range, allowed](const Raw& r) {
            const double v = as_float(r, allowed);
            if (!range.contains(v)) throw Error(fmt::format("must be {} (got {})", allowed, v));
            ref = v;
          },
          [&ref] { return fmt::format("{}", ref); }};
}

Field bool_field(std::string key, bool& ref) {
  return {key, "true or false",
          [&ref](const Raw& r) {
            if (r.kind != Raw::Boolean) type_error("true or false");
            ref = r.b;
          },
          [&ref] { return std::string(ref ? "true" : "false"); }};
}

std::string toml_string(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') out += '\\';
    out += ch;
  }
  return out + "\"";
}

/// A string key whose values are checked by `parse` (which throws with the list of valid values).
template <class T>
Field enum_field(std::string key, T& ref, std::string allowed, std::function<T(const std::string&)> parse,
                 std::function<std::string(T)> name) {
  return {key, allowed,
          [&ref, parse](const Raw& r) {
            if (r.kind != Raw::Text) type_error("a string");
            ref = parse(r.s);
          },
          [&ref, name] { return toml_string(name(ref)); }};
}

Field string_field(std::string key, std::string& ref, std::string allowed) {
  Field f;
  f.key = key;
  f.allowed = allowed;
  f.set = [&ref](const Raw& r) {
    if (r.kind != Raw::Text) type_error("a string");
    ref = r.s;
  };
  f.show = [&ref] { return toml_string(ref); };
  return f;
}

// Upper bounds far above any useful run, low enough that sizes and their products stay allocatable and every
// counter fits its type.
constexpr std::int64_t kMaxWidth = 16384, kMaxLayers = 16;
constexpr std::int64_t kMaxLatentDim = 1024, kMaxHorizon = 10000;
constexpr std::int64_t kMaxEnvs = 4096, kMaxThreads = 1024, kMaxEpochs = 100000, kMaxEvalEpisodes = 1000000;
constexpr std::int64_t kMaxBatch = std::int64_t{1} << 24;           // env steps per iteration, and rollout length
constexpr std::int64_t kMaxTotalSteps = std::int64_t{1} << 50;      // about 10^15
constexpr std::int64_t kMaxNetworkWeights = std::int64_t{1} << 26;  // the weights of one network's hidden layers
constexpr double kMaxCoef = 1e6;  // loss coefficients: a larger one overflows the float loss
constexpr std::int64_t kMaxRiccatiEntries = std::int64_t{1} << 26; // latent_dim^2 x horizon

Field widths_field(std::string key, std::vector<Index>& ref) {
  const std::string allowed =
      fmt::format("a list of at most {} layer widths, each an integer in [1, {}], e.g. [64, 64]", kMaxLayers, kMaxWidth);
  return {key, allowed,
          [&ref, allowed](const Raw& r) {
            if (r.kind != Raw::IntList) type_error(allowed);
            if (static_cast<std::int64_t>(r.list.size()) > kMaxLayers)
              throw Error(fmt::format("must be {} (got {} layers)", allowed, r.list.size()));
            std::vector<Index> out;
            for (std::int64_t v : r.list) {
              if (v < 1 || v > kMaxWidth) throw Error(fmt::format("must be {} (got a width of {})", allowed, v));
              out.push_back(static_cast<Index>(v));
            }
            std::int64_t weights = 0;  // between hidden layers; each factor is bounded, so the sum cannot overflow
            for (std::size_t i = 1; i < out.size(); ++i) weights += out[i - 1] * out[i];
            if (weights > kMaxNetworkWeights)
              throw Error(fmt::format("must be layers of at most {} weights in all (got {})", kMaxNetworkWeights, weights));
            ref = out;
          },
          [&ref] {
            std::string s = "[";
            for (std::size_t i = 0; i < ref.size(); ++i) s += fmt::format("{}{}", i ? ", " : "", ref[i]);
            return s + "]";
          }};
}

OnDivergence on_divergence_from_name(const std::string& s) {
  if (s == "fail") return OnDivergence::Fail;
  if (s == "stop") return OnDivergence::Stop;
  throw Error(fmt::format("unknown divergence handling '{}' (known: fail, stop)", shown(s)));
}

std::string on_divergence_name(OnDivergence d) { return d == OnDivergence::Fail ? "fail" : "stop"; }

std::vector<Field> fields(TrainConfig& c) {
  ActorCriticDef& p = c.policy;
  auto& k = c.policy.koopman;
  PpoConfig& o = c.ppo;
  SacConfig& q = c.sac;
  std::function<nn::Activation(const std::string&)> act_parse = [](const std::string& s) {
    return nn::activation_from_name(s);
  };
  std::function<std::string(nn::Activation)> act_name = [](nn::Activation a) { return nn::activation_name(a); };
  const std::string activations = "one of identity, tanh, relu, elu, sigmoid, softplus";
  const double int_max = std::numeric_limits<int>::max();
  return {
      string_field("env.name", c.env, "the name of a registered env"),
      enum_field<PolicyKind>("policy.kind", p.kind, "one of mlp, koopman, koopman-residual", policy_kind_from_name,
                             policy_kind_name),
      widths_field("policy.actor_hidden", p.actor_hidden),
      widths_field("policy.critic_hidden", p.critic_hidden),
      enum_field<nn::Activation>("policy.activation", p.activation, activations, act_parse, act_name),
      float_field("policy.actor_output_gain", p.actor_output_gain, {0, 100}),
      float_field("policy.log_std_init", p.log_std_init, {-20, 20}),
      bool_field("policy.shared_log_std", p.shared_log_std),
      float_field("policy.residual_output_gain", p.residual_output_gain, {0, 100}),
      int_field("koopman.latent_dim", k.latent_dim, 1, kMaxLatentDim),
      int_field("koopman.horizon", k.horizon, 1, kMaxHorizon),
      widths_field("koopman.phi_hidden", k.phi_hidden),
      enum_field<nn::Activation>("koopman.activation", k.activation, activations, act_parse, act_name),
      bool_field("koopman.decoder", k.decoder),
      widths_field("koopman.decoder_hidden", k.decoder_hidden),
      enum_field<koopman::GoalMode>(
          "koopman.goal", k.goal, "one of latent, state, origin", koopman::goal_mode_from_name,
          [](koopman::GoalMode g) {
            return std::string(g == koopman::GoalMode::Latent ? "latent" : g == koopman::GoalMode::State ? "state" : "origin");
          }),
      bool_field("koopman.learn_r", k.learn_r),
      bool_field("koopman.full_q", k.full_q),
      enum_field<koopman::Dynamics>("koopman.dynamics", k.dynamics, "one of dense, block-diagonal",
                                    koopman::dynamics_from_name, koopman::dynamics_name),
      int_field("koopman.real_eigenvalues", k.real_eigenvalues, -1, kMaxLatentDim),  // -1: latent_dim % 2
      float_field("koopman.max_eigen_magnitude", k.max_eigen_magnitude,
                  {0, 100, false, false, "(block-diagonal: every |eigenvalue| stays below it; 0 leaves them free)"}),
      float_field("koopman.a_init_std", k.a_init_std, {-kInf, 10, false, false, "(a negative value means 1/sqrt(k))"}),
      float_field("koopman.b_init_std", k.b_init_std, {-kInf, 10, false, false, "(a negative value means 1/sqrt(k))"}),
      float_field("koopman.log_q_init", k.log_q_init, {-20, 20}),
      float_field("koopman.log_r_init", k.log_r_init, {-20, 20}),
      float_field("koopman.guard_max_condition", k.guard.max_condition,
                  {1, kInf, false, false, "(a solve whose condition estimate is above it is regularised)"}),
      float_field("koopman.guard_clip_norm", k.guard.clip_norm, {0, kInf, true}),
      int_field("koopman.guard_max_tries", k.guard.max_tries, 0, 64),
      enum_field<std::string>(
          "train.algo", c.algo, "one of ppo, sac",
          [](const std::string& s) {
            if (s != "ppo" && s != "sac") throw Error(fmt::format("unknown algo '{}' (known: ppo, sac)", shown(s)));
            return s;
          },
          [](std::string s) { return s; }),
      int_field("train.seed", c.seed, 0, std::numeric_limits<std::int64_t>::max()),
      int_field("train.threads", c.threads, 1, kMaxThreads),
      int_field("train.checkpoint_every", c.checkpoint_every, 1, static_cast<std::int64_t>(int_max)),
      int_field("train.eval_episodes", c.eval_episodes, 0, kMaxEvalEpisodes),
      enum_field<OnDivergence>("train.on_divergence", c.on_divergence, "one of fail, stop",
                               on_divergence_from_name, on_divergence_name),
      int_field("ppo.num_envs", o.num_envs, 1, kMaxEnvs),
      int_field("ppo.num_steps", o.num_steps, 1, kMaxBatch),
      int_field("ppo.total_steps", o.total_steps, 1, kMaxTotalSteps),
      float_field("ppo.learning_rate", o.learning_rate, {0, 1, true}),
      float_field("ppo.koopman_lr", o.koopman_lr, {0, 1, false, false, "(0 freezes A, B, Q, R and the goal)"}),
      float_field("ppo.residual_weight_decay", o.residual_weight_decay, {0, 1}),
      float_field("ppo.adam_eps", o.adam_eps, {1e-30, 1}),  // float: smaller would round to 0
      bool_field("ppo.anneal_lr", o.anneal_lr),
      float_field("ppo.gamma", o.gamma, {0, 1}),
      float_field("ppo.gae_lambda", o.gae_lambda, {0, 1}),
      int_field("ppo.num_minibatches", o.num_minibatches, 1, kMaxBatch),
      int_field("ppo.update_epochs", o.update_epochs, 1, kMaxEpochs),
      bool_field("ppo.norm_adv", o.norm_adv),
      float_field("ppo.clip_coef", o.clip_coef, {0, 1, true}),
      bool_field("ppo.clip_vloss", o.clip_vloss),
      float_field("ppo.ent_coef", o.ent_coef, {0, kMaxCoef}),
      float_field("ppo.vf_coef", o.vf_coef, {0, kMaxCoef}),
      float_field("ppo.max_grad_norm", o.max_grad_norm, {-kInf, kInf, false, false, "(0 or less turns clipping off)"}),
      bool_field("ppo.clip_per_group", o.clip_per_group),
      float_field("ppo.target_kl", o.target_kl, {0, kInf, false, false, "(0 turns the early stop off)"}),
      bool_field("ppo.normalize_obs", o.normalize_obs),
      float_field("ppo.obs_clip", o.obs_clip, {0, kInf, true}),
      bool_field("ppo.scale_reward", o.scale_reward),
      float_field("ppo.reward_clip", o.reward_clip, {0, kInf, true}),
      bool_field("ppo.bootstrap_truncation", o.bootstrap_truncation),
      float_field("ppo.fit_coef", o.fit_coef, {0, kMaxCoef}),
      bool_field("ppo.fit_shuffled_pairs", o.fit_shuffled_pairs),
      float_field("ppo.recons_coef", o.recons_coef, {0, kMaxCoef}),
      float_field("ppo.matrix_norm_coef", o.matrix_norm_coef, {0, kMaxCoef}),
      int_field("sac.num_envs", q.num_envs, 1, kMaxEnvs),
      int_field("sac.total_steps", q.total_steps, 1, kMaxTotalSteps),
      int_field("sac.steps_per_iteration", q.steps_per_iteration, 1, kMaxBatch),
      widths_field("sac.actor_hidden", q.actor_hidden),
      widths_field("sac.critic_hidden", q.critic_hidden),
      enum_field<nn::Activation>("sac.activation", q.activation, activations, act_parse, act_name),
      int_field("sac.buffer_size", q.buffer_size, 1, kMaxBatch * 16),
      int_field("sac.batch_size", q.batch_size, 1, kMaxBatch),
      int_field("sac.learning_starts", q.learning_starts, 0, kMaxTotalSteps),
      bool_field("sac.random_start", q.random_start),
      int_field("sac.train_freq", q.train_freq, 1, kMaxBatch),
      int_field("sac.gradient_steps", q.gradient_steps, 1, kMaxBatch),
      float_field("sac.gamma", q.gamma, {0, 1}),
      float_field("sac.tau", q.tau, {0, 1, true}),
      float_field("sac.policy_lr", q.policy_lr, {0, 1, true}),
      float_field("sac.q_lr", q.q_lr, {0, 1, true}),
      float_field("sac.alpha_lr", q.alpha_lr, {0, 1, true}),
      float_field("sac.koopman_lr", q.koopman_lr, {0, 1, false, false, "(0 freezes A, B, Q, R and the goal)"}),
      float_field("sac.residual_weight_decay", q.residual_weight_decay, {0, 1}),
      float_field("sac.adam_eps", q.adam_eps, {1e-30, 1}),
      bool_field("sac.autotune", q.autotune),
      float_field("sac.alpha_init", q.alpha_init, {1e-8, 1e4}),
      bool_field("sac.auto_target_entropy", q.auto_target_entropy),
      float_field("sac.target_entropy", q.target_entropy,
                  {-1e4, 1e4, false, false, "(used when auto_target_entropy is false)"}),
      float_field("sac.fit_coef", q.fit_coef, {0, kMaxCoef}),
      float_field("sac.recons_coef", q.recons_coef, {0, kMaxCoef}),
      float_field("sac.matrix_norm_coef", q.matrix_norm_coef, {0, kMaxCoef}),
      float_field("sac.log_std_min", p.log_std_min, {-20, 20}),
      float_field("sac.log_std_max", p.log_std_max, {-20, 20}),
      bool_field("sac.save_replay_buffer", q.save_replay_buffer),
      int_field("sac.update_threads", q.update_threads, 1, 2),
  };
}

Field* find_field(std::vector<Field>& fs, const std::string& key) {
  for (Field& f : fs)
    if (f.key == key) return &f;
  return nullptr;
}

[[noreturn]] void unknown_key(const std::string& where, const std::string& key) {
  std::string section = key.substr(0, key.find('.'));
  std::string known;
  for (const std::string& k : config_keys())
    if (k.rfind(section + ".", 0) == 0) known += (known.empty() ? "" : ", ") + k;
  if (known.empty())
    known = "sections: env, policy, koopman, train, ppo, sac";
  throw Error(fmt::format("{}unknown key '{}' (known: {})", where, shown(key), known));
}

/// A TOML value as a Raw, or nullopt-like failure via the Text kind with an explanation.
bool to_raw(const toml::node& n, Raw& out) {
  if (auto v = n.value_exact<std::int64_t>()) {
    out = Raw::integer(*v);
  } else if (auto d = n.value_exact<double>()) {
    out = Raw::number(*d);
  } else if (auto b = n.value_exact<bool>()) {
    out = Raw::boolean(*b);
  } else if (auto s = n.value_exact<std::string>()) {
    out = Raw::text(*s);
  } else if (const toml::array* arr = n.as_array()) {
    out = Raw::ints();
    for (const toml::node& e : *arr) {
      auto v = e.value_exact<std::int64_t>();
      if (!v) return false;
      out.list.push_back(*v);
    }
  } else {
    return false;
  }
  return true;
}

std::string location(const std::string& source, const toml::node& n) {
  return fmt::format("{}:{}:{}: ", source, n.source().begin.line, n.source().begin.column);
}

/// An option value as the string the env registry parses.
std::string option_text(const toml::node& n) {
  if (auto b = n.value_exact<bool>()) return *b ? "true" : "false";
  if (auto i = n.value_exact<std::int64_t>()) return std::to_string(*i);
  if (auto d = n.value_exact<double>()) return fmt::format("{}", *d);
  if (auto s = n.value_exact<std::string>()) return *s;
  return "";
}

Raw parse_text_value(const std::string& text) {
  std::string v = text;
  auto trim = [](std::string s) {
    const auto a = s.find_first_not_of(" \t"), b = s.find_last_not_of(" \t");
    return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
  };
  v = trim(v);
  if (v == "true" || v == "false") return Raw::boolean(v == "true");
  std::int64_t i = 0;
  auto [ip, iec] = std::from_chars(v.data(), v.data() + v.size(), i);
  if (iec == std::errc() && ip == v.data() + v.size() && !v.empty()) return Raw::integer(i);
  double d = 0;
  auto [dp, dec] = std::from_chars(v.data(), v.data() + v.size(), d);
  if (dec == std::errc() && dp == v.data() + v.size() && !v.empty()) return Raw::number(d);
  std::string list = v;
  if (!list.empty() && list.front() == '[' && list.back() == ']') {
    list = trim(list.substr(1, list.size() - 2));
    if (list.empty()) return Raw::ints();  // [] is an empty list, as in TOML (a width list: no hidden layers)
  }
  if (!list.empty() && list.find_first_not_of("0123456789, -") == std::string::npos) {
    Raw r = Raw::ints();
    std::stringstream ss(list);
    std::string item;
    while (std::getline(ss, item, ',')) {
      item = trim(item);
      std::int64_t x = 0;
      auto [p, ec] = std::from_chars(item.data(), item.data() + item.size(), x);
      if (ec != std::errc() || p != item.data() + item.size()) return Raw::text(v);
      r.list.push_back(x);
    }
    return r;
  }
  if (v.size() >= 2 && v.front() == '"' && v.back() == '"') v = v.substr(1, v.size() - 2);
  return Raw::text(v);
}

}  // namespace

void apply_toml(TrainConfig& c, const std::string& text, const std::string& source) {
  toml::table doc;
  try {
    doc = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}:{}: {}", source, e.source().begin.line, e.source().begin.column, e.description()));
  }
  std::vector<Field> fs = fields(c);
  for (auto&& [section_key, section_node] : doc) {
    const std::string section(section_key.str());
    const toml::table* section_table = section_node.as_table();
    if (!section_table)
      throw Error(fmt::format("{}'{}' must be a section ([{}])", location(source, section_node), section, section));
    for (auto&& [key, node] : *section_table) {
      const std::string full = section + "." + std::string(key.str());
      if (full == "env.options") {
        const toml::table* opts = node.as_table();
        if (!opts) throw Error(fmt::format("{}env.options must be a table", location(source, node)));
        for (auto&& [name, value] : *opts) {
          const std::string text_value = option_text(value);
          if (text_value.empty()) throw Error(fmt::format("{}env option '{}' must be a value", location(source, value), name.str()));
          c.env_options[std::string(name.str())] = text_value;
        }
        continue;
      }
      Field* f = find_field(fs, full);
      if (!f) unknown_key(fmt::format("{}:{}:{}: ", source, key.source().begin.line, key.source().begin.column), full);
      Raw raw;
      if (!to_raw(node, raw)) throw Error(fmt::format("{}'{}' has a value of an unsupported type", location(source, node), full));
      try {
        f->set(raw);
      } catch (const Error& e) {
        throw Error(fmt::format("{}'{}' {}", location(source, node), full, e.what()));
      }
    }
  }
}

void apply_toml_file(TrainConfig& c, const std::string& path) {
  // Checked before opening: a FIFO would block the open, a device or a directory would read forever or fail oddly.
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) throw Error(fmt::format("cannot read config file {}: no such file", path));
  if (!std::filesystem::is_regular_file(status)) throw Error(fmt::format("config file {}: not a regular file", path));
  if (std::filesystem::file_size(path, ec) > (1u << 24))
    throw Error(fmt::format("config file {}: larger than 16 MiB, not a koop config", path));
  std::ifstream f(path);
  if (!f) throw Error(fmt::format("cannot read config file {}", path));
  std::stringstream ss;
  ss << f.rdbuf();
  apply_toml(c, ss.str(), path);
}

void apply_override(TrainConfig& c, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw Error(fmt::format("--set '{}': expected key=value, e.g. ppo.num_envs=8", shown(assignment)));
  std::string key = assignment.substr(0, eq);
  const std::string value = assignment.substr(eq + 1);
  if (key.rfind("env.options.", 0) == 0) {
    c.env_options[key.substr(12)] = value;
    return;
  }
  std::vector<Field> fs = fields(c);
  Field* f = find_field(fs, key);
  if (!f) unknown_key("--set: ", key);
  try {
    f->set(parse_text_value(value));
  } catch (const Error& e) {
    throw Error(fmt::format("--set {}: '{}' {}", shown(assignment), shown(key), e.what()));
  }
}

std::string to_toml(const TrainConfig& c) {
  TrainConfig copy = c;
  std::vector<Field> fs = fields(copy);
  std::string out = std::string(kConfigTomlHeader) + "\n";
  std::string section;
  for (const Field& f : fs) {
    const std::string s = f.key.substr(0, f.key.find('.'));
    if (s != section) {
      out += fmt::format("\n[{}]\n", s);
      section = s;
    }
    out += fmt::format("{} = {}\n", f.key.substr(f.key.find('.') + 1), f.show());
    if (f.key == "env.name" && !c.env_options.empty()) {
      out += "\n[env.options]\n";
      for (const auto& [k, v] : c.env_options) out += fmt::format("{} = {}\n", k, toml_string(v));
    }
  }
  return out;
}

std::vector<std::string> config_keys() {
  TrainConfig c;
  std::vector<std::string> keys;
  for (const Field& f : fields(c)) keys.push_back(f.key);
  return keys;
}

std::vector<std::pair<std::string, std::string>> config_key_ranges() {
  TrainConfig c;
  std::vector<std::pair<std::string, std::string>> out;
  for (const Field& f : fields(c)) out.emplace_back(f.key, f.allowed);
  return out;
}

std::vector<std::string> differing_keys(const TrainConfig& a, const TrainConfig& b) {
  TrainConfig ca = a, cb = b;
  const std::vector<Field> fa = fields(ca), fb = fields(cb);
  std::vector<std::string> out;
  for (std::size_t i = 0; i < fa.size(); ++i)
    if (fa[i].show() != fb[i].show()) out.push_back(fa[i].key);
  if (a.env_options != b.env_options) out.push_back("env.options");
  return out;
}

std::int64_t total_steps(const TrainConfig& c) { return c.algo == "sac" ? c.sac.total_steps : c.ppo.total_steps; }
std::string total_steps_key(const TrainConfig& c) { return c.algo == "sac" ? "sac.total_steps" : "ppo.total_steps"; }
std::string num_envs_key(const TrainConfig& c) { return c.algo == "sac" ? "sac.num_envs" : "ppo.num_envs"; }

namespace {

void validate_sac(const TrainConfig& c) {
  const SacConfig& q = c.sac;
  if (q.steps_per_iteration % q.num_envs != 0)
    throw Error(fmt::format("sac.steps_per_iteration = {} must be a multiple of sac.num_envs = {}",
                            q.steps_per_iteration, q.num_envs));
  const std::int64_t iterations = q.total_steps / q.steps_per_iteration;
  if (iterations > std::numeric_limits<int>::max())
    throw Error(fmt::format("sac.total_steps = {} is {} iterations of {} env steps; at most {} iterations",
                            q.total_steps, iterations, q.steps_per_iteration, std::numeric_limits<int>::max()));
  if (q.batch_size > q.buffer_size)
    throw Error(fmt::format("sac.batch_size = {} is larger than sac.buffer_size = {}", q.batch_size, q.buffer_size));
  if (!(c.policy.log_std_min < c.policy.log_std_max))
    throw Error(fmt::format("sac.log_std_min = {} must be below sac.log_std_max = {}", c.policy.log_std_min,
                            c.policy.log_std_max));
}

}  // namespace

void validate(const TrainConfig& c) {
  // Every key was range-checked when it was set; what is left are the limits that involve several keys.
  if (c.algo == "sac") validate_sac(c);
  const PpoConfig& o = c.ppo;
  const std::int64_t batch = std::int64_t{o.num_envs} * o.num_steps;  // both bounded: no overflow
  if (batch > kMaxBatch)
    throw Error(fmt::format("ppo.num_envs x ppo.num_steps = {} x {} = {} env steps per iteration; at most {}",
                            o.num_envs, o.num_steps, batch, kMaxBatch));
  if (o.num_minibatches > batch || batch % o.num_minibatches != 0)
    throw Error(fmt::format("ppo.num_minibatches = {} must divide the {} env steps of an iteration "
                            "(ppo.num_envs x ppo.num_steps = {} x {})",
                            o.num_minibatches, batch, o.num_envs, o.num_steps));
  const std::int64_t iterations = o.total_steps / batch;
  if (iterations > std::numeric_limits<int>::max())
    throw Error(fmt::format("ppo.total_steps = {} is {} iterations of {} env steps; at most {} iterations",
                            o.total_steps, iterations, batch, std::numeric_limits<int>::max()));
  const auto& k = c.policy.koopman;
  const std::int64_t riccati = std::int64_t{k.latent_dim} * k.latent_dim * k.horizon;
  if (riccati > kMaxRiccatiEntries)
    throw Error(fmt::format("koopman.latent_dim^2 x koopman.horizon = {}^2 x {} = {} Riccati entries; at most {}",
                            k.latent_dim, k.horizon, riccati, kMaxRiccatiEntries));
}

}  // namespace koop::rl

namespace koop::rl {

const std::vector<std::pair<std::string, std::string>>& embedded_configs();

std::string builtin_config(const std::string& env) {
  for (const auto& [name, text] : embedded_configs())
    if (name == env) return text;
  return "";
}

std::vector<std::string> builtin_config_names() {
  std::vector<std::string> names;
  for (const auto& [name, text] : embedded_configs()) names.push_back(name);
  return names;
}

}  // namespace koop::rl
