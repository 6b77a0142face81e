// The baseline kernel set: composite_kernels.inl compiled for the target's baseline (SSE2 on x86-64).
#include <cmath>
#include <type_traits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/optics.h"
#include "render/shearwarp/kernels/composite_kernels.h"
#include "render/shearwarp/shear_warp_factorization.h"

namespace volscope::shearwarp {
namespace sse2 {
namespace {
#include "render/shearwarp/composite_per_sample.inl"
#include "render/shearwarp/kernels/composite_kernels.inl"
#include "render/shearwarp/kernels/post_classified_kernels.inl"
}  // namespace
}  // namespace sse2

const CompositeKernels& baselineKernels() {
    static const CompositeKernels kernels{"sse2", sse2::compositeBand, sse2::compositePostClassified};
    return kernels;
}

}  // namespace volscope::shearwarp
