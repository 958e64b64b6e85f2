#pragma once
// The Koopman LQR policy (paper Eq. 14-20, docs/design.md §6): an MLP observable phi lifts the state to k
// dimensions, where phi(x') ~ A phi(x) + B u; the action is the first control of the T-step LQR in that space,
// u = -K0 phi(x) + k0. Everything is differentiable; the real-time path caches K0 and k0 and runs phi alone.

#include <span>
#include <string>
#include <vector>

#include "koop/koopman/riccati.hpp"
#include "koop/koopman/riccati_blocks.hpp"
#include "koop/nn/linear.hpp"

namespace koop::koopman {

/// Where the regulation target of the LQR cost comes from.
enum class GoalMode {
  Latent,  ///< a learned latent goal g (1 x k)
  State,   ///< a learned state goal x_g (1 x n) mapped through phi
  Origin,  ///< g = 0
};

/// Parses "latent", "state" or "origin"; throws koop::Error listing them.
GoalMode goal_mode_from_name(const std::string& name);

/// The form of the latent dynamics A.
enum class Dynamics {
  Dense,          ///< a free k x k matrix (the paper's)
  BlockDiagonal,  ///< 2 x 2 rotation-scaling and 1 x 1 blocks from eigenvalue radii and angles (block_diagonal.hpp)
};

/// Parses "dense" or "block-diagonal"; throws koop::Error listing them.
Dynamics dynamics_from_name(const std::string& name);
/// The name dynamics_from_name() parses.
std::string dynamics_name(Dynamics d);

/// A batch of transitions (x, u, x'), each N rows.
template <class S>
struct Transitions {
  Var<S> x, u, x_next;
};

/// Everything one forward pass computes, for the policy loss and the auxiliary losses alike.
template <class S>
struct KoopmanForward {
  Var<S> x;              ///< the states it was computed for
  Var<S> phi;            ///< N x k
  Var<S> x_next;         ///< the fit batch's next states, when forward() was given a batch of transitions from x
  Var<S> phi_next;       ///< phi(x_next), computed in the same pass as phi (else empty)
  Var<S> u;              ///< N x m: -phi K0^T + k0^T
  Var<S> a, b;           ///< the dynamics used (the parameters, or the least-squares fit); A is always k x k
  Var<S> a_blocks;       ///< BlockDiagonal dynamics: A in the compact 2 x k form the recursion read (else empty)
  RiccatiTerms<S> lqr;   ///< K0, k0, S0, s0
};

/// KoopmanLqr<S>::Def: the sizes, networks and dynamics of a Koopman-LQR module, for either scalar type.
struct KoopmanLqrDef {
  Index state_dim = 0;   ///< n
  Index action_dim = 0;  ///< m
  Index latent_dim = 4;  ///< k
  int horizon = 5;       ///< T
  std::vector<Index> phi_hidden = {32, 32};
  nn::Activation activation = nn::Activation::Tanh;
  bool decoder = true;  ///< a decoder k -> n for the reconstruction loss
  std::vector<Index> decoder_hidden = {32, 32};
  GoalMode goal = GoalMode::Latent;
  bool learn_r = false;  ///< R is frozen by default (the paper: learning it makes the problem ill-posed)
  bool full_q = false;   ///< Q = L L^T + eps I from a learned lower-triangular L, instead of exp(q) on the diagonal
  bool least_squares = false;  ///< A, B from a regularised least-squares fit of each batch instead of parameters
  double least_squares_reg = 1e-3;
  /// Dense, or BlockDiagonal: A from the eigenvalues of its blocks, its recursion O(k^2) per step (not with
  /// least_squares, whose fit is a dense A).
  Dynamics dynamics = Dynamics::Dense;
  /// BlockDiagonal: how many 1 x 1 blocks (real eigenvalues) follow the 2 x 2 ones; < 0 means k % 2. k minus it
  /// must be even.
  Index real_eigenvalues = -1;
  /// BlockDiagonal: > 0 keeps every eigenvalue magnitude below it (rho = max tanh(raw)); 0 leaves rho = raw free.
  double max_eigen_magnitude = 0;
  /// A ~ N(0, std^2); < 0 means 1/sqrt(k), which keeps its spectral radius near 1. BlockDiagonal draws its
  /// eigenvalues uniformly from the disc of the same radius, std sqrt(k) (capped by max_eigen_magnitude).
  double a_init_std = -1;
  double b_init_std = -1;  ///< B ~ N(0, std^2); < 0 means 1/sqrt(k)
  double log_q_init = 0;   ///< initial log diag Q
  double log_r_init = 0;   ///< initial log diag R
  GuardConfig guard;       ///< the guarded solves of the recursion, in training and in act() alike
};

template <class S>
class KoopmanLqr {
 public:
  /// The module's settings; none depends on the scalar type, so float and double modules share one Def.
  using Def = KoopmanLqrDef;

