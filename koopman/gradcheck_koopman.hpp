#pragma once
#include "koop/tape/gradcheck.hpp"

namespace koop::koopman {

/// Registers gradient checks of the Koopman policy output, cost-to-go and every loss, for every parameter
/// group, at T = 1, 2, 5 and 20, for each option, and through the guarded branch of the Riccati solve.
void register_koopman_cases(GradcheckRegistry& registry);

}  // namespace koop::koopman
