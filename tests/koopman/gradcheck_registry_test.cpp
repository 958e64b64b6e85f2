// Every gradient check `koop gradcheck` runs for nn/ and koopman/ — phi weights and inputs, latent and state goals,
// log_q, full-SPD Q, learned R, cost-to-go, the residual policy, the guarded branch — passes under ctest too.

#include <doctest/doctest.h>

#include "koop/koopman/gradcheck_koopman.hpp"
#include "koop/nn/gradcheck_nn.hpp"

using namespace koop;

namespace {

void check_all(const GradcheckRegistry& registry, std::size_t at_least) {
  CHECK(registry.cases().size() >= at_least);
  for (const GradcheckCase& c : registry.cases())
    for (std::uint64_t seed : {1, 2}) {
      GradcheckOptions o;
      o.seed = seed;
      const GradcheckResult r = c.run(o);
      INFO(c.name << " seed " << seed << ": " << r.worst << " " << r.error);
      CHECK(r.pass);
      CHECK(r.repeat_ok);
      CHECK(r.linear_ok);
      CHECK(r.elements > 0);
    }
}

}  // namespace

TEST_CASE("every registered nn gradient check passes") {
  GradcheckRegistry registry;
  nn::register_nn_cases(registry);
  check_all(registry, 3);
}

TEST_CASE("every registered koopman gradient check passes") {
  GradcheckRegistry registry;
  koopman::register_koopman_cases(registry);
  check_all(registry, 10);
}
