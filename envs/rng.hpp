#pragma once
// The envs' own random generator: a splitmix64 stream, fixed on every platform (std:: distributions are not),
// cheap to copy and to reseed: an env holds one word of random state, where koop::Rng holds six.

#include <cstdint>

#include "koop/core/rng.hpp"

namespace koop::envs {

/// The seed of copy `index` in a family of envs seeded `seed`: distinct streams that depend on nothing else.
constexpr std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t index) {
  return mix64(mix64(seed) ^ mix64(index + 0x632be59bd9b4e019ull));
}

/// A random stream for one env: resets draw from it, and only the seed decides it.
class EnvRng {
 public:
  /// A stream fixed by `seed`.
  explicit EnvRng(std::uint64_t seed = 0) { reseed(seed); }

  /// Restarts the stream from `seed`.
  void reseed(std::uint64_t seed) { state_ = mix64(seed ^ 0x5851f42d4c957f2dull); }

  /// The whole state (one word), for checkpoints.
  std::uint64_t state() const { return state_; }
  /// Continues the stream from a state taken with state().
  void set_state(std::uint64_t s) { state_ = s; }

  /// 64 random bits.
  std::uint64_t next() {
    state_ += 0x9e3779b97f4a7c15ull;
    return mix64(state_);
  }
  /// Uniform in [0, 1), 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [lo, hi) (hi excluded, as numpy's integers()); lo < hi.
  int integer(int lo, int hi) {
    const auto span = static_cast<std::uint64_t>(hi - lo);
    // Multiply-shift of the top 32 bits maps onto [0, span) with a bias below span / 2^32 (spans here are < 10).
    return lo + static_cast<int>(((next() >> 32) * span) >> 32);
  }

 private:
  std::uint64_t state_ = 0;
};

}  // namespace koop::envs
