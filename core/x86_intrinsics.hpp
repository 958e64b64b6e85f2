#pragma once
// The x86 vector intrinsics, included once before anything else uses them. GCC 12's AVX-512 intrinsics start
// their "undefined" vectors as `__m512d __Y = __Y;`, which -Wmaybe-uninitialized reports in every caller once
// Eigen's packet code is inlined (GCC bug 105593, fixed in GCC 13): thousands of false warnings that -Werror turns
// into a failed build. A middle-end warning takes the diagnostic state of the line it points at, so including the
// headers first under this pragma silences those headers' own lines and nothing of ours.

#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ < 13 && defined(__AVX512F__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop
#endif
