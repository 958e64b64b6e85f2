#include "koop/envs/registry.hpp"

#include <charconv>
#include <cmath>
#include <functional>
#include <numbers>

#include "koop/core/text.hpp"
#include "koop/envs/ant.hpp"
#include "koop/envs/bipedal_walker.hpp"
#include "koop/envs/block2d.hpp"
#include "koop/envs/button.hpp"
#include "koop/envs/half_cheetah.hpp"
#include "koop/envs/inverted_pendulum.hpp"
#include "koop/envs/pendulum.hpp"
#include "koop/envs/pivoting.hpp"
#include "koop/envs/hopper.hpp"
#include "koop/envs/walker2d.hpp"

namespace koop::envs {

namespace {

/// Reads an env's options, remembering which were used so that leftovers can be reported.
class OptionReader {
 public:
  OptionReader(const std::string& env, const EnvOptions& given) : env_(env), given_(given) {}

  bool boolean(const std::string& key, bool fallback) {
    const std::string* v = take(key);
    if (!v) return fallback;
    if (*v == "true" || *v == "1" || *v == "yes") return true;
    if (*v == "false" || *v == "0" || *v == "no") return false;
    throw EnvError(env_ + ": option " + key + " must be true or false, got '" + *v + "'");
  }

  int integer(const std::string& key, int fallback, int max) {
    const std::string* v = take(key);
    if (!v) return fallback;
    int out = 0;
    const auto [end, ec] = std::from_chars(v->data(), v->data() + v->size(), out);
    if (ec != std::errc() || end != v->data() + v->size() || out <= 0 || out > max)
      throw EnvError(env_ + ": option " + key + " must be an integer in [1, " + std::to_string(max) + "], got '" +
                     *v + "'");
    return out;
  }

  double number(const std::string& key, double fallback) {
    const std::string* v = take(key);
    if (!v) return fallback;
    std::size_t used = 0;
    double out = 0;
    try {
      out = std::stod(*v, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != v->size() || !std::isfinite(out))
      throw EnvError(env_ + ": option " + key + " must be a finite number, got '" + *v + "'");
    return out;
  }

  /// A number in [lo, hi], or NaN when the value is `word` (the default).
  double number_or(const std::string& key, const std::string& word, int lo, int hi) {
    const std::string* v = take(key);
    if (!v || *v == word) return NAN;
    used_.erase(key);  // number() takes it again
    const double out = number(key, 0);
    if (!(out >= lo && out <= hi))
      throw EnvError(env_ + ": option " + key + " must be " + word + " or a number in [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "], got '" + *v + "'");
    return out;
  }

  /// Throws if an option was given that nothing read; `known` lists what the env takes.
  void finish(const EnvOptions& known) const {
    for (const auto& [key, value] : given_) {
      if (used_.count(key)) continue;
      std::string list = "max_episode_steps";
      for (const auto& [k, v] : known) list += ", " + k;
      throw EnvError(env_ + ": unknown option '" + key + "' (known: " + list + ")");
    }
  }

 private:
  const std::string* take(const std::string& key) {
    auto it = given_.find(key);
    if (it == given_.end()) return nullptr;
    used_[key] = true;
    return &it->second;
  }

  std::string env_;
  const EnvOptions& given_;
  std::map<std::string, bool> used_;
};

struct Entry {
  EnvOptions defaults;  // the options besides max_episode_steps, with their default values
  std::function<std::unique_ptr<Env>(OptionReader&)> make;
};

std::unique_ptr<Env> make_walker(OptionReader& o, bool hardcore_default) {
  BipedalWalkerDef d;
  d.hardcore = o.boolean("hardcore", hardcore_default);
  return std::make_unique<BipedalWalker>(d);
}

std::unique_ptr<Env> make_pivoting(OptionReader& o) {
  PivotingDef d;
  d.start_angle = o.number_or("start_deg", "random", -180, 180) * std::numbers::pi / 180;
  return std::make_unique<Pivoting>(d);
}

const std::map<std::string, Entry>& registry() {
  static const std::map<std::string, Entry> entries = {
      {"Pendulum",
       {{{"g", "10"}},
        [](OptionReader& o) {
          PendulumDef d;
          d.gravity = o.number("g", d.gravity);
          return std::make_unique<Pendulum>(d);
        }}},
      {"MpcPendulum",
       {{{"g", "10"}},
        [](OptionReader& o) {
          PendulumDef d = mpc_pendulum_def();
          d.gravity = o.number("g", d.gravity);
          return std::make_unique<Pendulum>(d);
        }}},
      {"InvertedPendulum", {{}, [](OptionReader&) { return std::make_unique<InvertedPendulum>(); }}},
      {"InvertedPendulumSwingup",
       {{}, [](OptionReader&) { return std::make_unique<InvertedPendulum>(InvertedPendulumDef{.swingup = true}); }}},
      {"BipedalWalker", {{{"hardcore", "false"}}, [](OptionReader& o) { return make_walker(o, false); }}},
      {"BipedalWalkerHardcore", {{{"hardcore", "true"}}, [](OptionReader& o) { return make_walker(o, true); }}},
      {"HalfCheetah", {{}, [](OptionReader&) { return std::make_unique<HalfCheetah>(); }}},
      {"Ant", {{}, [](OptionReader&) { return std::make_unique<Ant>(); }}},
      {"Walker2D", {{}, [](OptionReader&) { return std::make_unique<Walker2D>(); }}},
      {"Hopper", {{}, [](OptionReader&) { return std::make_unique<Hopper>(); }}},
      {"Pivoting", {{{"start_deg", "random"}}, make_pivoting}},
      {"Block2D", {{}, [](OptionReader&) { return std::make_unique<Block2D>(); }}},
      {"Button",
       {{{"release_at_end", "false"}},
        [](OptionReader& o) {
          ButtonDef d;
          d.release_at_end = o.boolean("release_at_end", d.release_at_end);
          return std::make_unique<Button>(d);
        }}},
  };
  return entries;
}

const Entry& find(const std::string& name) {
  const auto& r = registry();
  auto it = r.find(name);
  if (it == r.end()) {
    std::string list;
    for (const auto& [n, e] : r) list += (list.empty() ? "" : ", ") + n;
    throw EnvError("unknown env '" + shown(name) + "' (known: " + list + ")");
  }
  return it->second;
}

}  // namespace

std::unique_ptr<Env> make_env(const std::string& name, const EnvOptions& options) {
  const Entry& e = find(name);
  OptionReader reader(name, options);
  std::unique_ptr<Env> env = e.make(reader);
  const int limit = reader.integer("max_episode_steps", env->spec().max_episode_steps, kMaxEpisodeSteps);
  reader.finish(e.defaults);
  env->set_max_episode_steps(limit);
  return env;
}

std::vector<std::string> env_names() {
  std::vector<std::string> names;
  for (const auto& [n, e] : registry()) names.push_back(n);
  return names;
}

EnvOptions env_options(const std::string& name) { return find(name).defaults; }

}  // namespace koop::envs
