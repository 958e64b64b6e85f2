#include "tools/koop/sweep_grid.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string_view>

#include <fmt/format.h>

#include "koop/core/error.hpp"
#include "koop/core/text.hpp"
#include "koop/rl/trainer.hpp"

namespace koop::cli {

namespace {

std::int64_t parse_int(const std::string& s, const std::string& what) {
  std::int64_t v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || s.empty())
    throw Error(fmt::format("sweep: {} '{}' is not a whole number", what, shown(s)));
  return v;
}

/// A TOML scalar or integer list as the text `koop train --set` takes.
std::string value_text(const toml::node& n, const std::string& key) {
  if (auto b = n.value_exact<bool>()) return *b ? "true" : "false";
  if (auto i = n.value_exact<std::int64_t>()) return std::to_string(*i);
  if (auto d = n.value_exact<double>()) return fmt::format("{}", *d);
  if (auto s = n.value_exact<std::string>()) return *s;
  if (const toml::array* a = n.as_array()) {
    std::string out = "[";
    for (const toml::node& e : *a) {
      auto i = e.value_exact<std::int64_t>();
      if (!i) break;
      if (out.size() > 1) out += ',';
      out += std::to_string(*i);
    }
    if (out.size() > 1 || a->empty()) return out + "]";
  }
  throw Error(fmt::format("sweep: [set] {} has a value koop train cannot take", key));
}

std::vector<std::string> strings_of(const toml::node& n, const std::string& key) {
  std::vector<std::string> out;
  if (auto s = n.value_exact<std::string>()) return {*s};
  const toml::array* a = n.as_array();
  if (!a) throw Error(fmt::format("sweep: {} must be a string or a list of strings", key));
  for (const toml::node& e : *a) {
    auto s = e.value_exact<std::string>();
    if (!s) throw Error(fmt::format("sweep: {} must be a string or a list of strings", key));
    out.push_back(*s);
  }
  return out;
}

/// The length of the valid UTF-8 sequence starting at s[i], or 0 if none starts there.
std::size_t utf8_length(std::string_view s, std::size_t i) {
  const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = byte(i);
  std::size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
  if (n == 0 || i + n > s.size()) return 0;
  std::uint32_t cp = n == 1 ? c : c & (0x7Fu >> n);
  for (std::size_t k = 1; k < n; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (byte(i + k) & 0x3Fu);
  }
  const std::uint32_t least[] = {0, 0, 0x80, 0x800, 0x10000};
  if (cp < least[n] || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;  // overlong, too big, surrogate
  return n;
}

bool valid_utf8(std::string_view s) {
  for (std::size_t i = 0; i < s.size();) {
    const std::size_t n = utf8_length(s, i);
    if (n == 0) return false;
    i += n;
  }
  return true;
}

/// `s` as a TOML basic string: quotes, backslashes and control characters escaped.
std::string toml_quoted(const std::string& s, const std::string& what) {
  if (!valid_utf8(s)) throw Error(fmt::format("sweep: {} is not UTF-8 text, which sweep.toml cannot hold", what));
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20 || c == 0x7F) {
      out += fmt::format("\\u{:04X}", c);
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

/// A 64-bit FNV-1a hash of `s` in hex: a short name for a long setting.
std::string hash_text(const std::string& s) {
  std::uint64_t h = 14695981039346656037ull;
  for (const char c : s) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return fmt::format("{:016x}", h);
}

std::string mean_std(const std::vector<double>& v) {
  double mean = 0, sq = 0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  for (double x : v) sq += (x - mean) * (x - mean);
  const double sd = v.size() > 1 ? std::sqrt(sq / static_cast<double>(v.size() - 1)) : 0.0;
  return fmt::format("{:.1f} ± {:.1f}", mean, sd);
}

}  // namespace

SweepAxis parse_axis(const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw Error(fmt::format("sweep: --set '{}': expected key=value[,value...], e.g. ppo.max_grad_norm=0.5,5",
                            assignment));
  SweepAxis axis{assignment.substr(0, eq), {}};
  std::string value;
  int depth = 0;
  for (char c : assignment.substr(eq + 1)) {
    depth += c == '[' ? 1 : c == ']' ? -1 : 0;
    if (c == ',' && depth == 0) {
      axis.values.push_back(value);
      value.clear();
    } else {
      value += c;
    }
  }
  axis.values.push_back(value);
  for (const std::string& v : axis.values)
    if (v.empty()) throw Error(fmt::format("sweep: --set '{}' has an empty value", assignment));
  return axis;
}

std::vector<std::int64_t> parse_seeds(const std::string& text) {
  std::vector<std::int64_t> seeds;
  const auto dash = text.find('-');
  if (dash != std::string::npos && dash > 0) {
    const std::int64_t a = parse_int(text.substr(0, dash), "seed"), b = parse_int(text.substr(dash + 1), "seed");
    if (b < a || b - a >= 100000)
      throw Error(fmt::format("sweep: seed range '{}' must run upwards over at most 100000 seeds", shown(text)));
    for (std::int64_t s = a; s <= b; ++s) seeds.push_back(s);
    return seeds;
  }
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) seeds.push_back(parse_int(item, "seed"));
  if (seeds.empty()) throw Error("sweep: --seeds is empty");
  for (std::int64_t s : seeds)
    if (s < 0) throw Error(fmt::format("sweep: seed {} must not be negative", s));
  return seeds;
}

void apply_grid_file(SweepGrid& g, const std::string& path) {
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::status(path, ec);
  if (std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))  // a FIFO or device is never waited on
    throw Error(fmt::format("sweep: grid file {} is not a regular file", path));
  std::ifstream f(path);
  if (!f) throw Error(fmt::format("sweep: cannot read grid file {}", path));
  toml::table doc;
  try {
    doc = toml::parse(f, path);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}:{}: {}", path, e.source().begin.line, e.source().begin.column, e.description()));
  }
  for (auto&& [section, node] : doc) {
    const std::string name(section.str());
    const toml::table* table = node.as_table();
    if (!table || (name != "sweep" && name != "set"))
      throw Error(fmt::format("{}: unknown section '{}' (known: [sweep], [set])", path, name));
    for (auto&& [key_node, value] : *table) {
      const std::string key(key_node.str());
      if (name == "set") {
        bool given = false;
        for (const SweepAxis& a : g.axes) given = given || a.key == key;
        if (given) continue;
        SweepAxis axis{key, {}};
        if (const toml::array* arr = value.as_array(); arr && !(arr->size() && arr->front().is_integer() &&
                                                                 key.find("hidden") != std::string::npos)) {
          for (const toml::node& e : *arr) axis.values.push_back(value_text(e, key));
        } else {
          axis.values.push_back(value_text(value, key));
        }
        if (axis.values.empty()) throw Error(fmt::format("{}: [set] {} has no values", path, key));
        g.axes.push_back(axis);
      } else if (key == "env") {
        if (g.envs.empty()) g.envs = strings_of(value, "sweep.env");
      } else if (key == "policy") {
        if (g.policies.empty()) g.policies = strings_of(value, "sweep.policy");
      } else if (key == "seeds") {
        if (!g.seeds.empty()) continue;
        if (auto s = value.value_exact<std::string>()) {
          g.seeds = parse_seeds(*s);
        } else if (const toml::array* arr = value.as_array()) {
          for (const toml::node& e : *arr) {
            auto i = e.value_exact<std::int64_t>();
            if (!i || *i < 0) throw Error(fmt::format("{}: sweep.seeds must be whole numbers >= 0", path));
            g.seeds.push_back(*i);
          }
        } else {
          throw Error(fmt::format("{}: sweep.seeds must be a list or a range like \"1-10\"", path));
        }
      } else if (key == "config") {
        if (!g.config.empty()) continue;
        g.config = strings_of(value, "sweep.config").at(0);
        // A relative path is read from beside the grid file first (a sweep's own copy, config.toml, is there).
        const std::filesystem::path beside = std::filesystem::path(path).parent_path() / g.config;
        if (std::filesystem::path(g.config).is_relative() && std::filesystem::is_regular_file(beside, ec))
          g.config = beside.string();
      } else if (key == "steps") {
        auto i = value.value_exact<std::int64_t>();
        if (!i || *i <= 0) throw Error(fmt::format("{}: sweep.steps must be a positive whole number", path));
        if (g.steps == 0) g.steps = *i;
      } else {
        throw Error(fmt::format("{}: unknown key sweep.{} (known: env, policy, seeds, config, steps)", path, key));
      }
    }
  }
}

