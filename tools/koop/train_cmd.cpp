// `koop train`: trains a policy from the command line, with a progress bar on a terminal and plain lines
// otherwise; Ctrl-C, and the SIGTERM and SIGHUP that schedulers, `timeout` and a closed terminal send, stop after
// the current iteration and save a checkpoint.

#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "koop/core/text.hpp"
#include "koop/envs/registry.hpp"
#include "koop/nn/archive.hpp"
#include "koop/rl/run.hpp"
#include "koop/rl/trainer.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"
#include "tools/koop/format.hpp"
#include "tools/koop/train_request.hpp"

namespace koop::cli {

namespace {

struct TrainArgs : TrainRequest {
  std::string out, resume;
  bool force = false, list_keys = false, quiet = false;
};

std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};

constexpr int kStopSignals[] = {SIGINT, SIGTERM, SIGHUP};

extern "C" void on_stop_signal(int sig) {
  int none = 0;
  g_signal.compare_exchange_strong(none, sig);  // the first signal gives the exit status
  if (g_stop.exchange(true)) std::_Exit(128 + sig);  // a second signal aborts at once
  const char msg[] = "\nkoop: stopping after this iteration and saving a checkpoint (signal again to abort)\n";
  [[maybe_unused]] auto n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
}

/// Routes the stop signals to on_stop_signal (or back to their defaults).
void handle_stop_signals(bool on) {
  struct sigaction sa {};
  sa.sa_handler = on ? on_stop_signal : SIG_DFL;
  sigemptyset(&sa.sa_mask);
  for (int sig : kStopSignals) ::sigaction(sig, &sa, nullptr);
}

/// Says how the total steps round to whole iterations, when they do.
void note_rounding(const rl::TrainConfig& c) {
  if (c.algo == "sac") {
    const std::int64_t per = c.sac.steps_per_iteration, iterations = std::max<std::int64_t>(1, c.sac.total_steps / per);
    if (iterations * per != c.sac.total_steps)
      std::cout << fmt::format("koop train: {} steps are not a whole number of iterations of {} "
                               "(sac.steps_per_iteration): training {} steps in {} iteration{}\n",
                               c.sac.total_steps, per, iterations * per, iterations, iterations == 1 ? "" : "s");
    return;
  }
  const std::int64_t batch = std::int64_t{c.ppo.num_envs} * c.ppo.num_steps;
  const std::int64_t iterations = std::max<std::int64_t>(1, c.ppo.total_steps / batch);
  if (iterations * batch == c.ppo.total_steps) return;
  std::cout << fmt::format("koop train: {} steps are not a whole number of iterations of {} (ppo.num_envs x "
                           "ppo.num_steps = {} x {}): training {} steps in {} iteration{}\n",
                           c.ppo.total_steps, batch, c.ppo.num_envs, c.ppo.num_steps, iterations * batch, iterations,
                           iterations == 1 ? "" : "s");
}

/// What a SAC run's checkpoints hold: the replay buffer's size in each, or, when they leave it out, that a resume
/// is not exact (said on a resume even when quiet).
void note_checkpoint_size(const rl::TrainConfig& c, bool resume, bool quiet) {
  if (c.algo != "sac") return;
  if (!c.sac.save_replay_buffer) {
    std::cout << (resume ? "  note: this run's checkpoints leave the replay buffer out (sac.save_replay_buffer = "
                           "false): the resume refills it, so it does not continue the run exactly\n"
                         : quiet ? ""
                                 : "  checkpoints leave the replay buffer out (sac.save_replay_buffer = false): a "
                                   "resume refills it and is not exact\n");
    return;
  }
  if (quiet) return;
  const double bytes = rl::replay_checkpoint_bytes(c, envs::make_env(c.env, c.env_options)->spec());
  if (bytes > static_cast<double>(nn::kMaxArchiveBytes)) return;  // the run refuses it next, saying why
  const std::string size = bytes < (1 << 30) ? fmt::format("{:.0f} MiB", bytes / (1 << 20))
                                             : fmt::format("{:.1f} GiB", bytes / (1 << 30));
  std::cout << fmt::format("  checkpoints hold the replay buffer: up to {} each (sac.save_replay_buffer = false "
                           "leaves it out, and a resume is then not exact)\n",
                           size);
}

/// Sets `key` from a command-line flag through the config's own range check, so that a flag and --set accept and
/// refuse the same values; the error names the flag.
void set_from_flag(rl::TrainConfig& c, const char* flag, const std::string& key, std::int64_t value) {
  try {
    rl::apply_override(c, fmt::format("{}={}", key, value));
  } catch (const Error& e) {
    const std::string msg = e.what();
    throw Error(fmt::format("{} {}: {}", flag, value, msg.substr(msg.find(": ") + 2)));
  }
}

/// Applies a --config argument: a TOML file, or else a shipped config by its path under configs/
/// (e.g. paper/InvertedPendulum.toml), so that those work from any directory.
void apply_config_arg(rl::TrainConfig& c, const std::string& arg) {
  std::error_code ec;
  if (!std::filesystem::exists(arg, ec)) {
    std::string name = arg;
    if (name.rfind("configs/", 0) == 0) name = name.substr(8);
    if (name.size() > 5 && name.compare(name.size() - 5, 5, ".toml") == 0) name.resize(name.size() - 5);
    const std::string builtin = rl::builtin_config(name);
    if (!builtin.empty()) return rl::apply_toml(c, builtin, fmt::format("<built-in configs/{}.toml>", name));
  }
  rl::apply_toml_file(c, arg);
}

/// The env a config names, so that the env's own defaults can go underneath it.
std::string env_named_in(const std::string& arg) {
  rl::TrainConfig probe;
  probe.env.clear();
  apply_config_arg(probe, arg);
  return probe.env;
}

rl::TrainConfig build_config(const TrainArgs& a) {
  if (a.resume.empty()) return train_config(a);
  if (!a.env.empty() || !a.policy.empty() || !a.config.empty() || !a.sets.empty() || a.seed >= 0 || a.envs > 0)
    throw Error("train: --resume continues a run with its own settings; only --steps and --threads may change");
  rl::TrainConfig c = rl::load_run_config(a.resume);
  if (a.steps > 0) set_from_flag(c, "--steps", rl::total_steps_key(c), a.steps);
  if (a.threads > 0) set_from_flag(c, "--threads", "train.threads", a.threads);
  rl::validate(c);
  return c;
}

/// One progress line: a redrawn bar on a terminal, a plain line otherwise.
class Progress {
 public:
  explicit Progress(bool quiet) : tty_(::isatty(STDERR_FILENO) != 0), quiet_(quiet) {}
  void update(const rl::TrainProgress& p) {
    if (quiet_) return;
    const double frac = p.total_steps > 0 ? static_cast<double>(p.env_steps) / static_cast<double>(p.total_steps) : 1;
    const double eta = p.steps_per_second > 0 ? static_cast<double>(p.total_steps - p.env_steps) / p.steps_per_second : 0;
    const std::string ret = std::isfinite(p.recent_return) ? fmt::format("{:8.1f}", p.recent_return) : "       -";
    if (tty_) {
      const int width = 28, filled = static_cast<int>(frac * width);
      std::string bar(static_cast<std::size_t>(filled), '=');
      if (filled < width) bar += '>' + std::string(static_cast<std::size_t>(width - filled - 1), ' ');
      std::fprintf(stderr, "\r%3.0f%% [%s] %s/%s steps | return %s | %s steps/s | ETA %s   ", 100 * frac,
                   bar.c_str(), si(static_cast<double>(p.env_steps)).c_str(),
                   si(static_cast<double>(p.total_steps)).c_str(), ret.c_str(), si(p.steps_per_second).c_str(),
                   duration(eta).c_str());
      std::fflush(stderr);
      drawn_ = true;
      return;
    }
    const bool due = p.elapsed_seconds - last_line_ >= 10 || p.iteration == p.num_iterations || p.iteration == 1;
    if (!due) return;
    last_line_ = p.elapsed_seconds;
    std::cout << fmt::format("iter {}/{}  steps {} ({:.0f}%)  return {}  {} steps/s  elapsed {}  eta {}\n", p.iteration,
                             p.num_iterations, p.env_steps, 100 * frac, ret, si(p.steps_per_second),
                             duration(p.elapsed_seconds), duration(eta))
              << std::flush;
  }
  void finish() {
    if (drawn_) std::fprintf(stderr, "\n");
  }