  /// What the cached recursion says about the current parameters (for logs).
  struct Diagnostics {
    double spectral_radius_a = 0;  ///< max |eigenvalue| of A
    double s0_norm = 0;            ///< |S0|_F
    double k0_norm = 0;            ///< |K0|_F
  };

  /// A module with parameters named `name`.phi..., `name`.A, ... drawn from rng. Throws koop::Error on a bad Def.
  KoopmanLqr(const std::string& name, const Def& def, Rng& rng);
  KoopmanLqr(const KoopmanLqr&) = delete;
  KoopmanLqr& operator=(const KoopmanLqr&) = delete;

  /// The observable phi(x): N x n -> N x k.
  Var<S> encode(Tape<S>& t, Var<S> x);
  /// The decoder: N x k -> N x n (requires Def::decoder).
  Var<S> decode(Tape<S>& t, Var<S> z);
  /// phi, the Riccati recursion and the policy output for a batch of states. In least-squares mode, pass the
  /// batch A and B are fitted to (without one the last fit is used, as a constant). A batch whose states are `x`
  /// also gets phi(x') from the same pass over x and x' stacked (KoopmanForward::phi_next), which fit_loss() uses.
  KoopmanForward<S> forward(Tape<S>& t, Var<S> x, const Transitions<S>* fit_batch = nullptr);
  /// The policy output u (N x m).
  Var<S> policy(Tape<S>& t, Var<S> x) { return forward(t, x).u; }
  /// Cost-to-go J(x) = phi^T S0 phi - 2 phi^T s0 (+ const), one row per state (N x 1).
  Var<S> cost_to_go(const KoopmanForward<S>& f);

  /// The mean over every element of (phi(x') - A phi(x) - B u)^2, with the dynamics of `f` (or the parameters if
  /// null); phi(x) is taken from `f` when f was computed for batch.x. An N x 1 constant `mask` of 1 and 0 leaves
  /// the rows marked 0 out.
  Var<S> fit_loss(Tape<S>& t, const Transitions<S>& batch, const KoopmanForward<S>* f = nullptr, Var<S> mask = {});
  /// The mean over every element of (decode(phi(x)) - x)^2; phi(x) is taken from `f` when f was computed for x.
  Var<S> recons_loss(Tape<S>& t, Var<S> x, const KoopmanForward<S>* f = nullptr);
  /// |A|_F + |B|_F (each as sqrt(sum of squares + 1e-12): a finite gradient at 0).
  Var<S> matrix_norm_loss(Tape<S>& t);
  /// Rolls the latent dynamics from phi(xs[0]) through us and averages (phi(xs[t]) - z_t)^2 over t and every
  /// element.
  Var<S> multi_step_fit_loss(Tape<S>& t, const std::vector<Var<S>>& xs, const std::vector<Var<S>>& us);
  /// The regularised least-squares A (k x k) and B (k x m) for a batch, differentiable with respect to phi.
  std::pair<Var<S>, Var<S>> least_squares_ab(Tape<S>& t, const Transitions<S>& batch);

