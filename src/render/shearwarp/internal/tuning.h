// The shear-warp renderer's internal tuning and its 8-bit target: what tests and benchmarks (tests/shearwarp_test.cpp,
// src/bench/shearwarp_{bench,profile}.cpp, bench/volpack) reach, and no user sets. Each speed-up has
// a switch here so that a test can hold the fast path to the plain one; what each is worth is in
// docs/BENCHMARKS.md, "Shear-warp tuning decisions", under the switch's name.
#pragma once

#include <cstdint>
#include <vector>

#include "render/shearwarp/shear_warp_renderer.h"

namespace volscope::shearwarp {

struct Tuning {
    // A gap of at most this many transparent voxels between two non-transparent runs of a voxel scanline is stored
    // as zero voxels inside one run (RleVolume): the same samples, bit for bit, and fewer run ends. 0: every
    // transparent voxel is skipped. Stats: the zero voxels are stored (rle_voxels) and sampled (samplesTaken).
    int maxFilledGap = 16;
    // An intermediate pixel whose opacity reaches this is opaque and skipped from then on (unless the settings ask
    // for early termination at their own threshold). What is left unseen changes a pixel by at most 1 - this times
    // the brightest shaded colour: 1e-3, a quarter of an 8-bit level.
    double opaqueAlpha = 0.999;
    // Parallel projections shade and i-interpolate each voxel scanline once per slice, for the two intermediate rows
    // that read it. false: the per-sample path (composite_per_sample.inl) that perspective views take.
    bool shadeScanlinesOnce = true;
    // Those rows composite four pixels at a time where four in a row are not opaque (RowCompositor::four), bit for
    // bit what compositeSample one at a time gives. false: one at a time.
    bool compositeFourPixels = true;
    // A parallel view sheared along one in-slice axis only takes its voxel scanlines along the sheared axis, so that
    // every intermediate row falls on one scanline, and an unsheared one along the image's rows
    // (ScanlineRule::alongOnlyShear). false: the cyclic order of axes.
    bool scanlinesAlongShear = true;
    // A parallel view sheared along both in-slice axes takes its scanlines along the slice's longer axis
    // (ScanlineRule::alongLongerAxis): fewer runs for the same voxels. false: the cyclic order there.
    bool scanlinesAlongLongerAxis = true;
    // A grey scene (every colour of the TF, the lights and the background grey) composites and warps luminance and
    // opacity only, where scanlines are shaded once: each channel through the colour path's float operations, so the
    // image is that path's, bit for bit. false: colour pixels. Stats: extra "grey_intermediate".
    bool greyIntermediate = true;
    // That grey scene's warp, where final rows cross intermediate rows obliquely, filters and writes four final
    // pixels at a time, bit for bit what one at a time gives. false: one at a time.
    bool warpFourPixels = true;
    // Parallel projections filter only the final pixels whose footprint meets the bounding box of the intermediate
    // pixels a non-transparent voxel reached; the others get the background, as the filter would give them. false:
    // the whole intermediate image. Stats: extra "warped_pixels", the final pixels filtered.
    bool warpOccupiedBox = true;
    // The AVX2 kernel set where the CPU has it (kernels/composite_kernels.h): the baseline's image, bit for bit.
    // false: the baseline kernels. Stats: extra "avx2_kernels".
    bool avx2Kernels = true;
    // Integer voxels of at most 16 bits under a 1D table are encoded compactly: a voxel holds its stored value, whose
    // colour the kernels look up (CompactVoxel, 4 bytes), so a TF edit re-encodes only where visibility changes. The
    // same image, bit for bit. false: every encoding holds its voxels' colours (ClassifiedVoxel, 10 bytes).
    bool compactVoxels = true;
};

// An 8-bit RGBA target, row 0 on top, a pixel's channels in bytes r, g, b, a (little-endian in `pixels`): what a
// viewer uploads as a texture, and what VolPack writes (1 or 3 bytes a pixel), for comparing with it. Each channel is
// 255 x of the Image the same render gives, rounded to nearest (ties to even, in float: io's writers' lround can
// differ by a level at a tie).
struct Rgba8Image {
    int width = 0;
    int height = 0;
    std::vector<std::uint32_t> pixels;
};

// The render of ShearWarpRenderer::renderInto, quantized to 8 bits and written directly by the warp (the image's
// storage reused when its size matches).
void renderInto(ShearWarpRenderer& renderer, const Scene& scene, const Camera& camera, const RenderSettings& settings,
                RenderStats& stats, Rgba8Image& image);

namespace testing {
// The test hook: the renderer's tuning, to compare a fast path with the plain one. Throws UsageError for a negative
// maxFilledGap. The renderer keeps what it cached; a changed maxFilledGap re-encodes at the next render.
void setTuning(ShearWarpRenderer& renderer, const Tuning& tuning);
}  // namespace testing

}  // namespace volscope::shearwarp
