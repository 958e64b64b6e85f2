#pragma once
#include "koop/tape/gradcheck.hpp"

namespace koop::nn {

/// Registers gradient checks for Linear and Mlp (every init and activation) under group "nn".
void register_nn_cases(GradcheckRegistry& registry);

}  // namespace koop::nn