  /// phi and decoder weights: the "network" parameter group.
  nn::ParamList<S> network_params();
  /// A, B, Q, R and the goal: the "koopman" parameter group (lr 0.01 in the paper).
  nn::ParamList<S> koopman_params();
  /// Both groups.
  nn::ParamList<S> params();

  // ----- the LQR matrices as the recursion sees them -----
  /// A (k x k): the parameter, or the last least-squares fit in least-squares mode.
  Matrix<S> a_matrix() const;
  /// B (k x m): the parameter, or the last least-squares fit in least-squares mode.
  Matrix<S> b_matrix() const;
  /// Q (k x k): diag(exp(log_q)), or L L^T + 1e-6 I with L the lower triangle of q_factor (Def::full_q).
  Matrix<S> q_matrix() const;
  /// R (m x m): diag(exp(log_r)).
  Matrix<S> r_matrix() const;
  /// Sets A (k x k). Throws koop::Error on a wrong shape, a NaN or Inf, or in least-squares mode (A is fitted) or
  /// with BlockDiagonal dynamics (use set_a_eigenvalues).
  void set_a(const Eigen::Ref<const Matrix<S>>& a_new);
  /// BlockDiagonal: sets the radii rho (1 x blocks, signed, each |rho| below max_eigen_magnitude when it is set)
  /// and the angles (1 x pairs, radians) of A's blocks. Throws koop::Error otherwise.
  void set_a_eigenvalues(const Eigen::Ref<const Matrix<S>>& radius, const Eigen::Ref<const Matrix<S>>& angle);
  /// BlockDiagonal: the compact 2 x k form of A (block_diagonal.hpp). Throws koop::Error with dense dynamics.
  Matrix<S> a_blocks_matrix() const;
  /// Number of 2 x 2 blocks of A (0 with dense dynamics).
  Index a_pairs() const { return pairs_; }
  /// Sets B (k x m). Throws koop::Error on a wrong shape, a NaN or Inf, or in least-squares mode (B is fitted).
  void set_b(const Eigen::Ref<const Matrix<S>>& b_new);
  /// Sets Q = diag(d) from its k positive diagonal entries (a k x 1 or 1 x k vector): log_q = log d, or in full-Q
  /// mode q_factor = diag(sqrt(d - 1e-6)), each entry then above 1e-6. Throws koop::Error otherwise.
  void set_q_diagonal(const Eigen::Ref<const Matrix<S>>& d);
  /// Sets Q (k x k): diagonal mode takes a diagonal Q with a positive diagonal; full-Q mode any symmetric Q with
  /// Q - 1e-6 I positive definite (q_factor becomes its Cholesky factor). Throws koop::Error otherwise.
  void set_q(const Eigen::Ref<const Matrix<S>>& q_new);
  /// Sets R = diag(d) from its m positive diagonal entries: log_r = log d. Throws koop::Error otherwise.
  void set_r_diagonal(const Eigen::Ref<const Matrix<S>>& d);
  /// Sets the goal: the latent goal (k entries) in GoalMode::Latent, the state goal (n entries) in GoalMode::State;
  /// throws koop::Error in GoalMode::Origin or on a wrong size.
  void set_goal(const Eigen::Ref<const Matrix<S>>& g);

