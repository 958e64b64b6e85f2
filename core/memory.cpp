#include "koop/core/memory.hpp"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace koop {

void keep_freed_memory() {
#if defined(__GLIBC__)
  // Fixed thresholds also turn off glibc's own adjustment of them: blocks under 32 MB (glibc's largest setting)
  // come from the heap rather than mappings of their own, which are unmapped on free, and up to 64 MB of free
  // space at the top of the heap is kept.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 64 << 20);
#endif
}

}  // namespace koop
