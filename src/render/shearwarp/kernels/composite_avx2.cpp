// The AVX2 kernel set, where GCC on x86-64 can target it: composite_kernels.inl again, the same float operations
// VEX-encoded (three operands, fewer register copies); not FMA, which would fuse products into sums and round them
// once instead of twice. What it is worth: docs/BENCHMARKS.md, "Shear-warp tuning decisions": avx2Kernels.
#include <cmath>
#include <type_traits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/optics.h"
#include "render/shearwarp/kernels/composite_kernels.h"
#include "render/shearwarp/shear_warp_factorization.h"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define VOLSCOPE_SHEARWARP_AVX2 1
#else
#define VOLSCOPE_SHEARWARP_AVX2 0
#endif

namespace volscope::shearwarp {

#if VOLSCOPE_SHEARWARP_AVX2
#pragma GCC push_options
#pragma GCC target("avx2")
namespace avx2 {
namespace {
#include "render/shearwarp/composite_per_sample.inl"
#include "render/shearwarp/kernels/composite_kernels.inl"
#include "render/shearwarp/kernels/post_classified_kernels.inl"
}  // namespace
}  // namespace avx2
#pragma GCC pop_options
#endif

const CompositeKernels& compositeKernels(bool allowAvx2) {
#if VOLSCOPE_SHEARWARP_AVX2
    static const CompositeKernels kernels{"avx2", avx2::compositeBand, avx2::compositePostClassified};
    static const bool cpuHasAvx2 = __builtin_cpu_supports("avx2");
    if (allowAvx2 && cpuHasAvx2) return kernels;
#else
    (void)allowAvx2;
#endif
    return baselineKernels();
}

}  // namespace volscope::shearwarp
