#pragma once
// Internal to envs/ (includes Bullet): what the Bullet envs share — the solver settings pybullet's physics server
// gives every world, so that they cannot drift apart, and vector conversions. pybullet_envs' scenes then set 5
// iterations and a contact ERP of 0.9 (the defaults here); DEDO keeps the server's own 50 and 0.08.

#include <btBulletDynamicsCommon.h>

#include "koop/core/eigen.hpp"

namespace koop::envs {

/// pybullet's solver settings: friction ERP 0.2, slop 1e-5, warm start 0.1, and the given iterations and contact ERP.
inline void use_pybullet_solver(btContactSolverInfo& info, int iterations = 5, double contact_erp = 0.9) {
  info.m_numIterations = iterations;
  info.m_erp2 = contact_erp;
  info.m_frictionERP = 0.2;
  info.m_linearSlop = 1e-5;
  info.m_warmstartingFactor = 0.1;
  info.m_minimumSolverBatchSize = 0;
  info.m_leastSquaresResidualThreshold = 1e-7;
}

/// A Bullet vector as an Eigen one.
inline Eigen::Vector3d eigen(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

/// An Eigen vector as a Bullet one.
inline btVector3 bt(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace koop::envs