  // ----- the real-time path -----
  /// Recomputes the cached K0 and k0 from the current parameters (no tape is kept).
  void refresh();
  /// Whether the cache was built from the current values of everything the recursion reads (A, B, Q, R, the
  /// goal, phi's weights in GoalMode::State, the least-squares fit) and the current guard settings. The cache
  /// compares the values themselves, so any write to a parameter, however it is made, makes it stale.
  bool cache_fresh() const;
  /// u = -K0 phi(x) + k0 for one state with no tape and, once warm, no heap allocation. Refreshes a stale cache
  /// first (call refresh() outside a real-time loop to keep that out of it). Throws on wrong sizes or NaN/Inf.
  void act(std::span<const S> x, std::span<S> u);
  /// act() on Eigen vectors (x of n, u of m entries), e.g. an Eigen::VectorXd state.
  void act(const Eigen::Ref<const Eigen::Matrix<S, Eigen::Dynamic, 1>>& x,
           Eigen::Ref<Eigen::Matrix<S, Eigen::Dynamic, 1>> u) {
    act(std::span<const S>(x.data(), static_cast<std::size_t>(x.size())),
        std::span<S>(u.data(), static_cast<std::size_t>(u.size())));
  }
  /// act() for a batch of states (N x n) into u (N x m), as rollouts of many envs need; allocation-free once warm
  /// for a given N.
  void act_batch(const Eigen::Ref<const Matrix<S>>& x, Eigen::Ref<Matrix<S>> u);
  /// The cached feedback K0 (m x k), as of the last refresh().
  const Matrix<S>& cached_gain() const { return cache_k_; }
  /// The cached feedforward k0 (m x 1), as of the last refresh().
  const Matrix<S>& cached_feedforward() const { return cache_kff_; }

  /// Guard settings of the Riccati solves, shared by the training recursion and the cached one of act().
  GuardConfig& guard() { return guard_; }
  /// Spectral radius of A, |S0| and |K0| of the cached recursion (refreshed first if stale).
  Diagnostics diagnostics();
  /// The definition the module was built from.
  const Def& def() const { return def_; }

  // The parameters. Writing their values directly is fine (the cache notices); the setters above say what the
  // values mean and check them.
  nn::Mlp<S> phi;       ///< the observable n -> k
  nn::Mlp<S> decoder;   ///< k -> n, for the reconstruction loss (empty without Def::decoder)
  Param<S> a, b;        ///< A (k x k) and B (k x m); unused in least-squares mode (A also with BlockDiagonal)
  Param<S> a_radius;    ///< BlockDiagonal: 1 x blocks, raw radii (rho = raw, or max_eigen_magnitude tanh(raw))
  Param<S> a_angle;     ///< BlockDiagonal: 1 x pairs, the angles of the 2 x 2 blocks (radians)
  Param<S> log_q;       ///< 1 x k: Q = diag(exp(log_q)) (empty in full-Q mode)
  Param<S> q_factor;    ///< k x k: Q = L L^T + 1e-6 I, L its lower triangle (full-Q mode only)
  Param<S> log_r;       ///< 1 x m: R = diag(exp(log_r))
  Param<S> goal;        ///< 1 x k (Latent) or 1 x n (State); empty for Origin

 private:
  Var<S> full_q_var(Tape<S>& t);  // Q = L L^T + 1e-6 I (full-Q mode)
  Var<S> r_var(Tape<S>& t);
  Var<S> q_goal(Tape<S>& t, Var<S> q, Var<S> q_entries);  // q_entries: Q's diagonal (1 x k) for a diagonal Q
  KoopmanForward<S> lqr(Tape<S>& t, Var<S> phi_x, Var<S> a, Var<S> b, bool cache);
  bool structured() const { return def_.dynamics == Dynamics::BlockDiagonal; }
  Var<S> a_blocks_var(Var<S> raw_radius, Var<S> angle) const;
  Var<S> a_var(Tape<S>& t);
  template <class F>
  void for_each_param(F&& f);
  template <class F>
  void for_each_cache_input(F&& f) const;

  Def def_;
  std::string name_;
  GuardConfig guard_, cache_guard_;
  RiccatiSolver<S> train_solver_, cache_solver_;
  BlockRiccatiSolver<S> train_block_solver_, cache_block_solver_;
  Index pairs_ = 0;  // 2 x 2 blocks of a BlockDiagonal A
  Matrix<S> ls_a_, ls_b_;  // last least-squares fit
  Matrix<S> cache_k_, cache_kff_, cache_s0_;
  std::vector<Matrix<S>> cache_inputs_;  // copies of what the cached recursion read, in for_each_cache_input order
  bool cache_built_ = false;
  typename nn::Mlp<S>::Workspace act_ws_;
  Tape<S> cache_tape_;
};

}  // namespace koop::koopman
