// `koop bench koopman`: the Koopman LQR policy (x_dim 8, u_dim 2, float) next to the same cases written in
// PyTorch from the paper's equations (tools/bench/koopman_torch.py, run with --torch). Case names are the same on
// both sides; the ratio is torch time / koop time from the same run. The Riccati grid (riccati_grid.hpp) adds dense
// and block-diagonal A at k 16..256 with a FLOP rate; its block cases are compared with PyTorch's dense twin.

#include <benchmark/benchmark.h>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <cmath>
#include <regex>
#include <sstream>
#include <string>

#include <fmt/format.h>

#include "koop/koopman/koopman_lqr.hpp"
#include "koop/nn/optim.hpp"
#include "tools/bench/harness.hpp"
#include "tools/bench/riccati_grid.hpp"

#ifndef KOOP_TORCH_SCRIPT
#define KOOP_TORCH_SCRIPT "tools/bench/koopman_torch.py"
#endif

namespace koop::bench {

namespace {

using koopman::KoopmanLqr;
using Mf = Matrix<float>;

constexpr Index kStateDim = 8, kActionDim = 2;

KoopmanLqr<float>::Def policy_def(Index latent, int horizon, Index hidden) {
  KoopmanLqr<float>::Def d;
  d.state_dim = kStateDim;
  d.action_dim = kActionDim;
  d.latent_dim = latent;
  d.horizon = horizon;
  d.phi_hidden = {hidden, hidden};
  d.decoder_hidden = {hidden, hidden};
  return d;
}

// ----- the cases -----

/// The differentiable policy forward with nothing cached: phi, the Riccati recursion and the output, on a tape.
void forward_case(benchmark::State& state, Index latent, int horizon, Index hidden, Index batch) {
  Rng rng(11);
  KoopmanLqr<float> policy("policy", policy_def(latent, horizon, hidden), rng);
  const Mf x = rng.normal_matrix<float>(batch, kStateDim);
  Tape<float> t;
  for (auto _ : state) {
    Var<float> u = policy.policy(t, t.constant(x));
    benchmark::DoNotOptimize(u.value().data());
    t.reset();
  }
}

/// The real-time path: K0 and k0 cached, then phi and one matvec per call, in float or double.
template <class S>
void act_case(benchmark::State& state, Index hidden) {
  Rng rng(12);
  KoopmanLqr<S> policy("policy", policy_def(4, 5, hidden), rng);
  policy.refresh();
  const Matrix<S> x = rng.normal_matrix<S>(1, kStateDim);
  std::array<S, kActionDim> u{};
  for (auto _ : state) {
    policy.act(std::span<const S>(x.data(), kStateDim), u);
    benchmark::DoNotOptimize(u.data());
  }
}

/// The floor under act_h256: one read of its [256, 256] layer's 256 KB of float weights, resident in L2 (the
/// same amount of data, summed so that the read cannot be skipped).
void l2_read_case(benchmark::State& state) {
  const Eigen::VectorXf weights = Eigen::VectorXf::Constant(256 * 256, 1.0f);
  for (auto _ : state) benchmark::DoNotOptimize(weights.sum());
}

/// One training step: zero_grad, forward, loss = mean(u^2) + fit loss + reconstruction loss, backward, Adam.
void train_case(benchmark::State& state, Index batch) {
  Rng rng(13);
  KoopmanLqr<float> policy("policy", policy_def(4, 5, 64), rng);
  nn::Adam<float> opt({{"networks", policy.network_params(), 2.5e-4}, {"koopman", policy.koopman_params(), 1e-2}});
  const Mf x = rng.normal_matrix<float>(batch, kStateDim), u = rng.normal_matrix<float>(batch, kActionDim),
           x_next = rng.normal_matrix<float>(batch, kStateDim);
  Tape<float> t;
  for (auto _ : state) {
    opt.zero_grad();
    koopman::Transitions<float> batch_vars{t.constant(x), t.constant(u), t.constant(x_next)};
    koopman::KoopmanForward<float> f = policy.forward(t, batch_vars.x);
    Var<float> loss = mean(square(f.u)) + policy.fit_loss(t, batch_vars, &f) + policy.recons_loss(t, batch_vars.x, &f);
    t.backward(loss);
    opt.step();
    t.reset();
  }
}

/// The dense Riccati node alone on a float tape (A, B, Q, R, Qg as parameters), forward or forward + backward of
/// sum(K0): the policies' k 4, m 1 (pendulums) and k 8, m 4 (walker) run its fixed-size path, k 16, m 2 (the
/// locomotion policies' latent size, and the grid's m) its general one.
void riccati_node_case(benchmark::State& state, Index k, Index m, bool backward) {
  Rng rng(14);
  Param<float> a("a", Mf(rng.normal_matrix<float>(k, k) * (0.5f / std::sqrt(static_cast<float>(k))))),
      b("b", rng.normal_matrix<float>(k, m)), q("q", Mf::Identity(k, k)), r("r", Mf::Identity(m, m)),
      qg("qg", rng.normal_matrix<float>(k, 1));
  koopman::RiccatiSolver<float> solver;
  Tape<float> t;
  for (auto _ : state) {
    koopman::RiccatiTerms<float> o = solver(t.param(a), t.param(b), t.param(q), t.param(r), t.param(qg), 5);
    if (backward) t.backward(sum(o.K0()));
    benchmark::DoNotOptimize(o.K0().value().data());
    t.reset();
  }
}

struct RiccatiCase {
  std::string name;
  double goal;             ///< the ratio torch/koop to reach
  std::string torch_name;  ///< the PyTorch case it is compared with
  double flops = 0;        ///< floating-point operations per call, where counted (0: not)
};

std::vector<RiccatiCase> register_riccati_cases() {
  std::vector<RiccatiCase> cases;
  auto reg = [&](const std::string& name, double goal, auto fn) {
    benchmark::RegisterBenchmark(("koopman/" + name).c_str(), fn)->Unit(benchmark::kMicrosecond);
    cases.push_back({name, goal, name});
  };
  for (Index k : {4, 16, 64})
    for (int horizon : {5, 20, 50})
      reg(fmt::format("forward_k{}_T{}_h32_b1", k, horizon), 100,
          [k, horizon](benchmark::State& s) { forward_case(s, k, horizon, 32, 1); });
  for (Index batch : {1, 1000})
    reg(fmt::format("forward_k4_T5_h256_b{}", batch), batch == 1 ? 100 : 0,
        [batch](benchmark::State& s) { forward_case(s, 4, 5, 256, batch); });
  for (Index hidden : {32, 256})
    reg(fmt::format("act_h{}", hidden), 50, [hidden](benchmark::State& s) { act_case<float>(s, hidden); });
  for (Index hidden : {32, 256}) {  // double: no PyTorch twin (the PyTorch side is float)
    const std::string name = fmt::format("act_h{}_f64", hidden);
    benchmark::RegisterBenchmark(("koopman/" + name).c_str(), [hidden](benchmark::State& s) {
      act_case<double>(s, hidden);
    })->Unit(benchmark::kMicrosecond);
    cases.push_back({name, 0, "", 0});
  }
  benchmark::RegisterBenchmark("koopman/l2_read_256KB", l2_read_case)->Unit(benchmark::kMicrosecond);
  cases.push_back({"l2_read_256KB", 0, "", 0});  // no PyTorch twin
  for (Index batch : {64, 4096})
    reg(fmt::format("train_b{}", batch), batch == 64 ? 20 : 2, [batch](benchmark::State& s) { train_case(s, batch); });
  for (const auto& [k, m] : {std::pair<Index, Index>{4, 1}, {8, 4}, {16, 2}})
    for (bool backward : {false, true}) {
      const std::string name = fmt::format("riccati_k{}_m{}_T5_{}", k, m, backward ? "fwdbwd" : "fwd");
      benchmark::RegisterBenchmark(("koopman/" + name).c_str(), [k, m, backward](benchmark::State& s) {
        riccati_node_case(s, k, m, backward);
      })->Unit(benchmark::kMicrosecond);
      cases.push_back({name, 0, "", 0});  // no PyTorch twin: the torch side composes its recursion in the policy
    }
  for (GridCase& g : riccati_grid()) {
    benchmark::RegisterBenchmark(("koopman/" + g.name).c_str(), g.run)->Unit(benchmark::kMicrosecond);
    cases.push_back({g.name, 0, g.torch_name, g.flops});
  }
  return cases;
}

// ----- the PyTorch side -----

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

/// The first interpreter that imports torch: $KOOP_PYTHON if set, else python3 on PATH, else Debian's own.
std::optional<std::string> find_torch_python() {
  std::vector<std::string> candidates;
  if (const char* env = std::getenv("KOOP_PYTHON"); env && *env) candidates.push_back(env);
  else candidates = {"python3", "/usr/bin/python3"};
  for (const std::string& py : candidates) {
    const std::string cmd = shell_quote(py) + " -c 'import torch' >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return py;
  }
  return std::nullopt;
}

std::string torch_script() {
  if (const char* env = std::getenv("KOOP_TORCH_SCRIPT"); env && *env) return env;
  return KOOP_TORCH_SCRIPT;
}

/// The torch script kept running in --serve mode: a case name written to it comes back as `case NAME US`, so each
/// torch case is timed right after its koop twin and both see the same machine load.
class TorchServer {
 public:
  /// Starts `python script --serve --min-time T` and reads its `blas TEXT` line; throws koop::Error on failure.
  TorchServer(const std::string& python, const std::string& script, double min_time) : script_(script) {
    int to_child[2], from_child[2];
    if (pipe(to_child) != 0 || pipe(from_child) != 0) throw Error("bench koopman: cannot make pipes");
    const std::string min_time_arg = fmt::format("{}", min_time);
    pid_ = fork();
    if (pid_ < 0) throw Error("bench koopman: cannot start the torch script");
    if (pid_ == 0) {
      dup2(to_child[0], STDIN_FILENO);
      dup2(from_child[1], STDOUT_FILENO);
      for (int fd : {to_child[0], to_child[1], from_child[0], from_child[1]}) close(fd);
      execlp(python.c_str(), python.c_str(), script.c_str(), "--serve", "--min-time", min_time_arg.c_str(),
             static_cast<char*>(nullptr));
      _exit(127);
    }
    close(to_child[0]);
    close(from_child[1]);
    // A script that died must surface as an error from the next write, not as SIGPIPE.
    std::signal(SIGPIPE, SIG_IGN);
    to_ = fdopen(to_child[1], "w");
    from_ = fdopen(from_child[0], "r");
    const std::string first = read_line();
    if (first.rfind("blas ", 0) != 0) fail("did not start (no `blas` line)");
    blas_ = first.substr(5);
  }
  ~TorchServer() {
    if (to_) std::fclose(to_);  // end of input: the script exits
    if (from_) std::fclose(from_);
    if (pid_ > 0) waitpid(pid_, nullptr, 0);
  }
  TorchServer(const TorchServer&) = delete;
  TorchServer& operator=(const TorchServer&) = delete;

