#pragma once
// Internal to envs/ (includes Bullet): the solver settings pybullet's physics server gives every world, shared by
// the Bullet envs so that they cannot drift apart (specs/envs.md §2.2; the contact ERP is pybullet_envs' 0.9).

#include <btBulletDynamicsCommon.h>

namespace koop::envs {

/// pybullet's solver settings: 5 iterations, contact ERP 0.9, friction ERP 0.2, slop 1e-5, warm start 0.1.
inline void use_pybullet_solver(btContactSolverInfo& info) {
  info.m_numIterations = 5;
  info.m_erp2 = 0.9;
  info.m_frictionERP = 0.2;
  info.m_linearSlop = 1e-5;
  info.m_warmstartingFactor = 0.1;
  info.m_minimumSolverBatchSize = 0;
  info.m_leastSquaresResidualThreshold = 1e-7;
}

}  // namespace koop::envs
