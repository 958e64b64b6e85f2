#pragma once
// Process-wide heap settings for programs that train with large matrix products.

namespace koop {

/// Keeps freed heap memory for reuse instead of handing it back to the system after each large free. Eigen takes
/// the packing blocks of a product over ~128 KB (a batch of 256 through a 256-unit layer) from the heap on every
/// call and frees them after; with glibc's defaults the top of the heap is then trimmed and each product faults
/// its pages in again. Call once at the start of main (the koop command does). Does nothing where the C library
/// is not glibc.
void keep_freed_memory();

}  // namespace koop