 private:
  bool tty_, quiet_, drawn_ = false;
  double last_line_ = -1e9;
};

int run_train(const TrainArgs& a) {
  if (a.list_keys) {
    for (const auto& [key, allowed] : rl::config_key_ranges()) std::cout << fmt::format("{:<30} {}\n", key, allowed);
    std::cout << fmt::format("{:<30} {}\n", "env.options.NAME", "an option of the env (see envs/README.md)");
    return 0;
  }
  const rl::TrainConfig config = build_config(a);
  rl::TrainerOptions o;
  o.resume = !a.resume.empty();
  o.out_dir = o.resume ? a.resume
                       : (a.out.empty() ? fmt::format("runs/{}-{}-s{}", config.env,
                                                      rl::policy_kind_name(config.policy.kind), config.seed)
                                        : a.out);
  o.force = a.force;
  o.stop = &g_stop;
  handle_stop_signals(true);
  if (!a.quiet)
    std::cout << fmt::format("koop train: {} with a {} policy ({}), {} steps, {} envs, seed {} -> {}\n", config.env,
                             rl::policy_kind_name(config.policy.kind), config.algo, rl::total_steps(config),
                             config.algo == "sac" ? config.sac.num_envs : config.ppo.num_envs, config.seed, o.out_dir)
              << std::flush;
  note_rounding(config);
  note_checkpoint_size(config, o.resume, a.quiet);
  Progress progress(a.quiet);
  rl::TrainSummary s = rl::train(config, o, [&](const rl::IterationStats&, const rl::TrainProgress& p) {
    progress.update(p);
  });
  progress.finish();
  handle_stop_signals(false);
  auto ret = [](double v) { return std::isfinite(v) ? fmt::format("{:.1f}", v) : std::string("-"); };
  std::cout << fmt::format("{} {} steps in {} ({} steps/s){}\n", s.interrupted ? "stopped after" : "trained",
                           s.env_steps, duration(s.wall_seconds), si(s.steps_per_second),
                           s.skipped_updates ? fmt::format(", {} non-finite updates skipped", s.skipped_updates) : "");
  std::cout << fmt::format("  return over the last episodes {}, best {}\n", ret(s.final_return), ret(s.best_return));
  if (!s.eval.returns.empty())
    std::cout << fmt::format("  evaluation, {} deterministic episodes: {} +- {:.1f}, length {:.0f}\n",
                             s.eval.returns.size(), ret(s.eval.mean_return), s.eval.std_return, s.eval.mean_length);
  std::string files = "config.toml, metrics.csv";
  for (const std::string& c : s.checkpoints) files += ", " + c;
  std::cout << fmt::format("  results in {}: {}, summary.json\n", o.out_dir, files);
  if (s.diverged) {
    std::cerr << fmt::format("koop: the policy diverged at {}; the checkpoints hold the last finite state\n",
                             s.divergence);
    return config.on_divergence == rl::OnDivergence::Fail ? 3 : 0;
  }
  if (s.interrupted) {
    std::cout << fmt::format("  continue with: koop train --resume {}\n", o.out_dir);
    return 128 + (g_signal.load() ? g_signal.load() : SIGINT);
  }
  return 0;
}

}  // namespace

