// The archive reader under mutation (with the checksum fixed up, so the mutations reach the parser): every input
// is a koop::Error or an archive that, written again, reads back the same. Part of nn_tests, so it runs under the
// sanitizers in CI; tests/fuzz/ goes on to the checkpoint readers above it.

#include <doctest/doctest.h>

#include <algorithm>
#include <cstring>

#include "fuzz/mutator.hpp"
#include "koop/nn/archive.hpp"

using namespace koop;
using namespace koop::fuzz;

TEST_CASE("fuzz: the archive reader") {
  nn::Archive a;
  a.put<float>("param/w", Matrix<float>::Random(3, 4));
  a.put<double>("stats/mean", Matrix<double>::Random(5, 1));
  a.put<double>("empty", Matrix<double>(0, 0));
  a.put_int("count", 42);
  a.put_text("meta/config", "[ppo]\nnum_envs = 4\n");
  a.put<double>("no_rows", Matrix<double>(0, 3));
  const std::vector<std::string> seeds = {a.to_bytes(), nn::Archive().to_bytes()};
  Mutator m(0xa5c11, {"KOOPARCH", std::string(8, '\0'), std::string(8, '\xff'), "param/w"}, 2);
  {  // the case that hung a reader: a checksum-valid 0 x 2^62 matrix
    nn::Archive empty;
    empty.put<double>("m", Matrix<double>(0, 1));
    std::string bytes = empty.to_bytes();
    const std::int64_t huge = std::int64_t{1} << 62;
    std::memcpy(bytes.data() + bytes.size() - 8 - 8, &huge, 8);  // the cols field, just before the checksum
    fix_checksum(bytes);
    CHECK_THROWS_WITH_AS(nn::Archive::from_bytes(bytes, "crafted"), doctest::Contains("corrupt archive"), Error);
  }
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
      // No dimension beyond the input's size, even of an empty matrix: loops over it must end.
      for (const std::string& name : back.names())
        if (back.has_matrix<double>(name)) {
          const Matrix<double>& mat = back.get<double>(name);
          CHECK(std::max(mat.rows(), mat.cols()) <= static_cast<Index>(input.size()));
        }
    } catch (const Error&) {
    } catch (const std::exception& e) {
      FAIL("not a koop::Error: " << e.what());
    }
  }
  MESSAGE(cases << " archive cases, " << parsed << " parsed");
  CHECK(parsed > cases / 20);  // the checksum fix-up lets many mutations reach the parser
}
