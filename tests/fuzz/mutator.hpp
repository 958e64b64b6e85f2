#pragma once
// The mutation engine of koop's fuzz tests: deterministic from a seed, byte-level mutations plus tokens from a
// dictionary, a time and case budget, and the archive checksum fix-up that lets mutations reach the parser.

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <iterator>
#include <string>
#include <vector>

#include "koop/core/rng.hpp"

namespace koop::fuzz {

using Clock = std::chrono::steady_clock;

/// How long and how many cases each target runs: a few seconds by default, more when asked.
struct Budget {
  double seconds = 3;
  long iterations = 4000;
  Budget() {
    if (const char* s = std::getenv("KOOP_FUZZ_SECONDS")) seconds = std::atof(s);
    if (const char* n = std::getenv("KOOP_FUZZ_ITERATIONS")) iterations = std::atol(n);
  }
};

/// Byte-level mutations, plus insertions from a dictionary of tokens that matter to the format.
class Mutator {
 public:
  /// Up to `max_steps` mutations per input; a binary format with a rigid layout wants few, a text format more.
  Mutator(std::uint64_t seed, std::vector<std::string> dictionary, int max_steps)
      : rng_(seed), dict_(std::move(dictionary)), max_steps_(max_steps) {}

  /// `s` after 1 to max_steps mutations; `others` are the inputs a splice may take bytes from.
  std::string mutate(std::string s, const std::vector<std::string>& others) {
    const int n = 1 + static_cast<int>(rng_.below(static_cast<std::uint64_t>(max_steps_)));
    for (int i = 0; i < n; ++i) step(s, others);
    return s;
  }

 private:
  std::size_t pos(const std::string& s) { return s.empty() ? 0 : rng_.below(s.size() + 1); }

  void step(std::string& s, const std::vector<std::string>& others) {
    static const unsigned char interesting[] = {0, 1, 0x7f, 0x80, 0xff, '\n', '"', '[', ']', '=', '-', '9'};
    switch (rng_.below(8)) {
      case 0:  // flip a bit
        if (!s.empty()) s[rng_.below(s.size())] ^= static_cast<char>(1u << rng_.below(8));
        break;
      case 1:  // an interesting byte
        if (!s.empty()) s[rng_.below(s.size())] = static_cast<char>(interesting[rng_.below(std::size(interesting))]);
        break;
      case 2: {  // delete a range
        if (s.empty()) break;
        const std::size_t at = rng_.below(s.size()), len = 1 + rng_.below(std::min<std::size_t>(16, s.size() - at));
        s.erase(at, len);
        break;
      }
      case 3:  // insert a token
        s.insert(pos(s), dict_[rng_.below(dict_.size())]);
        break;
      case 4: {  // duplicate a range
        if (s.empty()) break;
        const std::size_t at = rng_.below(s.size()), len = 1 + rng_.below(std::min<std::size_t>(64, s.size() - at));
        s.insert(pos(s), s.substr(at, len));
        break;
      }
      case 5: {  // overwrite 8 bytes with an extreme 64-bit value (integers, sizes, doubles)
        static const std::uint64_t extremes[] = {0, ~0ull, 1ull << 63, (1ull << 63) - 1, 1ull << 32, 0x7ff0000000000000ull,
                                                 0x7ff8000000000000ull, 0x7fefffffffffffffull};
        if (s.size() < 8) break;
        const std::uint64_t v = extremes[rng_.below(std::size(extremes))];
        std::memcpy(s.data() + rng_.below(s.size() - 7), &v, 8);
        break;
      }
      case 6: {  // splice with another input
        if (others.empty()) break;
        const std::string& o = others[rng_.below(others.size())];
        if (o.empty()) break;
        const std::size_t cut = pos(s), from = rng_.below(o.size());
        s = s.substr(0, cut) + o.substr(from, 1 + rng_.below(std::min<std::size_t>(128, o.size() - from)));
        break;
      }
      default:  // truncate
        s.resize(pos(s));
        break;
    }
  }

  Rng rng_;
  std::vector<std::string> dict_;
  int max_steps_;
};

/// Replaces the trailing checksum of an archive so that a mutation reaches the parser behind it.
inline void fix_checksum(std::string& bytes) {
  if (bytes.size() < 8) return;
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::size_t i = 0; i < bytes.size() - 8; ++i)
    h = (h ^ static_cast<unsigned char>(bytes[i])) * 0x100000001b3ull;
  std::memcpy(bytes.data() + bytes.size() - 8, &h, 8);
}

}  // namespace koop::fuzz
