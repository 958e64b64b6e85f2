// The deployed side of export_test.sh: a program that knows nothing of koop but the exported header. It reads
// raw observations (one per line) from stdin and prints the header's actions, refusing if act() touched the heap.
// Compiled with -DPOLICY_NS=<the header's namespace> and the header's folder on the include path.

#include <cstdio>
#include <cstdlib>
#include <new>

#include "policy.hpp"

namespace policy = POLICY_NS;

/// The same act() reached through another translation unit (second_unit.cpp), to link the header twice.
void act_in_second_unit(const policy::Scalar* obs, policy::Scalar* action);

namespace {
long allocations = 0;
}  // namespace

void* operator new(std::size_t size) {
  ++allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

int main() {
  policy::Scalar obs[policy::kObsDim], action[policy::kActDim], again[policy::kActDim];
  long states = 0;
  for (;;) {
    for (int i = 0; i < policy::kObsDim; ++i) {
      double v = 0;
      if (std::scanf("%lf", &v) != 1) {
        if (i == 0) return states > 0 ? 0 : 1;
        std::fprintf(stderr, "driver: state %ld has fewer than %d numbers\n", states, policy::kObsDim);
        return 1;
      }
      obs[i] = static_cast<policy::Scalar>(v);
    }
    const long before = allocations;
    policy::act(obs, action);
    act_in_second_unit(obs, again);
    if (allocations != before) {
      std::fprintf(stderr, "driver: act() allocated on the heap\n");
      return 1;
    }
    for (int i = 0; i < policy::kActDim; ++i) {
      if (again[i] != action[i]) {
        std::fprintf(stderr, "driver: the two translation units disagree\n");
        return 1;
      }
      std::printf("%s%.17g", i ? " " : "", static_cast<double>(action[i]));
    }
    std::printf("\n");
    policy::clip_action(action);
    for (int i = 0; i < policy::kActDim; ++i)
      if (action[i] < policy::Policy::action_low[i] || action[i] > policy::Policy::action_high[i]) {
        std::fprintf(stderr, "driver: clip_action left an action outside the bounds\n");
        return 1;
      }
    ++states;
  }
}
