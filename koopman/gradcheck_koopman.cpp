#include "koop/koopman/gradcheck_koopman.hpp"

#include <functional>
#include <memory>

#include <fmt/format.h>

#include "koop/koopman/block_diagonal.hpp"
#include "koop/koopman/fit_mse.hpp"
#include "koop/koopman/koopman_lqr.hpp"
#include "koop/koopman/residual.hpp"
#include "koop/koopman/riccati_blocks.hpp"

namespace koop::koopman {

namespace {

using K = KoopmanLqr<double>;
using Md = Matrix<double>;

/// Small sizes so that every element of every parameter is checked quickly.
K::Def small_def() {
  K::Def d;
  d.state_dim = 3;
  d.action_dim = 2;
  d.latent_dim = 4;
  d.horizon = 5;
  d.phi_hidden = {8};
  d.decoder_hidden = {8};
  return d;
}

/// What a case differentiates: the module, a batch of transitions (x, u, x') and the tape.
using Output = std::function<Var<double>(K&, Tape<double>&, const Transitions<double>&)>;

GradcheckCase koopman_case(const std::string& name, K::Def def, Output output,
                           std::function<void(K&)> setup = nullptr) {
  return {name, "koopman", [name, def, output, setup](const GradcheckOptions& o) {
            Rng rng(o.seed);
            K policy("k", def, rng);
            if (setup) setup(policy);
            Param<double> x("x", rng.normal_matrix<double>(5, def.state_dim));
            Param<double> u("u", rng.normal_matrix<double>(5, def.action_dim));
            Param<double> xn("x_next", rng.normal_matrix<double>(5, def.state_dim));
            nn::ParamList<double> params = policy.params();
            params.insert(params.end(), {&x, &u, &xn});
            GradcheckResult r = gradcheck(
                params,
                [&](Tape<double>& t) {
                  Transitions<double> batch{t.param(x), t.param(u), t.param(xn)};
                  return output(policy, t, batch);
                },
                o);
            r.name = name;
            r.shapes = fmt::format("n{} m{} k{} T{}", def.state_dim, def.action_dim, def.latent_dim, def.horizon);
            return r;
          }};
}

Var<double> policy_output(K& p, Tape<double>& t, const Transitions<double>& b) { return p.forward(t, b.x).u; }

/// The block Riccati node alone: compact blocks (2 pairs and one 1x1 block), B, Q, R, Qg as inputs, every output
/// term in the result.
GradcheckCase block_riccati_case(const std::string& name, int horizon, bool guarded) {
  std::vector<InputSpec> in = {normal_input(2, 5), normal_input(5, 2), symmetric_input({2.0, 1.5, 1.0, 0.8, 0.5}),
                               symmetric_input({1.2, 0.7}), normal_input(5, 1)};
  // The backward pass runs after the case's function returns, so the solver lives with the case.
  auto solver = std::make_shared<BlockRiccatiSolver<double>>();
  if (guarded) solver->guard().max_condition = 1e3;
  return op_case(
      name, std::move(in),
      [horizon, guarded, solver](Tape<double>& t, const std::vector<Var<double>>& x) {
        Var<double> blocks = x[0] * t.constant(Matrix<double>{{1, 1, 1, 1, 1}, {1, 1, 1, 1, 0}});
        // Guarded: B with a zero column and a tiny R make M = B^T S B + R nearly singular.
        Var<double> b = guarded ? x[1] * t.constant(Matrix<double>{{1, 0}, {1, 0}, {1, 0}, {1, 0}, {1, 0}}) : x[1];
        Var<double> r_mat = guarded ? 1e-9 * x[3] : x[3];
        const auto before = t.guard_stats().regularized;
        RiccatiTerms<double> r = (*solver)(0.5 * blocks, 2, b, x[2], r_mat, x[4], horizon);
        if (guarded && t.guard_stats().regularized == before) throw Error("the block Riccati guard did not engage");
        return concat({concat({r.K0(), r.k0()}, Dim::Cols), concat({r.S0(), r.s0()}, Dim::Cols)}, Dim::Rows);
      },
      "koopman");
}

}  // namespace

void register_koopman_cases(GradcheckRegistry& r) {
  for (int horizon : {1, 2, 5, 20}) {
    K::Def d = small_def();
    d.horizon = horizon;
    r.add(koopman_case(fmt::format("koopman.policy[T={}]", horizon), d, policy_output));
    r.add(koopman_case(fmt::format("koopman.cost_to_go[T={}]", horizon), d,
                       [](K& p, Tape<double>& t, const Transitions<double>& b) { return p.cost_to_go(p.forward(t, b.x)); }));
  }
  const K::Def d = small_def();
  r.add(koopman_case("koopman.fit_loss", d, [](K& p, Tape<double>& t, const Transitions<double>& b) {
    return p.fit_loss(t, b);
  }));
  r.add(koopman_case("koopman.recons_loss", d, [](K& p, Tape<double>& t, const Transitions<double>& b) {
    return p.recons_loss(t, b.x);
  }));
  r.add(koopman_case("koopman.matrix_norm_loss", d, [](K& p, Tape<double>& t, const Transitions<double>&) {
    return p.matrix_norm_loss(t);
  }));
  r.add(koopman_case("koopman.multi_step_fit_loss", d, [](K& p, Tape<double>& t, const Transitions<double>& b) {
    return p.multi_step_fit_loss(t, {b.x, b.x_next, b.x}, {b.u, -0.5 * b.u});
  }));
  r.add(koopman_case("koopman.total_loss", d, [](K& p, Tape<double>& t, const Transitions<double>& b) {
    KoopmanForward<double> f = p.forward(t, b.x);
    return (mean(square(f.u)) + p.fit_loss(t, b, &f)) + (p.recons_loss(t, b.x, &f) + p.matrix_norm_loss(t));
  }));

  K::Def state_goal = d, origin = d, full_q = d, learn_r = d, ls = d;
  state_goal.goal = GoalMode::State;
  origin.goal = GoalMode::Origin;
  full_q.full_q = true;
  learn_r.learn_r = true;
  ls.least_squares = true;
  auto nonzero_goal = [](K& p) { p.goal.value.setConstant(0.3); };
  r.add(koopman_case("koopman.policy[state goal]", state_goal, policy_output, nonzero_goal));
  r.add(koopman_case("koopman.policy[latent goal]", d, policy_output, nonzero_goal));
  r.add(koopman_case("koopman.policy[origin goal]", origin, policy_output));
  r.add(koopman_case("koopman.policy[full Q]", full_q, policy_output, [](K& p) {
    p.q_factor.value(2, 0) = 0.4;
    p.q_factor.value(3, 1) = -0.3;
  }));
  r.add(koopman_case("koopman.policy[learned R]", learn_r, policy_output));
  r.add(koopman_case("koopman.policy[least squares]", ls, [](K& p, Tape<double>& t, const Transitions<double>& b) {
    return p.forward(t, b.x, &b).u;
  }));
  // Block-diagonal dynamics: the node, the ops that build A, and the policy and losses through them.
  for (int horizon : {1, 5, 20})
    r.add(block_riccati_case(fmt::format("koopman.block_riccati[T={}]", horizon), horizon, false));
  r.add(block_riccati_case("koopman.block_riccati[guarded solve]", 5, true));
  r.add(op_case("koopman.rotation_blocks", {normal_input(1, 4), uniform_input(1, 2, -3, 3)},
                [](Tape<double>&, const std::vector<Var<double>>& x) { return rotation_blocks(x[0], x[1]); },
                "koopman"));
  // The fit loss node alone: a narrow latent (coefficient-based products), a wide one (Eigen's), and a mask.
  auto fit_mse = [](Tape<double>&, const std::vector<Var<double>>& x) {
    return linear_fit_mse(x[0], x[1], x[2], x[3], x[4]);
  };
  r.add(op_case("koopman.linear_fit_mse[k=4]",
                {normal_input(6, 4), normal_input(6, 4), normal_input(6, 2), normal_input(4, 4), normal_input(4, 2)},
                fit_mse, "koopman"));
  r.add(op_case("koopman.linear_fit_mse[k=18]",
                {normal_input(5, 18), normal_input(5, 18), normal_input(5, 17), normal_input(18, 18),
                 normal_input(18, 17)},
                fit_mse, "koopman"));
  r.add(op_case("koopman.linear_fit_mse[mask]",
                {normal_input(5, 3), normal_input(5, 3), normal_input(5, 1), normal_input(3, 3), normal_input(3, 1)},
                [](Tape<double>& t, const std::vector<Var<double>>& x) {
                  return linear_fit_mse(x[0], x[1], x[2], x[3], x[4], t.constant(Md{{1}, {0}, {1}, {0.5}, {1}}));
                },
                "koopman"));
  r.add(op_case("koopman.block_diagonal", {normal_input(2, 5)},
                [](Tape<double>&, const std::vector<Var<double>>& x) { return block_diagonal(x[0], 2); }, "koopman"));
  K::Def blocks = d, bounded = d;
  blocks.dynamics = bounded.dynamics = Dynamics::BlockDiagonal;
  bounded.max_eigen_magnitude = 0.95;
  bounded.latent_dim = 5;  // two 2x2 blocks and a real eigenvalue
  r.add(koopman_case("koopman.policy[block diagonal]", blocks, policy_output, nonzero_goal));
  r.add(koopman_case("koopman.policy[block diagonal, bounded]", bounded, policy_output, nonzero_goal));
  r.add(koopman_case("koopman.total_loss[block diagonal]", bounded, [](K& p, Tape<double>& t,
                                                                     const Transitions<double>& b) {
    KoopmanForward<double> f = p.forward(t, b.x);
    return (mean(square(f.u)) + p.fit_loss(t, b, &f)) + (mean(p.cost_to_go(f)) + p.matrix_norm_loss(t));
  }));
  r.add(koopman_case("koopman.multi_step_fit_loss[block diagonal]", blocks,
                     [](K& p, Tape<double>& t, const Transitions<double>& b) {
                       return p.multi_step_fit_loss(t, {b.x, b.x_next, b.x}, {b.u, -0.5 * b.u});
                     }));
  r.add({"koopman.residual_policy", "koopman", [](const GradcheckOptions& o) {
           Rng rng(o.seed);
           KoopmanResidual<double>::Def rd;
           rd.koopman = small_def();
           rd.hidden = {6};
           rd.output_gain = 1.0;
           KoopmanResidual<double> policy("res", rd, rng);
           Param<double> x("x", rng.normal_matrix<double>(4, 3));
           nn::ParamList<double> params = policy.params();
           params.push_back(&x);
           GradcheckResult res = gradcheck(params, [&](Tape<double>& t) { return policy.policy(t, t.param(x)); }, o);
           res.shapes = "n3 m2 k4 T5 +mlp[6]";
           return res;
         }});
  // The guarded branch: B with a zero column and a tiny R make M = B^T S B + R nearly singular.
  r.add(koopman_case(
      "koopman.policy[guarded solve]", d,
      [](K& p, Tape<double>& t, const Transitions<double>& b) {
        const auto before = t.guard_stats().regularized;
        Var<double> u = p.forward(t, b.x).u;
        if (t.guard_stats().regularized == before) throw Error("the Riccati guard did not engage");
        return u;
      },
      [](K& p) {
        p.b.value.col(1).setZero();
        p.log_r.value.setConstant(-20);
        p.guard().max_condition = 1e3;
      }));
  r.add(koopman_case(
      "koopman.policy[block diagonal, guarded solve]", blocks,
      [](K& p, Tape<double>& t, const Transitions<double>& b) {
        const auto before = t.guard_stats().regularized;
        Var<double> u = p.forward(t, b.x).u;
        if (t.guard_stats().regularized == before) throw Error("the block Riccati guard did not engage");
        return u;
      },
      [](K& p) {
        p.b.value.col(1).setZero();
        p.log_r.value.setConstant(-20);
        p.guard().max_condition = 1e3;
      }));
}

}  // namespace koop::koopman