void check_grid(const SweepGrid& g) {
  const auto check_text = [](const std::string& text, const std::string& what) {
    if (text.empty()) throw Error(fmt::format("sweep: {} is empty", what));
    if (!valid_utf8(text)) throw Error(fmt::format("sweep: {} '{}' is not UTF-8 text", what, shown(text)));
    for (const char c : text)
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7F)
        throw Error(fmt::format("sweep: {} '{}' holds a control character", what, shown(text)));
  };
  const auto check_list = [&](const std::vector<std::string>& items, const std::string& what) {
    for (std::size_t i = 0; i < items.size(); ++i) {
      check_text(items[i], what);
      for (std::size_t j = 0; j < i; ++j)
        if (items[j] == items[i])
          throw Error(fmt::format("sweep: {} '{}' is given twice (a repeated run is no independent sample)", what,
                                  shown(items[i])));
    }
  };
  check_list(g.envs, "env");
  check_list(g.policies, "policy");
  std::vector<std::string> keys;
  for (const SweepAxis& a : g.axes) keys.push_back(a.key);
  for (std::size_t i = 0; i < keys.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (keys[i] == keys[j])
        throw Error(fmt::format("sweep: --set {} is given twice; give all its values in one --set {}=A,B",
                                shown(keys[i]), shown(keys[i])));
  for (const SweepAxis& a : g.axes) {
    check_text(a.key, "a --set key");
    check_list(a.values, fmt::format("the value of {}", shown(a.key)));
  }
  for (std::size_t i = 0; i < g.seeds.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (g.seeds[i] == g.seeds[j])
        throw Error(fmt::format("sweep: seed {} is given twice (a repeated run is no independent sample)", g.seeds[i]));
  if (!g.config.empty()) check_text(g.config, "--config");
}

std::vector<SweepRun> expand(const SweepGrid& g) {
  if (g.envs.empty()) throw Error("sweep: no env given (--env or sweep.env)");
  if (g.policies.empty()) throw Error("sweep: no policy given (--policy or sweep.policy)");
  if (g.seeds.empty()) throw Error("sweep: no seeds given (--seeds or sweep.seeds)");
  // Every combination of the axes' values, the first axis slowest.
  std::vector<std::vector<std::string>> combos{{}};
  for (const SweepAxis& axis : g.axes) {
    std::vector<std::vector<std::string>> next;
    for (const auto& c : combos)
      for (const std::string& v : axis.values) {
        next.push_back(c);
        next.back().push_back(axis.key + "=" + v);
      }
    combos = next;
  }
  auto safe = [](std::string s) {  // a file name on any system: letters, digits and ._=+- only
    for (char& ch : s)
      if (!std::isalnum(static_cast<unsigned char>(ch)) && (ch == '\0' || !std::strchr("._=+-", ch))) ch = '_';
    return s;
  };
  std::vector<SweepRun> runs;
  std::map<std::string, std::string> owner;  // setting name -> what it stands for, to find two that collide
  for (const std::string& env : g.envs)
    for (const std::string& policy : g.policies)
      for (const auto& sets : combos) {
        // The name lists the settings by key, so it does not depend on the order the axes came in: a grid file
        // (whose [set] table reads back sorted) names the same runs as the command line that wrote it.
        std::vector<std::string> named = sets;
        std::sort(named.begin(), named.end());
        std::string setting = safe(env) + "-" + safe(policy), full = env + "\n" + policy;
        for (const std::string& s : named) {
          setting += '-';
          setting += safe(s);
          full += "\n" + s;
        }
        if (setting.size() + 24 > kMaxRunName)  // room for "-s" and the seed
          setting = setting.substr(0, kMaxRunName - 24 - 17) + "-" + hash_text(full);
        if (const auto [it, fresh] = owner.emplace(setting, full); !fresh && it->second != full)
          throw Error(fmt::format("sweep: two settings would share the run directory {} (their names differ only in "
                                  "characters a file name cannot hold, or where the '-' between settings falls); "
                                  "give them values that differ in letters or digits",
                                  shown(setting)));
        for (std::int64_t seed : g.seeds)
          runs.push_back({setting, fmt::format("{}-s{}", setting, seed), env, policy, seed, sets});
      }
  return runs;
}

std::string grid_toml(const SweepGrid& g) {
  auto list = [](const std::vector<std::string>& v, const std::string& what) {
    std::string out = "[";
    for (std::size_t i = 0; i < v.size(); ++i) out += fmt::format("{}{}", i ? ", " : "", toml_quoted(v[i], what));
    return out + "]";
  };
  std::string seeds = "[";
  for (std::size_t i = 0; i < g.seeds.size(); ++i) seeds += fmt::format("{}{}", i ? ", " : "", g.seeds[i]);
  std::string out = std::string(kGridTomlHeader) + "\n[sweep]\n";
  out += fmt::format("env = {}\npolicy = {}\nseeds = {}]\n", list(g.envs, "an env"), list(g.policies, "a policy"),
                     seeds);
  if (!g.config.empty()) out += fmt::format("config = {}\n", toml_quoted(g.config, "--config"));
  if (g.steps > 0) out += fmt::format("steps = {}\n", g.steps);
  if (!g.axes.empty()) out += "\n[set]\n";
  for (const SweepAxis& a : g.axes)
    out += fmt::format("{} = {}\n", toml_quoted(a.key, "a --set key"), list(a.values, "a --set value"));
  return out;
}

SweepResult read_result(const SweepRun& run, const std::string& run_dir) {
  SweepResult r;
  r.run = &run;
  const std::optional<rl::TrainSummary> s = rl::read_summary(run_dir);
  if (!s) return r;
  r.done = !s->interrupted;
  r.eval_mean = s->eval.mean_return;
  r.eval_std = s->eval.std_return;
  r.wall_seconds = s->wall_seconds;
  r.diverged = s->diverged;
  r.skipped_updates = s->skipped_updates;
  r.guard_events = s->guard_events;
  r.non_finite_events = s->non_finite_events;
  return r;
}

std::string summary_table(const std::vector<SweepResult>& results) {
  std::vector<std::string> order;
  std::map<std::string, std::vector<const SweepResult*>> by_setting;
  for (const SweepResult& r : results) {
    if (!by_setting.count(r.run->setting)) order.push_back(r.run->setting);
    by_setting[r.run->setting].push_back(&r);
  }
  std::string out = "| setting | seeds done | final eval, mean ± std over seeds | min | max | mean wall time | "
                    "diverged | skipped updates | guard events (non-finite) |\n"
                    "|---|---|---|---|---|---|---|---|---|\n";
  for (const std::string& s : order) {
    std::vector<double> evals;
    double wall = 0;
    std::int64_t done = 0, diverged = 0, skipped = 0, guards = 0, non_finite = 0;
    for (const SweepResult* r : by_setting[s]) {
      if (!r->done) continue;
      ++done;
      wall += r->wall_seconds;
      diverged += r->diverged;
      skipped += r->skipped_updates;
      guards += r->guard_events;
      non_finite += r->non_finite_events;
      if (std::isfinite(r->eval_mean)) evals.push_back(r->eval_mean);
    }
    const std::string counts =
        done ? fmt::format("{} | {} | {} ({})", diverged, skipped, guards, non_finite) : std::string("- | - | -");
    if (evals.empty()) {
      out += fmt::format("| {} | {} of {} | - | - | - | {} | {} |\n", s, done, by_setting[s].size(),
                         done ? fmt::format("{:.1f} s", wall / static_cast<double>(done)) : "-", counts);
      continue;
    }
    double lo = evals[0], hi = evals[0];
    for (double e : evals) lo = std::min(lo, e), hi = std::max(hi, e);
    out += fmt::format("| {} | {} of {} | {} | {:.1f} | {:.1f} | {:.1f} s | {} |\n", s, done, by_setting[s].size(),
                       mean_std(evals), lo, hi, wall / static_cast<double>(done), counts);
  }
  return out;
}

std::string summary_csv(const std::vector<SweepResult>& results) {
  std::string out = "setting,seed,done,eval_mean_return,eval_std_return,wall_seconds,diverged,skipped_updates,"
                    "guard_events,non_finite_events\n";
  auto cell = [](double v) { return std::isfinite(v) ? fmt::format("{:.6g}", v) : std::string(); };
  for (const SweepResult& r : results)
    out += fmt::format("{},{},{},{},{},{},{},{},{},{}\n", r.run->setting, r.run->seed, r.done ? 1 : 0,
                       cell(r.eval_mean), cell(r.eval_std), cell(r.wall_seconds), r.diverged ? 1 : 0,
                       r.skipped_updates, r.guard_events, r.non_finite_events);
  return out;
}

}  // namespace koop::cli
