// Includes the exported header a second time in one program: it must link without duplicate definitions.

#include "policy.hpp"

namespace policy = POLICY_NS;

void act_in_second_unit(const policy::Scalar* obs, policy::Scalar* action);

void act_in_second_unit(const policy::Scalar* obs, policy::Scalar* action) { policy::act(obs, action); }
