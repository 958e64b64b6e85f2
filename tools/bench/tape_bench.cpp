// `koop bench tape`: what a node costs on the tape, next to the same computation written by hand in Eigen.
// Tiny-op cases run a chain of kChain nodes forward and backward and report ns per node; the others report
// ns per forward+backward.

#include <benchmark/benchmark.h>

#include <Eigen/Cholesky>

#include <iostream>
#include <regex>

#include <fmt/format.h>

#include "koop/tape/ops.hpp"
#include "koop/core/rng.hpp"
#include "tools/bench/harness.hpp"

namespace koop::bench {

namespace {

constexpr int kChain = 64;

using Md = Matrix<double>;

Md orthogonalish(Rng& rng, Index n) {
  Md q = rng.normal_matrix<double>(n, n);
  for (Index j = 0; j < n; ++j) {
    for (Index k = 0; k < j; ++k) q.col(j) -= q.col(k).dot(q.col(j)) * q.col(k);
    q.col(j).normalize();
  }
  return q;
}

// ----- tiny ops: a chain of kChain nodes -----

enum class Tiny { Matmul, Add, Tanh };

void tiny_tape(benchmark::State& state, Tiny op) {
  Rng rng(1);
  Tape<double> t;
  Param<double> x0("x0", rng.normal_matrix<double>(4, 4)), w("w", orthogonalish(rng, 4));
  for (auto _ : state) {
    Var<double> y = t.param(x0), wv = t.param(w);
    for (int i = 0; i < kChain; ++i) {
      switch (op) {
        case Tiny::Matmul: y = matmul(y, wv); break;
        case Tiny::Add: y = add(y, wv); break;
        case Tiny::Tanh: y = tanh(y); break;
      }
    }
    t.backward(y, Md::Ones(4, 4));
    benchmark::DoNotOptimize(x0.grad.data());
    t.reset();
  }
  state.SetItemsProcessed(state.iterations() * kChain);
}

void tiny_eigen(benchmark::State& state, Tiny op) {
  Rng rng(1);
  Md x0 = rng.normal_matrix<double>(4, 4), w = orthogonalish(rng, 4);
  Md dx0 = Md::Zero(4, 4), dw = Md::Zero(4, 4);
  std::vector<Md> ys(kChain + 1, Md(4, 4));
  Md g(4, 4), g2(4, 4);
  for (auto _ : state) {
    ys[0] = x0;
    for (int i = 0; i < kChain; ++i) {
      switch (op) {
        case Tiny::Matmul: ys[i + 1].noalias() = ys[i] * w; break;
        case Tiny::Add: ys[i + 1] = ys[i] + w; break;
        case Tiny::Tanh: ys[i + 1] = ys[i].array().tanh(); break;
      }
    }
    g.setOnes();
    for (int i = kChain; i > 0; --i) {
      switch (op) {
        case Tiny::Matmul:
          dw.noalias() += ys[i - 1].transpose() * g;
          g2.noalias() = g * w.transpose();
          g.swap(g2);
          break;
        case Tiny::Add: dw += g; break;
        case Tiny::Tanh: g.array() *= 1 - ys[i].array().square(); break;
      }
    }
    dx0 += g;
    benchmark::DoNotOptimize(dx0.data());
  }
  state.SetItemsProcessed(state.iterations() * kChain);
}

// ----- guarded solve -----

void solve_tape(benchmark::State& state, Index n) {
  Rng rng(2);
  Md a = rng.normal_matrix<double>(n, n);
  Param<double> m("m", a * a.transpose() + Md::Identity(n, n)), y("y", rng.normal_matrix<double>(n, 1));
  Tape<double> t;
  for (auto _ : state) {
    Var<double> x = solve_spd(t.param(m), t.param(y));
    t.backward(x, Md::Ones(n, 1));
    benchmark::DoNotOptimize(m.grad.data());
    t.reset();
  }
}

void solve_eigen(benchmark::State& state, Index n) {
  Rng rng(2);
  Md a = rng.normal_matrix<double>(n, n);
  Md m = a * a.transpose() + Md::Identity(n, n), y = rng.normal_matrix<double>(n, 1);
  Md dm = Md::Zero(n, n), dy = Md::Zero(n, 1), x(n, 1), g(n, 1);
  Eigen::LLT<Md> llt(n);
  for (auto _ : state) {
    llt.compute(m);
    x = llt.solve(y);
    g = llt.solve(Md::Ones(n, 1));
    dy += g;
    dm.noalias() -= 0.5 * (g * x.transpose() + x * g.transpose());
    benchmark::DoNotOptimize(dm.data());
  }
}

// ----- MLP 8 -> 32 -> 32 -> 4, tanh -----

template <class S>
struct MlpWeights {
  explicit MlpWeights(Rng& rng) {
    const Index widths[] = {8, 32, 32, 4};
    for (int l = 0; l < 3; ++l) {
      w.emplace_back(fmt::format("w{}", l), rng.normal_matrix<S>(widths[l], widths[l + 1], 0.3));
      b.emplace_back(fmt::format("b{}", l), rng.normal_matrix<S>(1, widths[l + 1], 0.1));
    }
  }
  std::vector<Param<S>> w, b;
};

template <class S>
void mlp_tape(benchmark::State& state, Index batch) {
  Rng rng(3);
  MlpWeights<S> p(rng);
  Matrix<S> x = rng.normal_matrix<S>(batch, 8);
  Tape<S> t;
  for (auto _ : state) {
    Var<S> h = t.constant(x);
    for (int l = 0; l < 3; ++l) {
      h = affine(h, t.param(p.w[l]), t.param(p.b[l]));
      if (l < 2) h = tanh(h);
    }
    t.backward(sum(h));
    benchmark::DoNotOptimize(p.w[0].grad.data());
    t.reset();
  }
  state.SetItemsProcessed(state.iterations() * batch);
}

template <class S>
void mlp_eigen(benchmark::State& state, Index batch) {
  using M = Matrix<S>;
  Rng rng(3);
  MlpWeights<S> p(rng);
  M x = rng.normal_matrix<S>(batch, 8);
  M h1(batch, 32), h2(batch, 32), out(batch, 4), g2(batch, 32), g1(batch, 32);
  std::vector<M> dw = {M::Zero(8, 32), M::Zero(32, 32), M::Zero(32, 4)};
  std::vector<M> db = {M::Zero(1, 32), M::Zero(1, 32), M::Zero(1, 4)};
  for (auto _ : state) {
    h1.noalias() = x * p.w[0].value;
    h1.rowwise() += p.b[0].value.row(0);
    h1 = h1.array().tanh();
    h2.noalias() = h1 * p.w[1].value;
    h2.rowwise() += p.b[1].value.row(0);
    h2 = h2.array().tanh();
    out.noalias() = h2 * p.w[2].value;
    out.rowwise() += p.b[2].value.row(0);
    // backward of sum(out): dout = 1
    out.setOnes();
    dw[2].noalias() += h2.transpose() * out;
    db[2] += out.colwise().sum();
    g2.noalias() = out * p.w[2].value.transpose();
    g2.array() *= 1 - h2.array().square();
    dw[1].noalias() += h1.transpose() * g2;
    db[1] += g2.colwise().sum();
    g1.noalias() = g2 * p.w[1].value.transpose();
    g1.array() *= 1 - h1.array().square();
    dw[0].noalias() += x.transpose() * g1;
    db[0] += g1.colwise().sum();
    benchmark::DoNotOptimize(dw[0].data());
  }
  state.SetItemsProcessed(state.iterations() * batch);
}

struct TapeCase {
  std::string name;
  bool per_node;
};

std::vector<TapeCase> register_tape_cases() {
  std::vector<TapeCase> cases;
  auto reg = [&](const std::string& name, bool per_node, auto koop_fn, auto eigen_fn) {
    benchmark::RegisterBenchmark(("tape/" + name + "/koop").c_str(), koop_fn);
    benchmark::RegisterBenchmark(("tape/" + name + "/eigen").c_str(), eigen_fn);
    cases.push_back({name, per_node});
  };
  const std::pair<const char*, Tiny> tiny[] = {{"matmul_4x4", Tiny::Matmul}, {"add_4x4", Tiny::Add}, {"tanh_4x4", Tiny::Tanh}};
  for (auto [name, op] : tiny)
    reg(std::string("node_") + name, true, [op](benchmark::State& s) { tiny_tape(s, op); },
        [op](benchmark::State& s) { tiny_eigen(s, op); });
  for (Index n : {4, 8})
    reg(fmt::format("solve_spd_{}x{}", n, n), false, [n](benchmark::State& s) { solve_tape(s, n); },
        [n](benchmark::State& s) { solve_eigen(s, n); });
  for (Index batch : {1, 64, 4096}) {
    reg(fmt::format("mlp_b{}_f32", batch), false, [batch](benchmark::State& s) { mlp_tape<float>(s, batch); },
        [batch](benchmark::State& s) { mlp_eigen<float>(s, batch); });
    reg(fmt::format("mlp_b{}_f64", batch), false, [batch](benchmark::State& s) { mlp_tape<double>(s, batch); },
        [batch](benchmark::State& s) { mlp_eigen<double>(s, batch); });
  }
  return cases;
}

}  // namespace

int run_tape(const SuiteOptions& o) {
  std::vector<TapeCase> cases = register_tape_cases();
  std::string filter = o.filter.empty() ? "tape/" : "tape/.*(" + o.filter + ")";
  std::map<std::string, Measurement> res = run_registered(filter, o.min_time);
  std::vector<std::vector<JsonField>> records;
  std::cout << fmt::format("{:<20} {:>12} {:>12} {:>8} {:>14}\n", "case", "koop ns", "eigen ns", "ratio", "overhead ns");
  for (const TapeCase& c : cases) {
    auto k = res.find("tape/" + c.name + "/koop"), e = res.find("tape/" + c.name + "/eigen");
    if (k == res.end() || e == res.end()) continue;
    const double div = c.per_node ? kChain : 1;
    const double kns = k->second.ns / div, ens = e->second.ns / div;
    std::cout << fmt::format("{:<20} {:>12.1f} {:>12.1f} {:>8.2f} {:>14.1f}{}\n", c.name, kns, ens, kns / ens, kns - ens,
                             c.per_node ? "  (per node)" : "");
    records.push_back({str("case", c.name), num("ns", kns), num("eigen_ns", ens), num("ratio", kns / ens),
                       str("unit", c.per_node ? "per node" : "per forward+backward")});
  }
  if (records.empty()) {
    std::cerr << "koop bench tape: no case matches '" << o.filter << "'\n";
    return 2;
  }
  if (!o.json_path.empty()) write_json(o.json_path, records);
  return 0;
}

}  // namespace koop::bench
