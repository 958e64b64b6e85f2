#pragma once
// Box-constrained iLQR with learned dynamics, in the style of locuslab/mpc.pytorch (Amos et al., "Differentiable
// MPC for end-to-end planning and control", 2018), and its gradient on our tape: the comparison of the paper's
// Fig. 2 (c).
//
// Problem (horizon T, controls u_0 … u_{T-1}, states x_0 … x_T, τ_t = [x_t; u_t]):
//   min Σ_{t<T} ½ τ_tᵀ C τ_t + cᵀ τ_t  +  ½ x_Tᵀ C_xx x_T + c_xᵀ x_T
//   s.t. x_{t+1} = f(x_t, u_t),  lo <= u_t <= hi
// The terminal cost is the state block of (C, c), as the Riccati recursion of koopman/ starts from S_T = Q.
//
// Each iteration linearises f about the current trajectory (F_t = [A_t B_t]), runs the LQR backward pass in
// deviations (δx, δu) with each stage's control QP solved under the box by projected Newton (box_qp.hpp; the
// clamped coordinates get no feedback), then rolls the nonlinear model forward with u = clamp(ū + α k + K δx)
// and backtracks α = 1, decay, decay², … until the total cost falls; if it falls for none, the iterate stays. So
// the cost never increases over the iterations. The iteration count is fixed (stopping early is an option): a
// converged iteration (feedforward below the tolerance) and those after a failed line search still linearise and
// run the backward pass, but skip the rollouts, which could change nothing.
//
// Gradients (record()): at the returned iterate the last LQR is recorded on a tape with its active set fixed —
// f's values and Jacobians as functions of the network's weights, the cost's (C, c) and x_0 as tape inputs, the
// backward recursion over the free controls only (the clamped ones are constants at their bounds), and the
// forward rollout of the linear model. This is the derivative mpc.pytorch takes (of the LQR at the fixed point); it is
// the exact derivative of the solution for linear dynamics and, for nonlinear ones, leaves out the second
// derivatives of f, as mpc.pytorch does.

#include <vector>

#include "koop/il/box_qp.hpp"
#include "koop/il/nn_dynamics.hpp"

namespace koop::il {

/// The quadratic stage cost ½ τᵀ C τ + cᵀ τ over τ = [x; u] (mpc.pytorch's QuadCost, the same at every stage).
template <class S>
struct QuadCost {
  Matrix<S> C;  ///< (n + m) x (n + m), symmetric positive semidefinite with C_uu positive definite
  Matrix<S> c;  ///< (n + m) x 1
};

struct IlqrDef {
  int horizon = 10;                 ///< T
  int iterations = 32;              ///< linearise + backward pass + line search, this many times
  double line_search_decay = 0.2;   ///< α shrinks by this factor per rejected try (mpc.pytorch's default)
  int line_search_steps = 10;       ///< tries per iteration (mpc.pytorch's max_linesearch_iter)
  double tolerance = 1e-7;          ///< an iteration whose feedforward max|k_t| is below tolerance (1 + max|u|)
                                    ///< has converged: its rollout is skipped (raised to 64 ε of the scalar type)
  bool stop_when_converged = false;  ///< leave at the first converged (or stalled) iteration instead of running all
  BoxQpDef qp;                      ///< the control QP of each stage
};

/// What solve() returns.
template <class S>
struct IlqrSolution {
  Matrix<S> x;                 ///< (T + 1) x n: the states, one row per step, x_0 first
  Matrix<S> u;                 ///< T x m: the controls
  std::vector<double> costs;   ///< the total cost before the first iteration and after each one
  int iterations = 0;          ///< iterations run
  int accepted = 0;            ///< iterations whose line search took a step
  int converged_at = -1;       ///< the first converged iteration (1-based), -1 if none
  int stalled_at = -1;         ///< the iteration whose line search found no step that lowers the cost (the
                               ///< iterate stays, and later iterations, which would repeat it, skip their
                               ///< rollouts), -1 if none: a minimum to rounding where the tolerance is tighter
  int rollouts = 0;            ///< nonlinear rollouts of the line searches
};

/// What record() puts on the tape.
template <class S>
struct IlqrTape {
  Var<S> u;  ///< T x m controls; u[0] is the MPC action
  Var<S> x;  ///< (T + 1) x n states
  int free_controls = 0;  ///< control coordinates left free over the horizon (the rest are clamped at a bound)
};

/// A box-constrained iLQR over NnDynamics; keeps its buffers between solves.
template <class S>
class Ilqr {
 public:
  using Vec = Eigen::Matrix<S, Eigen::Dynamic, 1>;

  /// A solver for `dynamics` (kept by reference), `cost` and the control bounds lo, hi (m entries each, -inf and
  /// inf allowed). Throws koop::Error naming the argument on wrong sizes, a non-finite or asymmetric C, lo > hi,
  /// or a Def out of range.
  Ilqr(NnDynamics<S>& dynamics, QuadCost<S> cost, Vec lo, Vec hi, const IlqrDef& def);

  /// Runs def().iterations iterations from x0 (n entries), starting from the controls u_init (T x m, clamped into
  /// the bounds) or from zeros (clamped) when u_init is null. Throws koop::Error on wrong sizes or NaN input.
  IlqrSolution<S> solve(const Eigen::Ref<const Vec>& x0, const Matrix<S>* u_init = nullptr);

  /// Records the LQR about `sol` on the tape with the active set of its control QPs fixed (see the file comment):
  /// x0 (1 x n), cost_c ((n + m) x (n + m), symmetrised) and cost_vec ((n + m) x 1) are the tape's versions of
  /// the solver's x0 and cost, whose values must equal them; the network's weights enter as parameters. The
  /// values of the outputs are sol's; with `step_value` they are sol plus the recorded LQR step instead (a
  /// function whose finite differences match its gradient, for gradient checks). Throws koop::Error on sizes or
  /// values that do not match the solver.
  IlqrTape<S> record(Tape<S>& t, const IlqrSolution<S>& sol, Var<S> x0, Var<S> cost_c, Var<S> cost_vec,
                     bool step_value = false);

  /// The total cost of a trajectory ((T + 1) x n states, T x m controls).
  double total_cost(const Matrix<S>& x, const Matrix<S>& u) const;

  /// The settings.
  const IlqrDef& def() const { return def_; }
  /// The cost.
  const QuadCost<S>& cost() const { return cost_; }

 private:
  double cost_of(const Matrix<S>& x, const Matrix<S>& u) const;  // column layout: n x (T + 1), m x T
  S rollout(const Eigen::Ref<const Vec>& x0, S alpha);
  void linearize();
  S backward();

  NnDynamics<S>& f_;
  QuadCost<S> cost_;
  Vec lo_, hi_;
  IlqrDef def_;
  Index n_, m_;
  int horizon_;
  Matrix<S> x_, u_, x_new_, u_new_;        // current and candidate trajectories, one row per step
  std::vector<Matrix<S>> jac_;             // [A_t B_t], n x (n + m)
  std::vector<Matrix<S>> gain_;            // K_t, m x n
  std::vector<Vec> ff_;                    // k_t
};

extern template class Ilqr<float>;
extern template class Ilqr<double>;

}  // namespace koop::il
