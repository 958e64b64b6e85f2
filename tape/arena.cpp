#include "koop/tape/arena.hpp"

#include <algorithm>
#include <cstdint>

namespace koop {

namespace {
constexpr std::size_t kBlockAlign = 64;

std::size_t align_up(std::size_t n, std::size_t a) { return (n + a - 1) & ~(a - 1); }
}  // namespace

void* Arena::allocate_from_next_block(std::size_t bytes, std::size_t align) {
  bytes = std::max<std::size_t>(bytes, 1);
  while (block_ < blocks_.size()) {
    Block& b = blocks_[block_];
    auto base = reinterpret_cast<std::uintptr_t>(b.data.get());
    std::size_t start = align_up(base + offset_, align) - base;
    if (start + bytes <= b.size) {
      offset_ = start + bytes;
      return b.data.get() + start;
    }
    ++block_;
    offset_ = 0;
  }
  std::size_t last = blocks_.empty() ? first_block_bytes_ / 2 : blocks_.back().size;
  std::size_t size = std::max(2 * last, align_up(bytes + kBlockAlign, kBlockAlign));
  // operator new[] on std::byte only guarantees fundamental alignment; over-allocate and align by hand.
  Block b{std::unique_ptr<std::byte[]>(new std::byte[size + kBlockAlign]), size + kBlockAlign};
  blocks_.push_back(std::move(b));
  block_ = blocks_.size() - 1;
  offset_ = 0;
  return allocate(bytes, align);
}

std::size_t Arena::reserved_bytes() const {
  std::size_t total = 0;
  for (const Block& b : blocks_) total += b.size;
  return total;
}

}  // namespace koop
