#pragma once
// A small, fixed random number generator (xoshiro256**, seeded by splitmix64) whose streams are identical on
// every platform, unlike std:: distributions. Used for initialisation, test inputs and sampling.

#include <array>
#include <cmath>
#include <cstring>
#include <cstdint>
#include <numbers>

#include "koop/core/eigen.hpp"

namespace koop {

/// The splitmix64 finaliser: a bijective scramble of 64 bits, the seeding step of every koop random stream.
constexpr std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

/// The training side's generator: parameter initialisation, minibatch order, action sampling, test inputs.
class Rng {
 public:
  /// A generator whose whole stream is fixed by `seed`.
  explicit Rng(std::uint64_t seed = 0) { reseed(seed); }

  /// Restarts the stream from `seed`.
  void reseed(std::uint64_t seed) {
    for (auto& s : state_) {
      seed += 0x9e3779b97f4a7c15ull;
      s = mix64(seed);
    }
    has_spare_ = false;
  }

  /// The whole generator state, for checkpoints: four words, then the cached normal (as bits) and whether it is set.
  std::array<std::uint64_t, 6> state() const {
    std::uint64_t spare_bits;
    std::memcpy(&spare_bits, &spare_, sizeof spare_bits);
    return {state_[0], state_[1], state_[2], state_[3], spare_bits, has_spare_ ? 1u : 0u};
  }
  /// Restores a state taken with state(); the stream continues exactly where it was.
  void set_state(const std::array<std::uint64_t, 6>& s) {
    for (int i = 0; i < 4; ++i) state_[i] = s[static_cast<std::size_t>(i)];
    std::memcpy(&spare_, &s[4], sizeof spare_);
    has_spare_ = s[5] != 0;
  }

  /// 64 random bits.
  std::uint64_t next() {
    const std::uint64_t result = rotl(state_[1] * 5, 7) * 9;
    const std::uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = rotl(state_[3], 45);
    return result;
  }

  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n), n > 0.
  std::uint64_t below(std::uint64_t n) { return static_cast<std::uint64_t>(uniform() * static_cast<double>(n)); }
  /// Standard normal (Box-Muller, keeping the second value for the next call).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u = 0;
    while (u <= 0) u = uniform();
    const double v = uniform();
    const double r = std::sqrt(-2.0 * std::log(u));
    spare_ = r * std::sin(2.0 * std::numbers::pi * v);
    has_spare_ = true;
    return r * std::cos(2.0 * std::numbers::pi * v);
  }

  /// A rows x cols matrix of N(0, stddev^2) entries.
  template <class S>
  Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> normal_matrix(Eigen::Index rows, Eigen::Index cols,
                                                                 double stddev = 1.0) {
    Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> m(rows, cols);
    for (Eigen::Index j = 0; j < cols; ++j)
      for (Eigen::Index i = 0; i < rows; ++i) m(i, j) = static_cast<S>(stddev * normal());
    return m;
  }
  /// A rows x cols matrix of U(lo, hi) entries.
  template <class S>
  Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> uniform_matrix(Eigen::Index rows, Eigen::Index cols, double lo,
                                                                  double hi) {
    Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> m(rows, cols);
    for (Eigen::Index j = 0; j < cols; ++j)
      for (Eigen::Index i = 0; i < rows; ++i) m(i, j) = static_cast<S>(uniform(lo, hi));
    return m;
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t state_[4];
  double spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace koop
