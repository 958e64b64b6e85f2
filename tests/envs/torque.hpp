#pragma once
// The one-dimensional action of the pendulum tests.

#include <Eigen/Core>

namespace koop::test {

/// The action vector of a one-joint env: the torque u.
inline Eigen::VectorXd torque(double u) { return Eigen::VectorXd::Constant(1, u); }

}  // namespace koop::test
