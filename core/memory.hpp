#pragma once
// Process-wide heap settings for programs that train with large matrix products.

namespace koop {

/// Keeps freed heap memory for reuse instead of handing it back to the system after each large free. Eigen takes
/// a product's packing blocks from the heap on every call once they pass its stack limit (1 MB with koop's
/// flags: a batch of thousands through wide layers) and frees them after; with glibc's defaults the top of the
/// heap is then trimmed and each such product faults its pages in again. Call once at the start of main (the koop
/// command does). Does nothing where the C library is not glibc.
void keep_freed_memory();

}  // namespace koop