  /// Which BLAS torch loaded, as the script describes it.
  const std::string& blas() const { return blas_; }

  /// Microseconds per call of the named case.
  double time(const std::string& name) {
    if (std::fprintf(to_, "%s\n", name.c_str()) < 0 || std::fflush(to_) != 0) fail("has exited");
    const std::string line = read_line();
    std::istringstream in(line);
    std::string tag, got;
    double us = 0;
    if (!(in >> tag >> got >> us) || tag != "case" || got != name)
      fail(fmt::format("answered '{}' for {}", line, name));
    return us;
  }

 private:
  std::string read_line() {
    std::string line;
    std::array<char, 512> buf{};
    while (std::fgets(buf.data(), static_cast<int>(buf.size()), from_)) {
      line += buf.data();
      if (!line.empty() && line.back() == '\n') {
        line.pop_back();
        return line;
      }
    }
    fail("stopped answering (its messages, if any, are above)");
  }
  [[noreturn]] void fail(const std::string& what) {
    throw Error(fmt::format("bench koopman: the torch script {} {}", script_, what));
  }

  std::string script_;
  pid_t pid_ = -1;
  std::FILE* to_ = nullptr;
  std::FILE* from_ = nullptr;
  std::string blas_;
};

}  // namespace

int run_koopman(const SuiteOptions& o) {
  const std::vector<RiccatiCase> cases = register_riccati_cases();
  const std::regex filter = case_filter(o, "koopman");
  std::vector<const RiccatiCase*> selected;
  for (const RiccatiCase& c : cases)
    if (std::regex_search(c.name, filter)) selected.push_back(&c);
  if (selected.empty()) {
    std::cerr << "koop bench koopman: no case matches '" << o.filter << "'\n";
    return 2;
  }
  std::string python;
  const std::string script = torch_script();
  if (o.torch) {
    std::optional<std::string> found = find_torch_python();
    if (!found) {
      std::cerr << "koop bench koopman --torch: no python3 here can import torch; install it with "
                   "`apt-get install -y python3-torch libopenblas0-pthread`\n";
      return 2;
    }
    if (!std::filesystem::exists(script)) {
      std::cerr << "koop bench koopman --torch: the torch script " << script
                << " is missing (set KOOP_TORCH_SCRIPT to its path)\n";
      return 2;
    }
    python = *found;
  }

  std::optional<TorchServer> torch;
  if (o.torch) torch.emplace(python, script, o.min_time);

  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::vector<JsonField>> records;
  if (torch) {
    std::cout << "torch side: " << torch->blas() << "; float32, 1 thread; each case timed right after its koop twin\n";
    std::cout << fmt::format("{:<26} {:>12} {:>9} {:>12} {:>9} {:>7}\n", "case", "koop us", "GFLOP/s", "torch us",
                             "ratio", "goal");
  } else {
    std::cout << fmt::format("{:<26} {:>12} {:>9}\n", "case", "koop us", "GFLOP/s");
  }
  std::cout << std::flush;
  int met = 0, with_goal = 0;
  std::map<std::string, double> torch_times, koop_times;  // a torch case compared twice is timed once
  for (const RiccatiCase* c : selected) {
    const std::map<std::string, Measurement> res = run_registered("^koopman/" + c->name + "$", o.min_time);
    auto k = res.find("koopman/" + c->name);
    if (k == res.end()) continue;
    const double koop_us = k->second.ns / 1e3;
    koop_times[c->name] = koop_us;
    const double gflops = c->flops > 0 ? c->flops / (koop_us * 1e3) : nan;
    const std::string rate = c->flops > 0 ? fmt::format("{:.2f}", gflops) : "-";
    double torch_us = nan, ratio = nan;
    if (torch && c->torch_name.empty()) {
      std::cout << fmt::format("{:<26} {:>12.2f} {:>9} {:>12} {:>9} {:>7}\n", c->name, koop_us, rate, "-", "-", "-");
    } else if (torch) {
      auto cached = torch_times.find(c->torch_name);
      torch_us = cached != torch_times.end() ? cached->second
                                             : (torch_times[c->torch_name] = torch->time(c->torch_name));
      ratio = torch_us / koop_us;
      std::string mark;
      if (c->goal > 0) {
        ++with_goal;
        met += ratio >= c->goal;
        mark = ratio >= c->goal ? "  met" : "  MISSED";
      }
      std::cout << fmt::format("{:<26} {:>12.2f} {:>9} {:>12.2f} {:>9.1f} {:>7}{}\n", c->name, koop_us, rate, torch_us,
                               ratio, c->goal > 0 ? fmt::format(">={}", c->goal) : "-", mark);
    } else {
      std::cout << fmt::format("{:<26} {:>12.2f} {:>9}\n", c->name, koop_us, rate);
    }
    std::cout << std::flush;
    records.push_back({str("case", c->name), num("koop_us", koop_us), num("gflops", gflops),
                       str("torch_case", c->torch_name), num("torch_us", torch_us), num("ratio", ratio),
                       num("goal", c->goal > 0 ? c->goal : nan)});
  }
  if (torch) std::cout << fmt::format("goals met: {} of {} (ratio = torch us / koop us, same run)\n", met, with_goal);
  // Block-diagonal against dense A from this run, where both of a pair ran.
  bool header = false;
  for (const RiccatiCase* c : selected) {
    const std::string& name = c->name;
    if (name.rfind("block_", 0) != 0) continue;
    auto block = koop_times.find(name), dense = koop_times.find("dense_" + name.substr(6));
    if (block == koop_times.end() || dense == koop_times.end()) continue;
    const double block_us = block->second;
    if (!header)
      std::cout << fmt::format("{:<20} {:>12} {:>12} {:>14}\n", "block vs dense", "dense us", "block us",
                               "dense / block");
    header = true;
    std::cout << fmt::format("{:<20} {:>12.2f} {:>12.2f} {:>14.1f}\n", name.substr(6), dense->second, block_us,
                             dense->second / block_us);
  }
  if (!o.json_path.empty()) write_json(o.json_path, records);
  return 0;
}

}  // namespace koop::bench
