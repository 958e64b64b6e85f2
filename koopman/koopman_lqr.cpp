#include "koop/koopman/koopman_lqr.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <fmt/format.h>

#include "koop/koopman/block_diagonal.hpp"
#include "koop/koopman/fit_mse.hpp"

namespace koop::koopman {

GoalMode goal_mode_from_name(const std::string& name) {
  if (name == "latent") return GoalMode::Latent;
  if (name == "state") return GoalMode::State;
  if (name == "origin") return GoalMode::Origin;
  throw Error(fmt::format("unknown goal mode '{}' (known: latent, state, origin)", name));
}

Dynamics dynamics_from_name(const std::string& name) {
  if (name == "dense") return Dynamics::Dense;
  if (name == "block-diagonal") return Dynamics::BlockDiagonal;
  throw Error(fmt::format("unknown dynamics '{}' (known: dense, block-diagonal)", name));
}

std::string dynamics_name(Dynamics d) { return d == Dynamics::Dense ? "dense" : "block-diagonal"; }

namespace {

template <class Def>
void validate(const std::string& name, const Def& d) {
  if (d.state_dim <= 0 || d.action_dim <= 0 || d.latent_dim <= 0)
    throw Error(fmt::format("{}: state, action and latent sizes must be positive (got n {}, m {}, k {})", name,
                            d.state_dim, d.action_dim, d.latent_dim));
  if (d.horizon < 1) throw Error(fmt::format("{}: horizon {} must be at least 1", name, d.horizon));
  if (d.least_squares && !(d.least_squares_reg > 0))
    throw Error(fmt::format("{}: least-squares regulariser must be positive", name));
  if (d.dynamics != Dynamics::BlockDiagonal) return;
  // The fit's A is dense, and radii and angles enter A nonlinearly (bounded through tanh), so block-diagonal
  // dynamics have no linear least-squares fit.
  if (d.least_squares)
    throw Error(fmt::format("{}: block-diagonal dynamics cannot be fitted by least squares (the fit gives a dense "
                            "A); use dense dynamics with least_squares, or learn the blocks",
                            name));
  const Index real = d.real_eigenvalues < 0 ? d.latent_dim % 2 : d.real_eigenvalues;
  if (real > d.latent_dim || (d.latent_dim - real) % 2 != 0)
    throw Error(fmt::format("{}: {} real eigenvalues leave {} of the {} latent dimensions, which 2x2 blocks cannot "
                            "fill (it must be even)",
                            name, real, d.latent_dim - real, d.latent_dim));
  if (!(d.max_eigen_magnitude >= 0) || !std::isfinite(d.max_eigen_magnitude))
    throw Error(fmt::format("{}: max_eigen_magnitude {} must be finite and >= 0 (0: unbounded)", name,
                            d.max_eigen_magnitude));
}

/// The full-Q parameterisation adds this to L L^T, so that Q stays definite when L is singular.
constexpr double kFullQEpsilon = 1e-6;

}  // namespace

template <class S>
KoopmanLqr<S>::KoopmanLqr(const std::string& name, const Def& def, Rng& rng)
    : def_(def), name_(name), guard_(def.guard) {
  validate(name, def);
  const Index n = def.state_dim, m = def.action_dim, k = def.latent_dim;
  phi = nn::Mlp<S>(name + ".phi", nn::Mlp<S>::Def::layers(n, def.phi_hidden, k, def.activation), rng);
  if (def.decoder) decoder = nn::Mlp<S>(name + ".decoder", nn::Mlp<S>::Def::layers(k, def.decoder_hidden, n, def.activation), rng);
  const double a_std = def.a_init_std < 0 ? 1.0 / std::sqrt(static_cast<double>(k)) : def.a_init_std;
  const double b_std = def.b_init_std < 0 ? 1.0 / std::sqrt(static_cast<double>(k)) : def.b_init_std;
  if (def.dynamics == Dynamics::Dense) {
    a = Param<S>(name + ".A", rng.normal_matrix<S>(k, k, a_std));
  } else {
    // Eigenvalues uniform in the disc of radius a_std sqrt(k), the circular law's radius of the dense draw.
    const Index real = def.real_eigenvalues < 0 ? k % 2 : def.real_eigenvalues;
    pairs_ = (k - real) / 2;
    const double bound = def.max_eigen_magnitude;
    const double disc = bound > 0 ? std::min(a_std * std::sqrt(static_cast<double>(k)), bound)
                                  : a_std * std::sqrt(static_cast<double>(k));
    Matrix<S> raw(1, pairs_ + real), angle(1, pairs_);
    for (Index j = 0; j < pairs_ + real; ++j) {
      double rho = disc * std::sqrt(rng.uniform());
      if (j >= pairs_ && rng.uniform() < 0.5) rho = -rho;  // a real eigenvalue of either sign
      raw(0, j) = static_cast<S>(bound > 0 ? std::atanh(rho / bound) : rho);
    }
    for (Index j = 0; j < pairs_; ++j) angle(0, j) = static_cast<S>(std::numbers::pi * rng.uniform());
    a_radius = Param<S>(name + ".A_radius", raw);
    a_angle = Param<S>(name + ".A_angle", angle);
  }
  b = Param<S>(name + ".B", rng.normal_matrix<S>(k, m, b_std));
  if (def.full_q)
    q_factor = Param<S>(name + ".q_factor", Matrix<S>::Identity(k, k) * static_cast<S>(std::exp(def.log_q_init / 2)));
  else
    log_q = Param<S>(name + ".log_q", Matrix<S>::Constant(1, k, static_cast<S>(def.log_q_init)));
  log_r = Param<S>(name + ".log_r", Matrix<S>::Constant(1, m, static_cast<S>(def.log_r_init)));
  log_r.requires_grad = def.learn_r;
  if (def.goal == GoalMode::Latent) goal = Param<S>(name + ".goal", Matrix<S>::Zero(1, k));
  if (def.goal == GoalMode::State) goal = Param<S>(name + ".goal", Matrix<S>::Zero(1, n));
  if (def.least_squares) {
    ls_a_ = a.value;
    ls_b_ = b.value;
  }
}

template <class S>
template <class F>
void KoopmanLqr<S>::for_each_param(F&& f) {
  auto mlp = [&](nn::Mlp<S>& net, bool network) {
    for (nn::Linear<S>& l : net.layers) {
      f(l.weight, network);
      if (l.bias.value.size()) f(l.bias, network);
    }
  };
  mlp(phi, true);
  mlp(decoder, true);
  if (structured()) {
    f(a_radius, false);
    if (pairs_ > 0) f(a_angle, false);
    f(b, false);
  } else if (!def_.least_squares) {
    f(a, false);
    f(b, false);
  }
  f(def_.full_q ? q_factor : log_q, false);
  f(log_r, false);
  if (goal.value.size()) f(goal, false);
}

template <class S>
nn::ParamList<S> KoopmanLqr<S>::network_params() {
  nn::ParamList<S> out;
  for_each_param([&](Param<S>& p, bool network) {
    if (network) out.push_back(&p);
  });
  return out;
}

template <class S>
nn::ParamList<S> KoopmanLqr<S>::koopman_params() {
  nn::ParamList<S> out;
  for_each_param([&](Param<S>& p, bool network) {
    if (!network) out.push_back(&p);
  });
  return out;
}

template <class S>
nn::ParamList<S> KoopmanLqr<S>::params() {
  nn::ParamList<S> out;
  for_each_param([&](Param<S>& p, bool) { out.push_back(&p); });
  return out;
}

// ----- the differentiable forward -----

template <class S>
Var<S> KoopmanLqr<S>::encode(Tape<S>& t, Var<S> x) {
  if (x.cols() != def_.state_dim)
    throw Error(fmt::format("{}: states have {} columns, the policy takes {}", name_, x.cols(), def_.state_dim));
  return phi(t, x);
}

template <class S>
Var<S> KoopmanLqr<S>::decode(Tape<S>& t, Var<S> z) {
  if (decoder.layers.empty()) throw Error(fmt::format("{}: built without a decoder", name_));
  return decoder(t, z);
}

template <class S>
Var<S> KoopmanLqr<S>::full_q_var(Tape<S>& t) {
  const Index k = def_.latent_dim;
  const Matrix<S> lower_mask = Matrix<S>::Ones(k, k).template triangularView<Eigen::Lower>();
  Var<S> lower = t.param(q_factor) * t.constant(lower_mask);
  return matmul(lower, transpose(lower)) + t.constant(Matrix<S>::Identity(k, k) * static_cast<S>(kFullQEpsilon));
}

template <class S>
Var<S> KoopmanLqr<S>::r_var(Tape<S>& t) {
  return diag(exp(t.param(log_r)));
}

template <class S>
Var<S> KoopmanLqr<S>::q_goal(Tape<S>& t, Var<S> q, Var<S> q_entries) {
  Var<S> g;  // 1 x k
  switch (def_.goal) {
    case GoalMode::Latent: g = t.param(goal); break;
    case GoalMode::State: g = phi(t, t.param(goal)); break;
    case GoalMode::Origin: return t.filled(def_.latent_dim, 1, S(0));
  }
  // Q = diag(q_entries): Q g is q_entries * g, the product's values (its other terms are exact zeros) without a
  // k x k product node, whose backward forms a k x k outer product.
  return q_entries.valid() ? transpose(q_entries * g) : matmul(q, transpose(g));
}

template <class S>
Var<S> KoopmanLqr<S>::a_blocks_var(Var<S> raw_radius, Var<S> angle) const {
  const double bound = def_.max_eigen_magnitude;
  Var<S> radius = bound > 0 ? static_cast<S>(bound) * tanh(raw_radius) : raw_radius;
  return rotation_blocks(radius, angle);
}

template <class S>
Var<S> KoopmanLqr<S>::a_var(Tape<S>& t) {
  if (!structured()) return t.param(a);
  return block_diagonal(a_blocks_var(t.param(a_radius), t.param(a_angle)), pairs_);
}

/// `av` is A (dense dynamics) or its compact blocks (BlockDiagonal); `cache` picks the solvers of refresh().
template <class S>
KoopmanForward<S> KoopmanLqr<S>::lqr(Tape<S>& t, Var<S> phi_x, Var<S> av, Var<S> bv, bool cache) {
  const Var<S> q_entries = def_.full_q ? Var<S>{} : exp(t.param(log_q));  // 1 x k, Q = diag(q_entries)
  const Var<S> q = def_.full_q ? full_q_var(t) : diag(q_entries);
  KoopmanForward<S> f;
  f.phi = phi_x;
  f.b = bv;
  if (structured()) {
    f.a_blocks = av;
    f.a = block_diagonal(av, pairs_);
    BlockRiccatiSolver<S>& solver = cache ? cache_block_solver_ : train_block_solver_;
    solver.guard() = guard_;
    f.lqr = solver(av, pairs_, bv, q, r_var(t), q_goal(t, q, q_entries), def_.horizon);
  } else {
    f.a = av;
    RiccatiSolver<S>& solver = cache ? cache_solver_ : train_solver_;
    solver.guard() = guard_;  // one guard for the training tape and the cached act() path
    f.lqr = solver(av, bv, q, r_var(t), q_goal(t, q, q_entries), def_.horizon);
  }
  f.u = lqr_control(phi_x, f.lqr);
  return f;
}

template <class S>
KoopmanForward<S> KoopmanLqr<S>::forward(Tape<S>& t, Var<S> x, const Transitions<S>* fit_batch) {
  // With transitions from x, phi(x) and phi(x') in one pass over both stacked: half the network nodes.
  const bool stacked = fit_batch && fit_batch->x.is(x) && fit_batch->x_next.valid() &&
                       fit_batch->x_next.cols() == x.cols() && fit_batch->x_next.rows() == x.rows();
  Var<S> phi_x, phi_next;
  if (stacked) {
    Var<S> both = encode(t, concat({x, fit_batch->x_next}, Dim::Rows));
    phi_x = slice(both, 0, 0, x.rows(), def_.latent_dim);
    phi_next = slice(both, x.rows(), 0, x.rows(), def_.latent_dim);
  } else {
    phi_x = encode(t, x);
  }
  KoopmanForward<S> f;
  if (structured()) {
    f = lqr(t, phi_x, a_blocks_var(t.param(a_radius), t.param(a_angle)), t.param(b), false);
  } else if (!def_.least_squares) {
    f = lqr(t, phi_x, t.param(a), t.param(b), false);
  } else if (fit_batch) {
    auto [av, bv] = least_squares_ab(t, *fit_batch);
    f = lqr(t, phi_x, av, bv, false);
  } else {
    f = lqr(t, phi_x, t.constant(ls_a_), t.constant(ls_b_), false);
  }
  f.x = x;
  if (stacked) {
    f.x_next = fit_batch->x_next;
    f.phi_next = phi_next;
  }
  return f;
}

template <class S>
Var<S> KoopmanLqr<S>::cost_to_go(const KoopmanForward<S>& f) {
  Var<S> quadratic = sum(matmul(f.phi, f.lqr.S0()) * f.phi, Dim::Cols);
  return quadratic - S(2) * matmul(f.phi, f.lqr.s0());
}

// ----- losses -----

namespace {
template <class S>
void check_batch(const std::string& name, const Transitions<S>& b, Index n, Index m) {
  if (b.x.cols() != n || b.x_next.cols() != n || b.u.cols() != m || b.x.rows() != b.u.rows() ||
      b.x.rows() != b.x_next.rows())
    throw Error(fmt::format("{}: transitions x {}x{}, u {}x{}, x' {}x{} do not match n {} and m {}", name, b.x.rows(),
                            b.x.cols(), b.u.rows(), b.u.cols(), b.x_next.rows(), b.x_next.cols(), n, m));
}

}  // namespace

template <class S>
Var<S> KoopmanLqr<S>::fit_loss(Tape<S>& t, const Transitions<S>& batch, const KoopmanForward<S>* f, Var<S> mask) {
  check_batch(name_, batch, def_.state_dim, def_.action_dim);
  Var<S> av, bv;
  if (f) {
    av = f->a;
    bv = f->b;
  } else if (def_.least_squares) {
    av = t.constant(ls_a_);
    bv = t.constant(ls_b_);
  } else {
    av = a_var(t);
    bv = t.param(b);
  }
  Var<S> z = f && f->x.is(batch.x) ? f->phi : encode(t, batch.x);
  if (mask.valid() && (mask.rows() != batch.x.rows() || mask.cols() != 1))
    throw Error(fmt::format("{}: the fit mask is {}x{}, the batch has {} rows", name_, mask.rows(), mask.cols(),
                            batch.x.rows()));
  Var<S> z_next = f && f->phi_next.valid() && f->x_next.is(batch.x_next) ? f->phi_next : encode(t, batch.x_next);
  return linear_fit_mse(z, z_next, batch.u, av, bv, mask);
}

template <class S>
Var<S> KoopmanLqr<S>::recons_loss(Tape<S>& t, Var<S> x, const KoopmanForward<S>* f) {
  Var<S> z = f && f->x.is(x) ? f->phi : encode(t, x);
  return mse(decode(t, z), x);
}

template <class S>
Var<S> KoopmanLqr<S>::matrix_norm_loss(Tape<S>& t) {
  const S eps = static_cast<S>(1e-12);
  // The compact blocks hold every nonzero of A once (and zeros), so their norm is |A|_F.
  Var<S> av = structured() ? a_blocks_var(t.param(a_radius), t.param(a_angle)) : t.param(a);
  return sqrt(sum(square(av)) + eps) + sqrt(sum(square(t.param(b))) + eps);
}

template <class S>
Var<S> KoopmanLqr<S>::multi_step_fit_loss(Tape<S>& t, const std::vector<Var<S>>& xs, const std::vector<Var<S>>& us) {
  if (xs.size() < 2 || us.size() + 1 != xs.size())
    throw Error(fmt::format("{}: multi-step fit needs H+1 states and H actions (got {} and {})", name_, xs.size(),
                            us.size()));
  Var<S> av = def_.least_squares ? t.constant(ls_a_) : a_var(t);
  Var<S> bv = def_.least_squares ? t.constant(ls_b_) : t.param(b);
  Var<S> at = transpose(av), bt = transpose(bv);
  Var<S> z = encode(t, xs[0]);
  Var<S> total;
  for (std::size_t h = 0; h < us.size(); ++h) {
    if (us[h].cols() != def_.action_dim || us[h].rows() != xs[0].rows())
      throw Error(fmt::format("{}: action batch {} is {}x{}", name_, h, us[h].rows(), us[h].cols()));
    z = matmul(z, at) + matmul(us[h], bt);
    Var<S> term = mse(encode(t, xs[h + 1]), z);
    total = h == 0 ? term : total + term;
  }
  return total / static_cast<S>(us.size());
}

template <class S>
std::pair<Var<S>, Var<S>> KoopmanLqr<S>::least_squares_ab(Tape<S>& t, const Transitions<S>& batch) {
  check_batch(name_, batch, def_.state_dim, def_.action_dim);
  const Index k = def_.latent_dim, m = def_.action_dim;
  const S inv_n = S(1) / static_cast<S>(batch.x.rows());
  Var<S> zu = concat({encode(t, batch.x), batch.u}, Dim::Cols);
  Var<S> zut = transpose(zu);
  Var<S> gram = matmul(zut, zu) * inv_n +
                t.constant(Matrix<S>::Identity(k + m, k + m) * static_cast<S>(def_.least_squares_reg));
  Var<S> w = solve_spd(gram, matmul(zut, encode(t, batch.x_next)) * inv_n);  // [A^T; B^T]
  Var<S> av = transpose(slice(w, 0, 0, k, k)), bv = transpose(slice(w, k, 0, m, k));
  ls_a_ = av.value();
  ls_b_ = bv.value();
  return {av, bv};
}

// ----- the LQR matrices -----

namespace {

/// Throws koop::Error unless m is rows x cols and finite; `what` names the setter.
template <class S>
void check_matrix(const std::string& what, const Eigen::Ref<const Matrix<S>>& m, Index rows, Index cols) {
  if (m.rows() != rows || m.cols() != cols)
    throw Error(fmt::format("{}: the matrix is {}x{}, it must be {}x{}", what, m.rows(), m.cols(), rows, cols));
  if (!m.allFinite()) throw Error(fmt::format("{}: the matrix has a NaN or Inf", what));
}

/// The entries of a vector argument (k x 1 or 1 x k) as a 1 x size row, after checking its size and that every
/// entry is finite and above `floor`.
template <class S>
Matrix<S> checked_row(const std::string& what, const Eigen::Ref<const Matrix<S>>& v, Index size, double floor) {
  if ((v.rows() != 1 && v.cols() != 1) || v.size() != size)
    throw Error(fmt::format("{}: the argument is {}x{}, it must be a vector of {} entries", what, v.rows(), v.cols(),
                            size));
  Matrix<S> row = v.reshaped(1, size);
  for (Index j = 0; j < size; ++j)
    if (!std::isfinite(static_cast<double>(row(0, j))) || !(static_cast<double>(row(0, j)) > floor))
      throw Error(fmt::format("{}: entry {} is {}; every entry must be finite and above {}", what, j, row(0, j),
                              floor));
  return row;
}

}  // namespace

template <class S>
Matrix<S> KoopmanLqr<S>::a_matrix() const {
  if (structured()) return block_diagonal_matrix(a_blocks_matrix(), pairs_);
  return def_.least_squares ? ls_a_ : a.value;
}

template <class S>
Matrix<S> KoopmanLqr<S>::a_blocks_matrix() const {
  if (!structured()) throw Error(name_ + ".a_blocks_matrix: the dynamics are dense");
  Tape<S> t;
  NoGrad<S> no_grad(t);
  return a_blocks_var(t.constant(a_radius.value), t.constant(a_angle.value)).value();
}

template <class S>
Matrix<S> KoopmanLqr<S>::b_matrix() const {
  return def_.least_squares ? ls_b_ : b.value;
}

template <class S>
Matrix<S> KoopmanLqr<S>::q_matrix() const {
  const Index k = def_.latent_dim;
  if (!def_.full_q) return Matrix<S>(log_q.value.row(0).array().exp().matrix().asDiagonal());
  const Matrix<S> lower = q_factor.value.template triangularView<Eigen::Lower>();
  return lower * lower.transpose() + Matrix<S>::Identity(k, k) * static_cast<S>(kFullQEpsilon);
}

template <class S>
Matrix<S> KoopmanLqr<S>::r_matrix() const {
  return Matrix<S>(log_r.value.row(0).array().exp().matrix().asDiagonal());
}

template <class S>
void KoopmanLqr<S>::set_a(const Eigen::Ref<const Matrix<S>>& a_new) {
  const std::string what = name_ + ".set_a";
  if (def_.least_squares) throw Error(what + ": in least-squares mode A is fitted to each batch, not set");
  if (structured())
    throw Error(what + ": A is block-diagonal, made from eigenvalue radii and angles; set them with set_a_eigenvalues");
  check_matrix<S>(what, a_new, def_.latent_dim, def_.latent_dim);
  a.value = a_new;
  a.touch();
}

template <class S>
void KoopmanLqr<S>::set_a_eigenvalues(const Eigen::Ref<const Matrix<S>>& radius,
                                      const Eigen::Ref<const Matrix<S>>& angle) {
  const std::string what = name_ + ".set_a_eigenvalues";
  if (!structured()) throw Error(what + ": the dynamics are dense; set A with set_a");
  const double bound = def_.max_eigen_magnitude;
  const Matrix<S> rho = checked_row<S>(what, radius, a_radius.value.cols(), -std::numeric_limits<double>::infinity());
  const Matrix<S> th = pairs_ > 0 ? checked_row<S>(what, angle, pairs_, -std::numeric_limits<double>::infinity())
                                  : Matrix<S>(1, 0);
  if (pairs_ == 0 && angle.size() != 0) throw Error(what + ": A has no 2x2 blocks, so no angles");
  Matrix<S> raw = rho;
  if (bound > 0)
    for (Index j = 0; j < rho.cols(); ++j) {
      const double r = static_cast<double>(rho(0, j));
      if (!(std::abs(r) < bound))
        throw Error(fmt::format("{}: radius {} is {}; with max_eigen_magnitude {} every |radius| must be below it",
                                what, j, r, bound));
      raw(0, j) = static_cast<S>(std::atanh(r / bound));
    }
  a_radius.value = raw;
  a_radius.touch();
  a_angle.value = th;
  a_angle.touch();
}

template <class S>
void KoopmanLqr<S>::set_b(const Eigen::Ref<const Matrix<S>>& b_new) {
  const std::string what = name_ + ".set_b";
  if (def_.least_squares) throw Error(what + ": in least-squares mode B is fitted to each batch, not set");
  check_matrix<S>(what, b_new, def_.latent_dim, def_.action_dim);
  b.value = b_new;
  b.touch();
}

template <class S>
void KoopmanLqr<S>::set_q_diagonal(const Eigen::Ref<const Matrix<S>>& d) {
  const std::string what = name_ + ".set_q_diagonal";
  const Index k = def_.latent_dim;
  if (!def_.full_q) {
    log_q.value = checked_row<S>(what, d, k, 0.0).array().log().matrix();
    log_q.touch();
    return;
  }
  const Matrix<S> row = checked_row<S>(what, d, k, kFullQEpsilon);
  q_factor.value = (row.array() - static_cast<S>(kFullQEpsilon)).sqrt().matrix().asDiagonal();
  q_factor.touch();
}

template <class S>
void KoopmanLqr<S>::set_q(const Eigen::Ref<const Matrix<S>>& q_new) {
  const std::string what = name_ + ".set_q";
  const Index k = def_.latent_dim;
  check_matrix<S>(what, q_new, k, k);
  if (!def_.full_q) {
    if (!Matrix<S>(q_new).isDiagonal(S(0)))
      throw Error(what + ": Q must be diagonal (Q = diag(exp(log_q))); build the policy with full_q for a full Q");
    set_q_diagonal(Matrix<S>(q_new.diagonal()));
    return;
  }
  if (!(q_new - q_new.transpose()).isZero(S(0))) throw Error(what + ": Q must be symmetric");
  const Matrix<double> shifted =
      q_new.template cast<double>() - kFullQEpsilon * Matrix<double>::Identity(k, k);
  Eigen::LLT<Matrix<double>> llt(shifted);
  if (llt.info() != Eigen::Success)
    throw Error(fmt::format("{}: Q - {:g} I must be positive definite (Q = L L^T + {:g} I)", what, kFullQEpsilon,
                            kFullQEpsilon));
  q_factor.value = Matrix<double>(llt.matrixL()).template cast<S>();
  q_factor.touch();
}

template <class S>
void KoopmanLqr<S>::set_r_diagonal(const Eigen::Ref<const Matrix<S>>& d) {
  log_r.value = checked_row<S>(name_ + ".set_r_diagonal", d, def_.action_dim, 0.0).array().log().matrix();
  log_r.touch();
}

template <class S>
void KoopmanLqr<S>::set_goal(const Eigen::Ref<const Matrix<S>>& g) {
  const std::string what = name_ + ".set_goal";
  if (def_.goal == GoalMode::Origin) throw Error(what + ": the goal mode is 'origin', which has no goal to set");
  const Index size = def_.goal == GoalMode::Latent ? def_.latent_dim : def_.state_dim;
  goal.value = checked_row<S>(what, g, size, -std::numeric_limits<double>::infinity());
  goal.touch();
}

// ----- the real-time path -----

template <class S>
template <class F>
void KoopmanLqr<S>::for_each_cache_input(F&& f) const {
  if (structured()) {
    f(a_radius.value);
    f(a_angle.value);
  } else {
    f(def_.least_squares ? ls_a_ : a.value);
  }
  f(def_.least_squares ? ls_b_ : b.value);
  f(def_.full_q ? q_factor.value : log_q.value);
  f(log_r.value);
  f(goal.value);
  if (def_.goal == GoalMode::State)  // phi(goal) enters the recursion
    for (const nn::Linear<S>& l : phi.layers) {
      f(l.weight.value);
      f(l.bias.value);
    }
}

namespace {
/// Same shape and the same bits (so a NaN equals itself and a cache built from it is not rebuilt on every call).
template <class S>
bool same_bits(const Matrix<S>& x, const Matrix<S>& y) {
  return x.rows() == y.rows() && x.cols() == y.cols() &&
         (x.size() == 0 || std::memcmp(x.data(), y.data(), sizeof(S) * static_cast<std::size_t>(x.size())) == 0);
}
}  // namespace

template <class S>
bool KoopmanLqr<S>::cache_fresh() const {
  if (!cache_built_ || !(cache_guard_ == guard_)) return false;
  std::size_t i = 0;
  bool fresh = true;
  for_each_cache_input([&](const Matrix<S>& m) {
    fresh = fresh && i < cache_inputs_.size() && same_bits(cache_inputs_[i], m);
    ++i;
  });
  return fresh && i == cache_inputs_.size();
}

template <class S>
void KoopmanLqr<S>::refresh() {
  cache_tape_.reset();
  NoGrad<S> no_grad(cache_tape_);
  Var<S> av = structured() ? a_blocks_var(cache_tape_.constant(a_radius.value), cache_tape_.constant(a_angle.value))
                           : cache_tape_.constant(def_.least_squares ? ls_a_ : a.value);
  Var<S> bv = cache_tape_.constant(def_.least_squares ? ls_b_ : b.value);
  Var<S> phi_dummy = cache_tape_.filled(1, def_.latent_dim, S(0));
  KoopmanForward<S> f = lqr(cache_tape_, phi_dummy, av, bv, true);
  cache_k_ = f.lqr.K0().value();
  cache_kff_ = f.lqr.k0().value();
  cache_s0_ = f.lqr.S0().value();
  std::size_t i = 0;
  for_each_cache_input([&](const Matrix<S>& m) {
    if (i < cache_inputs_.size())
      cache_inputs_[i] = m;  // reuses the storage when the shape is unchanged
    else
      cache_inputs_.push_back(m);
    ++i;
  });
  cache_inputs_.resize(i);
  cache_guard_ = guard_;
  cache_built_ = true;
}

template <class S>
typename KoopmanLqr<S>::Diagnostics KoopmanLqr<S>::diagnostics() {
  if (!cache_fresh()) refresh();
  Diagnostics d;
  if (structured()) {  // each 2x2 block rho R(th) has eigenvalues of magnitude |rho|, a 1x1 block is rho
    const Matrix<double> raw = a_radius.value.template cast<double>();
    const double bound = def_.max_eigen_magnitude;
    d.spectral_radius_a = raw.allFinite() ? (bound > 0 ? (bound * raw.array().tanh()).abs().maxCoeff()
                                                       : raw.cwiseAbs().maxCoeff())
                                          : std::numeric_limits<double>::quiet_NaN();
  } else {
    const Matrix<double> av = (def_.least_squares ? ls_a_ : a.value).template cast<double>();
    d.spectral_radius_a = av.allFinite()
                              ? Eigen::EigenSolver<Matrix<double>>(av, false).eigenvalues().cwiseAbs().maxCoeff()
                              : std::numeric_limits<double>::quiet_NaN();
  }
  d.s0_norm = static_cast<double>(cache_s0_.norm());
  d.k0_norm = static_cast<double>(cache_k_.norm());
  return d;
}

template <class S>
void KoopmanLqr<S>::act(std::span<const S> x, std::span<S> u) {
  const Index n = def_.state_dim, m = def_.action_dim;
  if (static_cast<Index>(x.size()) != n || static_cast<Index>(u.size()) != m)
    throw Error(fmt::format("{}: act takes a state of size {} and an action of size {} (got {} and {})", name_, n, m,
                            x.size(), u.size()));
  Eigen::Map<const Matrix<S>> xs(x.data(), 1, n);
  if (!xs.allFinite()) throw Error(fmt::format("{}: act got a non-finite state", name_));
  if (!cache_fresh()) refresh();
  const Matrix<S>& z = phi.infer(xs, act_ws_);  // one row: each layer through Linear::infer_one
  Eigen::Map<Matrix<S>> out(u.data(), 1, m);
  out = cache_kff_.transpose();
  out.noalias() -= z * cache_k_.transpose();
}

template <class S>
void KoopmanLqr<S>::act_batch(const Eigen::Ref<const Matrix<S>>& x, Eigen::Ref<Matrix<S>> u) {
  if (x.cols() != def_.state_dim || u.cols() != def_.action_dim || u.rows() != x.rows())
    throw Error(fmt::format("{}: act_batch takes N x {} states and N x {} actions (got {}x{} and {}x{})", name_,
                            def_.state_dim, def_.action_dim, x.rows(), x.cols(), u.rows(), u.cols()));
  if (!x.allFinite()) throw Error(fmt::format("{}: act_batch got a non-finite state", name_));
  if (!cache_fresh()) refresh();
  const Matrix<S>& z = phi.infer(x, act_ws_);
  u.rowwise() = cache_kff_.col(0).transpose();
  u.noalias() -= z * cache_k_.transpose();
}

template class KoopmanLqr<float>;
template class KoopmanLqr<double>;

}  // namespace koop::koopman
