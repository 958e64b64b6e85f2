#pragma once
// Eigen, as every koop header includes it, with a check that this program lays Eigen's types out and allocates
// them as the koop library does. A mismatch (say the library built with AVX, the program without, or the program
// under AddressSanitizer) would otherwise link cleanly and then free a matrix with the other allocator or alignment:
// heap corruption far from its cause.

#include "koop/core/x86_intrinsics.hpp"  // first: see there

#include <Eigen/Core>

#include "koop/core/abi_config.hpp"

static_assert(EIGEN_MAX_ALIGN_BYTES == KOOP_EIGEN_MAX_ALIGN_BYTES && EIGEN_MAX_STATIC_ALIGN_BYTES ==
                                                                        KOOP_EIGEN_MAX_STATIC_ALIGN_BYTES,
              "koop: this program's Eigen alignment differs from the koop library's: koop aligns Eigen's matrices to "
              KOOP_EIGEN_MAX_ALIGN_BYTES_TEXT " bytes, built with '" KOOP_ABI_FLAGS "'. Compile with the flags koop's "
              "CMake package (find_package(koop)) or `pkg-config --cflags koop` gives and no other vector flags "
              "(-march, -mavx..., EIGEN_MAX_ALIGN_BYTES), or rebuild koop to match (KOOP_NATIVE=ON/OFF); mixing the "
              "two corrupts memory.");
static_assert((EIGEN_DEFAULT_ALIGN_BYTES == 0 || EIGEN_MALLOC_ALREADY_ALIGNED) == KOOP_EIGEN_PLAIN_MALLOC,
              "koop: this program's Eigen allocates heap matrices differently from the koop library's, so a matrix "
              "made on one side and freed on the other corrupts the heap: koop was built with "
              "EIGEN_MALLOC_ALREADY_ALIGNED=" KOOP_EIGEN_PLAIN_MALLOC_TEXT " (-fsanitize=address and "
              "EIGEN_MAX_ALIGN_BYTES change this program's choice). Compile with the flags koop's CMake package or "
              "`pkg-config --cflags koop` gives, which set it, or define EIGEN_MALLOC_ALREADY_ALIGNED="
              KOOP_EIGEN_PLAIN_MALLOC_TEXT ".");
static_assert(sizeof(Eigen::Index) == KOOP_EIGEN_INDEX_BYTES,
              "koop: this program's Eigen::Index differs in size from the koop library's (EIGEN_DEFAULT_DENSE_INDEX_"
              "TYPE); leave it at Eigen's default or rebuild koop with the same setting.");
