#include "koop/tape/gradcheck.hpp"

#include <cmath>
#include <ostream>

#include <fmt/format.h>

#include "koop/tape/ops.hpp"

namespace koop {

namespace {

/// <W, y> for the seed W.
double project(Var<double> y, const Matrix<double>& w) { return (y.value().array() * w.array()).sum(); }

std::vector<Matrix<double>> grads_of(const std::vector<Param<double>*>& params) {
  std::vector<Matrix<double>> g;
  for (const Param<double>* p : params) g.push_back(p->grad);
  return g;
}

void zero_grads(const std::vector<Param<double>*>& params) {
  for (Param<double>* p : params) p->zero_grad();
}

/// Runs the check; throws koop::Error on a failure of the function itself.
void check(const std::vector<Param<double>*>& params, const GradFunction& f, const GradcheckOptions& o,
           GradcheckResult& r) {
  Tape<double> tape;
  Var<double> y = f(tape);
  for (const Param<double>* p : params) r.shapes += fmt::format("{}x{} ", p->value.rows(), p->value.cols());
  r.shapes += fmt::format("-> {}x{}", y.rows(), y.cols());
  if (!y.value().allFinite()) throw Error("the function's value is not finite at the test point");
  Rng rng(o.seed);
  const Matrix<double> w = rng.normal_matrix<double>(y.rows(), y.cols());

  zero_grads(params);
  tape.backward(y, w);
  const std::vector<Matrix<double>> analytic = grads_of(params);

  zero_grads(params);
  tape.backward(y, w);
  const std::vector<Matrix<double>> again = grads_of(params);

  zero_grads(params);
  tape.backward(y, 2.0 * w);
  const std::vector<Matrix<double>> doubled = grads_of(params);

  Tape<double> probe;
  auto evaluate = [&] {
    probe.reset();
    NoGrad<double> no_grad(probe);
    return project(f(probe), w);
  };
  double worst_violation = -1;
  for (std::size_t k = 0; k < params.size(); ++k) {
    Param<double>& p = *params[k];
    if (!p.requires_grad) continue;  // frozen: backward leaves it alone by design
    for (Index j = 0; j < p.value.cols(); ++j) {
      for (Index i = 0; i < p.value.rows(); ++i) {
        const double x = p.value(i, j);
        const double h = o.step * std::max(1.0, std::abs(x));
        p.value(i, j) = x + h;
        const double plus = evaluate();
        p.value(i, j) = x - h;
        const double minus = evaluate();
        p.value(i, j) = x;
        const double numeric = (plus - minus) / (2 * h);
        const double a = analytic[k](i, j);
        const double err = std::abs(a - numeric);
        const double bound = o.atol + o.rtol * std::abs(numeric);
        r.max_abs_err = std::max(r.max_abs_err, std::isfinite(err) ? err : INFINITY);
        r.max_rel_err = std::max(r.max_rel_err, std::isfinite(err) ? err / (std::abs(numeric) + o.atol) : INFINITY);
        const double violation = std::isfinite(err) ? err - bound : INFINITY;
        if (violation > worst_violation) {
          worst_violation = violation;
          r.worst = fmt::format("{}[{},{}]: analytic {:.10g}, numeric {:.10g}", p.name, i, j, a, numeric);
        }
        r.repeat_ok = r.repeat_ok && again[k](i, j) == a;
        const double twice = doubled[k](i, j);
        r.linear_ok = r.linear_ok && std::abs(twice - 2 * a) <= o.atol + o.rtol * std::abs(2 * a);
        ++r.elements;
      }
    }
  }
  r.pass = worst_violation <= 0 && r.repeat_ok && r.linear_ok;
}

}  // namespace

GradcheckResult gradcheck(const std::vector<Param<double>*>& params, const GradFunction& f,
                          const GradcheckOptions& options) {
  GradcheckResult r;
  std::vector<Matrix<double>> values, grads = grads_of(params);
  for (const Param<double>* p : params) values.push_back(p->value);
  try {
    check(params, f, options, r);
  } catch (const std::exception& e) {
    r.error = e.what();
    r.pass = false;
  }
  for (std::size_t k = 0; k < params.size(); ++k) {
    params[k]->value = values[k];
    params[k]->grad = grads[k];
  }
  return r;
}

std::string to_string(const GradcheckResult& r) {
  std::string s = fmt::format("{}{}{}: {} ({} elements, max abs err {:.2e}, max rel err {:.2e})", r.name,
                              r.name.empty() || r.shapes.empty() ? "" : " ", r.shapes, r.pass ? "pass" : "FAIL",
                              r.elements, r.max_abs_err, r.max_rel_err);
  if (!r.pass && !r.worst.empty()) s += "; worst element " + r.worst;
  if (!r.repeat_ok) s += "; backward run twice disagrees";
  if (!r.linear_ok) s += "; a doubled seed does not double the gradient";
  if (!r.error.empty()) s += "; error: " + r.error;
  return s;
}

std::ostream& operator<<(std::ostream& os, const GradcheckResult& r) { return os << to_string(r); }

// ----- inputs and cases -----

namespace {
/// A hash that is the same on every platform, so each case draws the same inputs everywhere.
std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char ch : s) h = (h ^ ch) * 0x100000001b3ull;
  return h;
}
}  // namespace

