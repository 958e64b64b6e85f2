// The tape's bump allocator: aligned, non-overlapping storage that grows into new blocks and is reused in the
// same order after a rewind.

#include <doctest/doctest.h>

#include <cstdint>
#include <vector>

#include "koop/tape/arena.hpp"

using namespace koop;

namespace {

std::uintptr_t address(const void* p) { return reinterpret_cast<std::uintptr_t>(p); }

}  // namespace

TEST_CASE("the arena aligns, never overlaps, grows into new blocks and reuses them after a rewind") {
  Arena arena(256);
  struct Piece {
    std::uintptr_t at;
    std::size_t bytes;
  };
  const std::size_t sizes[] = {0, 1, 7, 64, 100, 3, 300, 0, 40, 1000, 5};
  const std::size_t aligns[] = {64, 8, 16, 64, 1, 32, 64, 2, 8, 64, 4};
  std::vector<Piece> first;
  for (int i = 0; i < 11; ++i) {
    void* p = arena.allocate(sizes[i], aligns[i]);
    CHECK(address(p) % aligns[i] == 0);
    first.push_back({address(p), sizes[i] > 0 ? sizes[i] : 1});  // a zero-byte request still takes a byte
  }
  for (std::size_t i = 0; i < first.size(); ++i)
    for (std::size_t j = i + 1; j < first.size(); ++j) {
      CAPTURE(i);
      CAPTURE(j);
      CHECK((first[i].at + first[i].bytes <= first[j].at || first[j].at + first[j].bytes <= first[i].at));
    }
  CHECK(arena.block_count() > 1);  // 1000 bytes do not fit in the first 256
  const std::size_t blocks = arena.block_count();
  arena.rewind();
  for (int i = 0; i < 11; ++i) CHECK(address(arena.allocate(sizes[i], aligns[i])) == first[i].at);
  CHECK(arena.block_count() == blocks);
}
