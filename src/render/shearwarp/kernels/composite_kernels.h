// The shear-warp compositing kernels behind one interface: the same source (composite_kernels.inl, with the
// per-sample path of ../composite_per_sample.inl) compiled once per instruction set, each set giving the same image,
// bit for bit. The renderer asks for the fastest set this CPU runs (compositeKernels); tests and benchmarks may ask
// for the baseline through the renderer's tuning (internal/tuning.h).
#pragma once

#include "render/shearwarp/composite.h"
#include "render/shearwarp/post_classified.h"

namespace volscope::shearwarp {

struct CompositeKernels {
    const char* name;  // "sse2" (x86-64's baseline; or the target's own) or "avx2"
    // Composites every slice into rows [w0, w1) of the intermediate image, which the caller cleared.
    void (*compositeBand)(const FrameContext& c, Intermediate& image, int w0, int w1, const CompositePath& path,
                          Counters& counters);
    // Shear-warp deluxe (post_classified.h): composites rows [w0, w1) of the intermediate image (V4 pixels, cleared)
    // through every slice and sub-slice.
    void (*compositePostClassified)(const PostClassifiedFrame& c, Intermediate& image, int w0, int w1,
                                    Counters& counters);
};

// The baseline kernels, which every CPU of the target runs.
const CompositeKernels& baselineKernels();
// The fastest kernels this CPU runs: AVX2 where GCC on x86-64 built them and the CPU has it (the same float operations
// as the baseline's, VEX-encoded; not FMA, which would round products into sums once instead of twice), unless
// `allowAvx2` is false; else the baseline.
const CompositeKernels& compositeKernels(bool allowAvx2 = true);

}  // namespace volscope::shearwarp