rl::TrainConfig train_config(const TrainRequest& a) {
  rl::TrainConfig c;
  std::string env = a.env;
  if (env.empty() && !a.config.empty()) env = env_named_in(a.config);
  if (env.empty()) env = c.env;
  const std::vector<std::string> known = envs::env_names();
  if (std::find(known.begin(), known.end(), env) == known.end())
    throw Error(fmt::format("train: unknown env '{}' (known: {})", shown(env), join(known)));
  const std::string builtin = rl::builtin_config(env);
  if (!builtin.empty()) rl::apply_toml(c, builtin, fmt::format("<built-in configs/{}.toml>", env));
  c.env = env;
  if (!a.config.empty()) apply_config_arg(c, a.config);
  if (!a.env.empty()) c.env = a.env;
  if (!a.policy.empty()) c.policy.kind = rl::policy_kind_from_name(a.policy);
  if (!a.algo.empty()) {
    if (a.algo != "ppo" && a.algo != "sac") throw Error(fmt::format("train: unknown algo '{}' (known: ppo, sac)", a.algo));
    c.algo = a.algo;
  }
  // --steps and --envs set the keys of the algo the run ends up with, a --set train.algo=... included.
  rl::TrainConfig probe = c;
  for (const std::string& s : a.sets) rl::apply_override(probe, s);
  if (a.steps > 0) set_from_flag(c, "--steps", rl::total_steps_key(probe), a.steps);
  if (a.seed >= 0) set_from_flag(c, "--seed", "train.seed", a.seed);
  if (a.envs > 0) set_from_flag(c, "--envs", rl::num_envs_key(probe), a.envs);
  if (a.threads > 0) set_from_flag(c, "--threads", "train.threads", a.threads);
  for (const std::string& s : a.sets) rl::apply_override(c, s);
  envs::make_env(c.env, c.env_options);  // unknown options fail here, before any file is written
  rl::validate(c);
  return c;
}

void add_train(CLI::App& app, Runner& run) {
  auto a = std::make_shared<TrainArgs>();
  CLI::App* sub = app.add_subcommand("train", "train a policy (default: BipedalWalker, koopman, PPO)");
  sub->add_option("--env", a->env, "environment (default BipedalWalker)");
  sub->add_option("--policy", a->policy, "mlp, koopman or koopman-residual (default koopman)");
  sub->add_option("--algo", a->algo, "ppo or sac (train.algo; default ppo)");
  add_number(sub, "--steps", a->steps, 1, "total env steps");
  add_number(sub, "--seed", a->seed, 0, "random seed");
  add_number(sub, "--envs", a->envs, 1, "parallel env copies");
  add_number(sub, "--threads", a->threads, 1, "env-stepping threads");
  sub->add_option("--config", a->config,
                  "TOML file of settings over the env's defaults, or a shipped one: paper/ENV.toml");
  sub->add_option("--set", a->sets, "key=value override (repeatable; --list-keys shows the keys)");
  sub->add_option("--out", a->out, "run directory (default runs/ENV-POLICY-sSEED)");
  sub->add_option("--resume", a->resume, "continue the run in this directory");
  sub->add_flag("--force", a->force, "replace a run already in --out");
  sub->add_flag("--list-keys", a->list_keys, "list the configuration keys and exit");
  sub->add_flag("--quiet", a->quiet, "no progress lines (the summary is still printed)");
  sub->callback([a, &run] { run = [a] { return run_train(*a); }; });
}

}  // namespace koop::cli
