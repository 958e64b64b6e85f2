#pragma once
// Counts every heap allocation of the process (malloc and friends are interposed in alloc_counter.cpp).
// AddressSanitizer interposes malloc as well, so executables using this are left out of sanitizer runs.

#include <cstddef>

namespace koop::test {

/// Heap allocations made so far by this process.
std::size_t heap_allocations();

}  // namespace koop::test
