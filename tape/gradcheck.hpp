#pragma once
// Gradient checking (docs/design.md §4): analytic vector-Jacobian products from backward() against central
// differences, in double. Usable on any function of parameters: a user's own op, layer or whole model.

#include <functional>
#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

#include "koop/core/rng.hpp"
#include "koop/tape/tape.hpp"

namespace koop {

struct GradcheckOptions {
  double atol = 1e-6;      ///< pass when |analytic - numeric| <= atol + rtol * |numeric|
  double rtol = 1e-5;
  double step = 1e-6;      ///< central-difference step h = step * max(1, |x|)
  std::uint64_t seed = 1;  ///< draws the output seed (and, in registered cases, the inputs)
};

struct GradcheckResult {
  std::string name;          ///< set by registered cases; empty from gradcheck()
  std::string shapes;        ///< the parameters' shapes and the output's, e.g. "4x3 3x5 -> 4x5"
  double max_abs_err = 0;    ///< max |analytic - numeric| over all elements
  double max_rel_err = 0;    ///< max |analytic - numeric| / (|numeric| + atol)
  std::string worst;         ///< the element with the largest violation, with both values
  bool repeat_ok = true;     ///< backward run twice gives identical gradients
  bool linear_ok = true;     ///< seeding with 2 ybar doubles the gradient
  bool pass = false;
  std::string error;         ///< set when the function threw or gave a non-finite value
  std::size_t elements = 0;  ///< number of gradient elements compared
};

/// A function recorded on a double tape, reading the parameters being checked.
using GradFunction = std::function<Var<double>(Tape<double>&)>;

/// Checks d<W, f>/dp for a random seed W against central differences, for every element of every parameter;
/// also checks that backward twice agrees and that a doubled seed doubles the gradient. Parameters with
/// requires_grad off are skipped. Parameter values and gradients are restored afterwards.
GradcheckResult gradcheck(const std::vector<Param<double>*>& params, const GradFunction& f,
                          const GradcheckOptions& options = {});

/// One line: name, shapes, pass or FAIL, the errors, and on failure the worst element and what else failed.
std::string to_string(const GradcheckResult& r);
/// Writes to_string(r).
std::ostream& operator<<(std::ostream& os, const GradcheckResult& r);

/// A named check that `koop gradcheck` and the tests run.
struct GradcheckCase {
  std::string name;
  std::string group;  ///< library it checks: "tape", "nn", "koopman"
  std::function<GradcheckResult(const GradcheckOptions&)> run;
};

/// How a case draws one input matrix.
struct InputSpec {
  Index rows, cols;
  std::function<Matrix<double>(Rng&, Index, Index)> draw;
};

/// Entries N(0, 1).
InputSpec normal_input(Index rows, Index cols);
/// Entries U(lo, hi).
InputSpec uniform_input(Index rows, Index cols, double lo, double hi);
/// Entries with |x| in [0.2, 1.5] and random sign: away from kinks at 0.
InputSpec away_from_zero_input(Index rows, Index cols);
/// A symmetric positive definite n x n matrix with the given eigenvalues (random eigenvectors).
InputSpec symmetric_input(std::vector<double> eigenvalues);

/// The function of a case: the inputs as leaves on the tape, returning the output.
using OpFunction = std::function<Var<double>(Tape<double>&, const std::vector<Var<double>>&)>;

/// A case checking f over freshly drawn inputs.
GradcheckCase op_case(std::string name, std::vector<InputSpec> inputs, OpFunction f, std::string group = "tape");

/// The checks known to `koop gradcheck`, in registration order.
class GradcheckRegistry {
 public:
  /// Adds a case; names must be unique.
  void add(GradcheckCase c);
  /// All cases.
  const std::vector<GradcheckCase>& cases() const { return cases_; }
  /// The case named `name`, or nullptr.
  const GradcheckCase* find(std::string_view name) const;

 private:
  std::vector<GradcheckCase> cases_;
};

/// Registers one case per op of the tape (both branches of the guarded solves).
void register_tape_cases(GradcheckRegistry& registry);

}  // namespace koop
