#pragma once
// The target's own vector width as a GCC/Clang vector type, for the few kernels koop writes by hand
// (koopman/block_kernels.hpp, Linear::infer_one). The width follows the build's flags: a vector wider than the
// target's is split by GCC into code several times slower than plain loops. KOOP_HAVE_VECTOR_TYPES says whether
// the compiler has these types; the kernels keep a scalar path for when it does not.

#include <cstring>

#if defined(__GNUC__)
#define KOOP_HAVE_VECTOR_TYPES 1
#else
#define KOOP_HAVE_VECTOR_TYPES 0
#endif

namespace koop::simd {

#if defined(__AVX512F__)
#define KOOP_SIMD_BYTES 64
#elif defined(__AVX__)
#define KOOP_SIMD_BYTES 32
#else
#define KOOP_SIMD_BYTES 16
#endif
inline constexpr int kBytes = KOOP_SIMD_BYTES;

#if KOOP_HAVE_VECTOR_TYPES
template <class S>
struct VecOf;
template <>
struct VecOf<float> {
  typedef float type __attribute__((vector_size(kBytes)));
};
template <>
struct VecOf<double> {
  typedef double type __attribute__((vector_size(kBytes)));
  typedef long long mask __attribute__((vector_size(kBytes)));
};

/// kBytes of S as one vector.
template <class S>
using Vec = typename VecOf<S>::type;
/// Number of S in a Vec.
template <class S>
inline constexpr int kLanes = kBytes / int(sizeof(S));

/// A Vec from kLanes<S> values at p (any alignment).
template <class S>
inline Vec<S> load(const S* p) {
  Vec<S> v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

/// Stores v at p (any alignment).
template <class S>
inline void store(S* p, const Vec<S>& v) {
  std::memcpy(p, &v, sizeof v);
}

/// The sum of v's lanes, as a tree of halves.
template <class S>
inline S sum(const Vec<S>& v) {
  S t[kLanes<S>];
  std::memcpy(t, &v, sizeof v);
  for (int width = kLanes<S> / 2; width >= 1; width /= 2)
    for (int l = 0; l < width; ++l) t[l] += t[l + width];
  return t[0];
}

/// Whether every lane of the comparison result m is false (zero).
inline bool all_zero(const VecOf<double>::mask& m) {
  long long t[kLanes<double>];
  std::memcpy(&t, &m, sizeof m);
  long long any = 0;
  for (long long lane : t) any |= lane;
  return any == 0;
}

/// v with each pair of neighbouring lanes swapped (lane 2i with lane 2i + 1).
inline Vec<double> swap_pairs(const Vec<double>& v) {
#if defined(__clang__)
#define KOOP_SHUFFLE(...) __builtin_shufflevector(v, v, __VA_ARGS__)
#else
#define KOOP_SHUFFLE(...) __builtin_shuffle(v, VecOf<double>::mask{__VA_ARGS__})
#endif
#if KOOP_SIMD_BYTES == 64
  return KOOP_SHUFFLE(1, 0, 3, 2, 5, 4, 7, 6);
#elif KOOP_SIMD_BYTES == 32
  return KOOP_SHUFFLE(1, 0, 3, 2);
#else
  return KOOP_SHUFFLE(1, 0);
#endif
#undef KOOP_SHUFFLE
}
#endif

}  // namespace koop::simd
