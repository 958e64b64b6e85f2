#pragma once
// Eigen, as every koop header includes it, with a check that this program lays Eigen's types out as the koop
// library does. A mismatch (say the library built with AVX, the program without) would otherwise link cleanly and
// then free 32-byte-aligned memory as 16-byte-aligned: heap corruption far from its cause.

#include "core/x86_intrinsics.hpp"  // first: see there

#include <Eigen/Core>

#include "core/abi_config.hpp"

static_assert(EIGEN_MAX_ALIGN_BYTES == KOOP_EIGEN_MAX_ALIGN_BYTES && EIGEN_MAX_STATIC_ALIGN_BYTES ==
                                                                        KOOP_EIGEN_MAX_STATIC_ALIGN_BYTES,
              "koop: this program's Eigen alignment differs from the koop library's, which was built with "
              "'" KOOP_ABI_FLAGS "'. Compile with the flags koop's CMake package (find_package(koop)) or "
              "`pkg-config --cflags koop` gives, or rebuild koop to match (KOOP_NATIVE=ON/OFF); mixing the two "
              "corrupts memory.");
static_assert(sizeof(Eigen::Index) == KOOP_EIGEN_INDEX_BYTES,
              "koop: this program's Eigen::Index differs in size from the koop library's (EIGEN_DEFAULT_DENSE_INDEX_"
              "TYPE); leave it at Eigen's default or rebuild koop with the same setting.");