InputSpec normal_input(Index rows, Index cols) {
  return {rows, cols, [](Rng& g, Index r, Index c) { return g.normal_matrix<double>(r, c); }};
}

InputSpec uniform_input(Index rows, Index cols, double lo, double hi) {
  return {rows, cols, [lo, hi](Rng& g, Index r, Index c) { return g.uniform_matrix<double>(r, c, lo, hi); }};
}

InputSpec away_from_zero_input(Index rows, Index cols) {
  return {rows, cols, [](Rng& g, Index r, Index c) {
            Matrix<double> m(r, c);
            for (Index j = 0; j < c; ++j)
              for (Index i = 0; i < r; ++i) m(i, j) = (g.uniform() < 0.5 ? -1 : 1) * g.uniform(0.2, 1.5);
            return m;
          }};
}

InputSpec symmetric_input(std::vector<double> eigenvalues) {
  const auto n = static_cast<Index>(eigenvalues.size());
  return {n, n, [eigenvalues](Rng& g, Index r, Index) {
            // Orthonormal eigenvectors from Gram-Schmidt on a Gaussian matrix.
            Matrix<double> q = g.normal_matrix<double>(r, r);
            for (Index j = 0; j < r; ++j) {
              for (Index k = 0; k < j; ++k) q.col(j) -= q.col(k).dot(q.col(j)) * q.col(k);
              q.col(j).normalize();
            }
            Eigen::VectorXd d = Eigen::Map<const Eigen::VectorXd>(eigenvalues.data(), r);
            return Matrix<double>(q * d.asDiagonal() * q.transpose());
          }};
}

GradcheckCase op_case(std::string name, std::vector<InputSpec> inputs, OpFunction f, std::string group) {
  GradcheckCase c;
  c.name = name;
  c.group = std::move(group);
  c.run = [name, inputs = std::move(inputs), f = std::move(f)](const GradcheckOptions& o) {
    Rng rng(o.seed ^ fnv1a(name));
    std::vector<Param<double>> params;
    params.reserve(inputs.size());
    for (std::size_t i = 0; i < inputs.size(); ++i)
      params.emplace_back(fmt::format("in{}", i), inputs[i].draw(rng, inputs[i].rows, inputs[i].cols));
    std::vector<Param<double>*> ptrs;
    for (Param<double>& p : params) ptrs.push_back(&p);
    GradFunction g = [&](Tape<double>& t) {
      std::vector<Var<double>> vars;
      for (Param<double>& p : params) vars.push_back(t.param(p));
      return f(t, vars);
    };
    GradcheckResult r = gradcheck(ptrs, g, o);
    r.name = name;
    return r;
  };
  return c;
}

void GradcheckRegistry::add(GradcheckCase c) {
  if (find(c.name)) throw Error(fmt::format("gradcheck: a case named '{}' is already registered", c.name));
  cases_.push_back(std::move(c));
}

const GradcheckCase* GradcheckRegistry::find(std::string_view name) const {
  for (const GradcheckCase& c : cases_)
    if (c.name == name) return &c;
  return nullptr;
}

}  // namespace koop
