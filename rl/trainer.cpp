#include "koop/rl/trainer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "koop/core/atomic_file.hpp"
#include "koop/rl/run.hpp"
#include "koop/rl/run_dir.hpp"

namespace koop::rl {

namespace fs = std::filesystem;

namespace {

constexpr std::size_t kRecentWindow = 20;  // episodes in the rolling mean for progress and "best"

const std::vector<std::string> kColumns = {
    "iteration",   "env_steps",     "wall_seconds",  "steps_per_second", "episodes",      "return_mean",
    "return_min",  "return_max",    "length_mean",   "policy_loss",      "value_loss",    "entropy",
    "approx_kl",   "clip_fraction", "explained_variance", "fit_loss",    "recons_loss",   "matrix_norm_loss",
    "guard_events", "grad_norm",    "skipped_updates", "physics_errors", "lr_scale",        "rollout_seconds",
    "update_seconds", "grad_norm_actor", "grad_norm_critic", "grad_norm_koopman", "grad_norm_residual",
    "grad_clipped_fraction", "spectral_radius_a", "s0_norm", "non_finite_events", "masked_transitions",
    "updates", "updates_per_second", "q_mean", "alpha", "alpha_loss"};

/// A CSV cell: whole numbers (steps, counts) exactly, others to 6 significant digits, nothing for "no value".
std::string cell(double v) {
  if (!std::isfinite(v)) return "";
  if (v == std::floor(v) && std::abs(v) < 1e15) return fmt::format("{:.0f}", v);
  return fmt::format("{:.6g}", v);
}

std::string metrics_row(const IterationStats& s, double wall, double sps) {
  double mean = NAN, lo = NAN, hi = NAN, len = NAN;
  if (!s.episode_returns.empty()) {
    mean = lo = hi = s.episode_returns[0];
    double total = 0, total_len = 0;
    for (std::size_t i = 0; i < s.episode_returns.size(); ++i) {
      total += s.episode_returns[i];
      total_len += s.episode_lengths[i];
      lo = std::min(lo, s.episode_returns[i]);
      hi = std::max(hi, s.episode_returns[i]);
    }
    mean = total / static_cast<double>(s.episode_returns.size());
    len = total_len / static_cast<double>(s.episode_returns.size());
  }
  const double values[] = {static_cast<double>(s.iteration), static_cast<double>(s.env_steps), wall, sps,
                           static_cast<double>(s.episode_returns.size()), mean, lo, hi, len, s.policy_loss,
                           s.value_loss, s.entropy, s.approx_kl, s.clip_fraction, s.explained_variance, s.fit_loss,
                           s.recons_loss, s.matrix_norm_loss, static_cast<double>(s.guard_events), s.grad_norm,
                           static_cast<double>(s.skipped_updates), static_cast<double>(s.physics_errors), s.lr_scale,
                           s.rollout_seconds, s.update_seconds, s.grad_norm_actor, s.grad_norm_critic,
                           s.grad_norm_koopman, s.grad_norm_residual, s.grad_clipped_fraction, s.spectral_radius_a,
                           s.s0_norm, static_cast<double>(s.non_finite_events),
                           static_cast<double>(s.masked_transitions), static_cast<double>(s.updates),
                           s.updates_per_second, s.q_mean, s.alpha, s.alpha_loss};
  std::string row;
  for (std::size_t i = 0; i < std::size(values); ++i) {
    if (i) row += ',';
    row += cell(values[i]);
  }
  return row + "\n";
}

/// The mean of `values`, NaN if there are none.
double mean_of(const std::vector<double>& values) {
  if (values.empty()) return NAN;
  double total = 0;
  for (double v : values) total += v;
  return total / static_cast<double>(values.size());
}

/// Keeps the header and the first `rows` data rows of metrics.csv (a resumed run continues after them).
void truncate_metrics(const fs::path& path, int rows) {
  std::ifstream in(path);
  std::string line, kept;
  for (int i = 0; i <= rows && std::getline(in, line); ++i) kept += line + "\n";
  in.close();
  write_file_atomically(path.string(), kept);
}

std::string json_string(const std::string& text) {
  std::string out = "\"";
  for (char ch : text) {
    if (ch == '"' || ch == '\\') out += '\\';
    if (static_cast<unsigned char>(ch) >= 0x20) out += ch;
  }
  return out + "\"";
}

std::string summary_json(const TrainSummary& s) {
  auto num = [](double v) { return std::isfinite(v) ? fmt::format("{:.6g}", v) : std::string("null"); };
  auto eval = [&](double v) { return s.eval.returns.empty() ? std::string("null") : num(v); };  // no episodes: none
  return fmt::format(
      "{{\n  \"iterations\": {},\n  \"env_steps\": {},\n  \"wall_seconds\": {},\n  \"steps_per_second\": {},\n"
      "  \"best_return\": {},\n  \"final_return\": {},\n  \"interrupted\": {},\n  \"skipped_updates\": {},\n"
      "  \"guard_events\": {},\n  \"non_finite_events\": {},\n"
      "  \"eval_episodes\": {},\n  \"eval_mean_return\": {},\n  \"eval_std_return\": {},\n  \"eval_mean_length\": {},\n"
      "  \"eval_successes\": {},\n  \"eval_seed\": {},\n  \"diverged\": {},\n  \"divergence\": {},\n  \"checkpoints\": [{}]\n}}\n",
      s.iterations, s.env_steps, num(s.wall_seconds), num(s.steps_per_second), num(s.best_return), num(s.final_return),
      s.interrupted ? "true" : "false", s.skipped_updates, s.guard_events, s.non_finite_events, s.eval.returns.size(),
      eval(s.eval.mean_return), eval(s.eval.std_return), eval(s.eval.mean_length),
      s.eval.successes ? std::to_string(*s.eval.successes) : std::string("null"),
      s.eval.returns.empty() ? std::string("null") : std::to_string(s.eval.seed), s.diverged ? "true" : "false",
      json_string(s.divergence),
      [&] {
        std::string list;
        for (const std::string& c : s.checkpoints) list += (list.empty() ? "" : ", ") + json_string(c);
        return list;
      }());
}

/// Checks a written checkpoint the way koop eval reads it: it must load and act finitely.
void verify_checkpoint(const fs::path& path) {
  try {
    load_policy(path.string());
  } catch (const Error& e) {
    throw Error(fmt::format("internal error: the checkpoint this run wrote does not load: {}", e.what()));
  }
}

/// The whole run's totals of the count columns of metrics.csv (its rows cover every session of a resumed run).
void add_count_totals(const fs::path& metrics, TrainSummary& s) {
  std::ifstream in(metrics);
  std::string line;
  if (!std::getline(in, line)) return;
  auto column = [](const std::string& name) {
    return static_cast<std::size_t>(std::find(kColumns.begin(), kColumns.end(), name) - kColumns.begin());
  };
  const std::size_t guard = column("guard_events"), non_finite = column("non_finite_events"),
                    skipped = column("skipped_updates");
  s.guard_events = s.non_finite_events = s.skipped_updates = 0;
  while (std::getline(in, line)) {
    std::stringstream row(line);
    std::string cell;
    for (std::size_t i = 0; std::getline(row, cell, ','); ++i) {
      if (cell.empty()) continue;
      const auto count = static_cast<std::int64_t>(std::strtod(cell.c_str(), nullptr));
      if (i == guard) s.guard_events += count;
      if (i == non_finite) s.non_finite_events += count;
      if (i == skipped) s.skipped_updates += static_cast<int>(count);
    }
  }
}

/// The text after `"key": ` in a summary.json written by summary_json (one key per line), or "" if absent.
std::string summary_field(const std::string& text, const std::string& key) {
  const std::string tag = "\"" + key + "\": ";
  const std::size_t at = text.find(tag);
  if (at == std::string::npos) return "";
  const std::size_t begin = at + tag.size(), end = text.find('\n', begin);
  std::string value = text.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
  if (!value.empty() && value.back() == ',') value.pop_back();
  return value;
}

}  // namespace

const std::vector<std::string>& metric_columns() { return kColumns; }

std::optional<TrainSummary> read_summary(const std::string& dir) {
  std::ifstream f(fs::path(dir) / "summary.json");
  if (!f) return std::nullopt;
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str();
  if (summary_field(text, "interrupted").empty()) return std::nullopt;
  auto number = [&](const char* key) {
    const std::string v = summary_field(text, key);
    return v.empty() || v == "null" ? NAN : std::strtod(v.c_str(), nullptr);
  };
  auto count = [&](const char* key) {
    const double v = number(key);
    return std::isfinite(v) ? static_cast<std::int64_t>(v) : std::int64_t{0};
  };
  TrainSummary s;
  s.out_dir = dir;
  s.iterations = static_cast<int>(count("iterations"));
  s.env_steps = count("env_steps");
  s.wall_seconds = number("wall_seconds");
  s.steps_per_second = number("steps_per_second");
  s.best_return = number("best_return");
  s.final_return = number("final_return");
  s.interrupted = summary_field(text, "interrupted") == "true";
  s.skipped_updates = static_cast<int>(count("skipped_updates"));
  s.guard_events = count("guard_events");
  s.non_finite_events = count("non_finite_events");
  s.eval.mean_return = number("eval_mean_return");
  s.eval.std_return = number("eval_std_return");
  s.eval.mean_length = number("eval_mean_length");
  if (const double successes = number("eval_successes"); std::isfinite(successes))
    s.eval.successes = static_cast<int>(successes);
  s.diverged = summary_field(text, "diverged") == "true";
  std::string cause = summary_field(text, "divergence");
  if (cause.size() >= 2 && cause.front() == '"') cause = cause.substr(1, cause.size() - 2);
  for (std::size_t i = 0; i < cause.size(); ++i) {  // undoes json_string's escapes
    if (cause[i] == '\\' && i + 1 < cause.size()) ++i;
    s.divergence += cause[i];
  }
  return s;
}

TrainConfig load_run_config(const std::string& dir) {
  TrainConfig c;
  apply_toml_file(c, (fs::path(dir) / "config.toml").string());
  return c;
}

TrainSummary train(const TrainConfig& config, const TrainerOptions& options, const IterationCallback& on_iteration) {
  // Settings and sizes are checked (and the envs and buffers made) before the directory is touched.
  std::unique_ptr<Run> run = make_run(config);
  const RunDirLock lock =
      open_run_dir(options.out_dir, options.resume ? "--resume" : "--out", options.resume, options.force);
  const fs::path dir(options.out_dir), latest = dir / "checkpoints" / "latest.koop",
                 best = dir / "checkpoints" / "best.koop", metrics = dir / "metrics.csv";
  Learner& learner = *run->learner;
  TrainerState state;
  if (options.resume) {
    state = load_checkpoint(latest.string(), *run);
    const std::int64_t done = std::int64_t{learner.iteration()} * learner.steps_per_iteration();
    // A run stopped after its last iteration but before its final evaluation resumes into that evaluation.
    const std::optional<TrainSummary> previous = read_summary(options.out_dir);
    if (learner.iteration() == learner.num_iterations() && previous && !previous->interrupted)
      throw Error(fmt::format("--resume {}: the run already did all its {} steps; give a larger --steps to extend it",
                              options.out_dir, done));
    truncate_metrics(metrics, learner.iteration());
    // The settings a resume may change (the total steps, the threads) are the run's settings from now on.
    write_file_atomically((dir / "config.toml").string(), to_toml(config));
  } else {
    std::error_code ec;
    for (const fs::path& stale : {dir / "metrics.csv", dir / "summary.json", best, latest}) {
      fs::remove(stale, ec);
      if (ec) throw Error(fmt::format("--out {}: cannot replace {} ({})", options.out_dir, stale.string(), ec.message()));
    }
    write_file_atomically((dir / "config.toml").string(), to_toml(config));
    write_file_atomically(metrics.string(), [] {
      std::string h;
      for (std::size_t i = 0; i < kColumns.size(); ++i) {
        if (i) h += ',';
        h += kColumns[i];
      }
      return h + "\n";
    }());
    // A checkpoint of the start, so that a run killed before its first periodic one can still be resumed.
    save_checkpoint(latest.string(), *run, state);
  }
  std::ofstream csv(metrics, std::ios::app);
  if (!csv) throw Error(fmt::format("cannot append to {}", metrics.string()));

  TrainSummary summary;
  summary.out_dir = options.out_dir;
  summary.final_return = mean_of(state.recent_returns);  // what a resume with only the evaluation left reports
  const auto session_start = std::chrono::steady_clock::now();
  const double elapsed_before = state.elapsed_seconds;
  const std::int64_t steps_before = learner.iteration() * learner.steps_per_iteration();
  bool best_written = fs::exists(best);
  int diverged_at = 0;  // the iteration that diverged; latest.koop then holds the state before it
  while (learner.iteration() < learner.num_iterations()) {
    if (options.stop && options.stop->load()) {
      summary.interrupted = true;
      break;
    }
    // The state this iteration's rollout acts with: what "best" saves when the rollout's episodes set a record,
    // and what "latest" falls back to if the update diverges.
    nn::Archive before = checkpoint_archive(*run, state, /*compact=*/true);
    IterationStats s;
    std::string diverged;
    try {
      s = learner.iterate();
    } catch (const Error& e) {
      diverged = fmt::format("the iteration failed: {}", e.what());
    }
    if (diverged.empty() && options.inspect) options.inspect(*run);
    if (diverged.empty()) diverged = divergence_cause(*run->policy);
    if (!diverged.empty()) {
      summary.diverged = true;
      diverged_at = learner.iteration() + (s.iteration == 0 ? 1 : 0);
      summary.divergence = fmt::format("iteration {}: {}", diverged_at, diverged);
      if (s.iteration != 0) csv << metrics_row(s, state.elapsed_seconds, 0) << std::flush;
      before.save(latest.string());  // the last finite state
      break;
    }
    const double session = std::chrono::duration<double>(std::chrono::steady_clock::now() - session_start).count();
    state.elapsed_seconds = elapsed_before + session;
    for (double r : s.episode_returns) {
      state.recent_returns.push_back(r);
      if (state.recent_returns.size() > kRecentWindow) state.recent_returns.erase(state.recent_returns.begin());
    }
    TrainProgress p;
    p.iteration = learner.iteration();
    p.num_iterations = learner.num_iterations();
    p.env_steps = s.env_steps;
    p.total_steps = std::int64_t{learner.num_iterations()} * learner.steps_per_iteration();
    p.elapsed_seconds = state.elapsed_seconds;
    p.steps_per_second = static_cast<double>(s.env_steps - steps_before) / std::max(session, 1e-9);
    if (!state.recent_returns.empty()) p.recent_return = mean_of(state.recent_returns);
    csv << metrics_row(s, state.elapsed_seconds, p.steps_per_second) << std::flush;
    if (!csv) throw Error(fmt::format("cannot append to {}", metrics.string()));

    // Checkpoints: "best" by the rolling mean return, holding the parameters that earned it; only finite states
    // reach here.
    const bool last = learner.iteration() == learner.num_iterations();
    const bool improved = state.recent_returns.size() >= std::min<std::size_t>(kRecentWindow, 5) &&
                          p.recent_return > state.best_return;
    if (improved) {
      state.best_return = p.recent_return;
      before.put<double>("trainer/best_return", Matrix<double>::Constant(1, 1, state.best_return));
      before.save(best.string());
      best_written = true;
    }
    const bool stopping = options.stop && options.stop->load();
    if (last || stopping || learner.iteration() % config.checkpoint_every == 0)
      save_checkpoint(latest.string(), *run, state);
    summary.final_return = p.recent_return;
    if (on_iteration) on_iteration(s, p);
  }
  csv.close();
  add_count_totals(metrics, summary);
  summary.iterations = summary.diverged ? diverged_at - 1 : learner.iteration();  // what latest.koop holds
  summary.env_steps = std::int64_t{summary.iterations} * learner.steps_per_iteration();
  summary.wall_seconds = state.elapsed_seconds;
  const double session = std::chrono::duration<double>(std::chrono::steady_clock::now() - session_start).count();
  const std::int64_t session_steps = std::max<std::int64_t>(0, summary.env_steps - steps_before);
  summary.steps_per_second = static_cast<double>(session_steps) / std::max(session, 1e-9);
  summary.best_return = std::isfinite(state.best_return) ? state.best_return : NAN;
  // The final evaluation: a stop before or during it leaves it to the resume, which goes straight into it.
  if (!summary.interrupted && !summary.diverged && config.eval_episodes > 0) {
    if (options.stop && options.stop->load()) {
      summary.interrupted = true;
    } else {
      std::unique_ptr<envs::Env> eval_env = envs::make_env(config.env, config.env_options);
      summary.eval = evaluate(*eval_env, *run->policy, learner.obs_normalizer(), config.eval_episodes, true,
                              config.seed + 1000003, options.stop);
      if (summary.eval.stopped) {
        summary.interrupted = true;
        summary.eval = EvalResult{};
      }
    }
  }
  // Name only checkpoints that exist and that koop eval can use.
  for (const fs::path& ckpt : {latest, best}) {
    if (ckpt == best && !best_written) continue;
    verify_checkpoint(ckpt);
    summary.checkpoints.push_back(fs::relative(ckpt, dir).string());
  }
  write_file_atomically((dir / "summary.json").string(), summary_json(summary));
  return summary;
}

}  // namespace koop::rl
