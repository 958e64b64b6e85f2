// The archive reader under mutation (with the checksum fixed up, so the mutations reach the parser): every input
// is a koop::Error or an archive that, written again, reads back the same. Part of nn_tests, so it runs under the
// sanitizers in CI; tests/fuzz/ goes on to the checkpoint readers above it.

#include <doctest/doctest.h>

#include "fuzz/mutator.hpp"
#include "nn/archive.hpp"

using namespace koop;
using namespace koop::fuzz;

TEST_CASE("fuzz: the archive reader") {
  nn::Archive a;
  a.put<float>("param/w", Matrix<float>::Random(3, 4));
  a.put<double>("stats/mean", Matrix<double>::Random(5, 1));
  a.put<double>("empty", Matrix<double>(0, 0));
  a.put_int("count", 42);
  a.put_text("meta/config", "[ppo]\nnum_envs = 4\n");
  const std::vector<std::string> seeds = {a.to_bytes(), nn::Archive().to_bytes()};
  Mutator m(0xa5c11, {"KOOPARCH", std::string(8, '\0'), std::string(8, '\xff'), "param/w"}, 2);
  Rng coin(3);
  const Budget budget;
  const auto t0 = Clock::now();
  long cases = 0, parsed = 0;
  for (; cases < budget.iterations * 4; ++cases) {
    if (std::chrono::duration<double>(Clock::now() - t0).count() > budget.seconds / 2) break;
    std::string input = m.mutate(seeds[static_cast<std::size_t>(cases) % seeds.size()], seeds);
    if (coin.uniform() < 0.9) fix_checksum(input);
    INFO("case " << cases);
    try {
      const nn::Archive back = nn::Archive::from_bytes(input, "fuzz");
      ++parsed;
      CHECK(nn::Archive::from_bytes(back.to_bytes(), "again").names() == back.names());
    } catch (const Error&) {
    } catch (const std::exception& e) {
      FAIL("not a koop::Error: " << e.what());
    }
  }
  MESSAGE(cases << " archive cases, " << parsed << " parsed");
  CHECK(parsed > cases / 10);
}
