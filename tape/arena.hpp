#pragma once
// A bump allocator that is rewound, not freed, between iterations. Blocks are kept and reused in the same
// order, so a repeated computation allocates from the heap only the first time it runs.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace koop {

class Arena {
 public:
  /// Creates an arena whose first block holds `first_block_bytes`.
  explicit Arena(std::size_t first_block_bytes = 64 * 1024) : first_block_bytes_(first_block_bytes) {}

  /// Returns `bytes` of storage aligned to `align` (a power of two, at most 64); valid until rewind().
  void* allocate(std::size_t bytes, std::size_t align = 64) {
    if (block_ < blocks_.size()) {  // inline: every tape node allocates, nearly always from the current block
      const Block& b = blocks_[block_];
      const auto base = reinterpret_cast<std::uintptr_t>(b.data.get());
      const std::size_t start = ((base + offset_ + align - 1) & ~(align - 1)) - base, n = bytes > 0 ? bytes : 1;
      if (start + n <= b.size) {
        offset_ = start + n;
        return b.data.get() + start;
      }
    }
    return allocate_from_next_block(bytes, align);
  }

  /// Makes all storage available again without returning it to the heap.
  void rewind() {
    block_ = 0;
    offset_ = 0;
  }

  /// Total bytes held from the heap.
  std::size_t reserved_bytes() const;
  /// Number of heap blocks held.
  std::size_t block_count() const { return blocks_.size(); }

 private:
  void* allocate_from_next_block(std::size_t bytes, std::size_t align);

  struct Block {
    std::unique_ptr<std::byte[]> data;
    std::size_t size;
  };
  std::vector<Block> blocks_;
  std::size_t first_block_bytes_;
  std::size_t block_ = 0;   // block currently bumped
  std::size_t offset_ = 0;  // first free byte in blocks_[block_]
};

}  // namespace koop
