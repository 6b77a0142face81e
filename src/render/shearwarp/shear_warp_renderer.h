// Software shear-warp volume rendering after Lacroute & Levoy, "Fast Volume Rendering Using a Shear-Warp
// Factorization of the Viewing Transformation", SIGGRAPH 1994.
//
// Per frame:
// 1. Factorize the view (shear_warp_factorization.h): principal axis, shear (and perspective scale) per slice, 2D warp.
// 2. Classify only if the transfer function's table changed (rle_volume.h: bricks whose opacity range is zero are
//    skipped, bricks whose table entries did not change are kept), and run-length encode the copy for this
//    order of the axes if it is out of date (only its slices through bricks that changed). A camera move never
//    reclassifies; it encodes each copy at most once per classification.
// 3. Composite the slices front to back into the intermediate image, whose scanlines run along voxel scanlines.
//    Each sample is the bilinear interpolation, within the slice, of four classified voxels from two scanlines,
//    each shaded through a normal lookup table (Blinn-Phong from core/optics.h, evaluated per frame for each
//    quantized normal). For parallel projections the weights are constant per slice, so each voxel scanline is
//    shaded and interpolated along i once and reused by the two rows that read it; where a slice's rows fall on
//    voxel scanlines (views about a volume axis: a view sheared along j only takes its scanlines along j, see
//    scanlinesAlongShear) a row reads one scanline, and is shaded and composited in one pass over its runs. Work is
//    skipped twice:
//    runs of transparent voxels (from the RLE of both scanlines) are jumped over, and so are runs of opaque
//    intermediate pixels (opaquePixelLinks, path-compressed offsets to the next non-opaque pixel).
//    Opacity is corrected for the distance the ray travels per slice: sampleSpacingMm (sqrt(1 + s_i^2 + s_j^2)
//    slices for unit voxels) against scene.unitDistance(), with core's opacityCorrection. Rows of the intermediate
//    image are independent: threads take bands of them, each running through all slices, so the image does not
//    depend on the thread count.
// 4. Warp the intermediate image to the final one with bilinear filtering, over the scene's background (separably
//    where final rows run along intermediate rows or columns: one lerp a pixel along a line lerped once; a grey
//    scene's elsewhere four final pixels at a time).
// A grey scene (every colour of the TF, the lights and the background grey) composites and warps luminance and opacity
// only, as VolPack's grey pixels do (ShearWarpOptions::greyIntermediate): the colour path's image, bit for bit.
//
// Differences from the reference ray caster, all inherent to the method: voxels are classified and shaded before
// interpolation (pre-classification); samples sit on slice planes, one per slice (so the number of samples along a
// chord is quantized, see the tests); the final image is resampled from an intermediate image at about the
// volume's resolution; normals are quantized (about 0.7 degrees); in perspective, specular highlights use the
// direction to the volume's centre.
//
// Mip, MinIp and Average (value_projection.h) reduce the slices' bilinearly resampled values instead of compositing
// classified voxels, and classify the warped reduced value per final pixel, as the reference does. They need no
// classification: a TF change costs them nothing but the warp's lookups.
//
// Stats: stages "classify" (classification and encoding, when they ran), "shade" (the normal table), "composite",
// "warp"; for the reductions "resample" (the value copy for an order of the axes, once per volume and order),
// "reduce", "warp".
// samplesTaken (slice samples composited or reduced), samplesSkipped (transparent by RLE + occluded by links), and
// extra figures (principal_axis, shear_i, shear_j, intermediate_width/height, skipped_transparent,
// skipped_occluded, rle_voxels, rle_runs, nontransparent_voxels, grey_intermediate, reclassified_bricks, kept_bricks,
// transparent_bricks, classify_ms, encode_ms, encoded_slices, and tf_change_ms when this render followed a
// transfer-function change).
#pragma once

#include <cstdint>
#include <memory>
#include <string_view>
#include <vector>

#include "render/renderer.h"
#include "render/shearwarp/rle_volume.h"
#include "render/shearwarp/shear_warp_factorization.h"
#include "render/shearwarp/value_projection.h"

namespace volscope {

struct ShearWarpOptions {
    // Voxels with opacity (per unitDistance) at or below this are transparent: not stored, never sampled. 0 skips
    // only voxels that cannot contribute at all. In [0, 1) (the constructor throws UsageError otherwise); the CLI's
    // `render --opacity-threshold`.
    double transparentAlpha = 0.0;
    // A gap of at most this many transparent voxels between two non-transparent runs of a voxel scanline is encoded as
    // zero voxels inside one run (RleVolume): their samples are the transparent voxels', bit for bit, and a few of
    // them cost less than a run's end and the next one's start. The CT head's bone ramp at five views with both
    // shears: 13% more samples, 12% fewer runs, the frame 1.06-1.09x faster on one thread (8 and 32 paid less; views
    // about a volume axis unchanged; docs/BENCHMARKS.md). 0: every transparent voxel is skipped (for tests to
    // compare). Stats: the zero voxels are stored (rle_voxels) and sampled (samplesTaken) like the others.
    int maxFilledGap = 16;
    // An intermediate pixel whose opacity reaches this is opaque and skipped from then on (unless the settings ask
    // for early termination at their own threshold). What is left unseen changes a pixel by at most 1 - this times
    // the brightest shaded colour: 1e-3, a quarter of an 8-bit level.
    double opaqueAlpha = 0.999;
    // Parallel projections: shade and i-interpolate each voxel scanline once per slice and reuse it for the two
    // intermediate rows that read it. false: the per-sample path perspective views take (for tests to compare).
    bool shadeScanlinesOnce = true;
    // Those rows composite four pixels at a time where four in a row are not opaque, bit for bit what one at a time
    // gives. false: one at a time (for tests to compare).
    bool compositeFourPixels = true;
    // A parallel view sheared along one in-slice axis only (a view about the other one) takes its voxel scanlines
    // along the sheared axis, so that every intermediate row falls on one scanline and is shaded and composited in
    // one pass (factorizeView's ScanlineRule::alongOnlyShear; the first such view of an order of the axes encodes its
    // own RLE copy). false: scanlines along the axis after the principal one, cyclically (for tests to compare).
    bool scanlinesAlongShear = true;
    // A parallel view sheared along both in-slice axes takes its scanlines along the slice's longer axis
    // (ScanlineRule::alongLongerAxis; the first such view of an order of the axes encodes its own RLE copy, as above).
    // The CT head (256 x 256 x 108 voxels) at such views with principal axis y: scanlines along x (256) instead of z
    // (108), 15% fewer runs for the same voxels, the frame 1.02-1.10x faster on one thread: the composite
    // 1.01-1.05x, the warp 1.03-1.56x, its final rows then running along intermediate rows (two runs of
    // `shearwarp_profile --compare`, docs/BENCHMARKS.md). false: the cyclic order there (for tests to compare).
    bool scanlinesAlongLongerAxis = true;
    // A grey scene (every colour of the TF grey, grey lights or no shading, a grey background) composites and warps
    // luminance and opacity only, two floats a pixel instead of four, where the scanlines are shaded once: each
    // channel through the same float operations as the colour path's, so the image is that path's, bit for bit. Its
    // scanlines are shaded two voxels at a time, both voxels' luminance and opacity in one register, and composited
    // two pixels to a register. false: colour pixels (for tests to compare). Stats: extra "grey_intermediate".
    bool greyIntermediate = true;
    // That grey scene's warp, where final rows cross intermediate rows obliquely, filters and writes four final pixels
    // at a time, bit for bit what one at a time gives. false: one at a time (for tests to compare).
    bool warpFourPixels = true;
    // Parallel projections filter only the final pixels whose footprint meets the bounding box of the intermediate
    // pixels that a non-transparent voxel reached; the others see empty pixels only, and get the background, as the
    // filter would give them. The CT head's bone ramp at four views with both shears: 56-69% of the pixels the whole
    // intermediate image covers; at three of them the warp 1.22-1.42x and the frame 1.03-1.05x as fast (head-on: 91%,
    // the frame unchanged; docs/BENCHMARKS.md). false: the whole intermediate image (for tests to compare). Stats:
    // extra "warped_pixels", the final pixels filtered.
    bool warpOccupiedBox = true;
    // Composite with the kernels compiled for AVX2 where the CPU has it (GCC on x86-64): the same float operations as
    // the baseline's (SSE2), so the same image, bit for bit, in fewer instructions; the frame 1.01-1.02x as fast at
    // four views of the CT head (docs/BENCHMARKS.md). false: the baseline kernels (for tests to compare). Stats:
    // extra "avx2_kernels".
    bool avx2Kernels = true;
};

// An 8-bit RGBA target, row 0 on top, a pixel's channels in bytes r, g, b, a (little-endian in `pixels`): what a
// viewer uploads as a texture, and what VolPack writes (1 or 3 bytes a pixel). Each channel is 255 x of the Image
// the same render gives, rounded to nearest (ties to even, in float: io's writers' lround can differ by a level at a
// tie). 4 bytes a pixel against an Image's 32: the warp writes 1 MB, not 8, at 512^2.
struct Rgba8Image {
    int width = 0;
    int height = 0;
    std::vector<std::uint32_t> pixels;
};

class ShearWarpRenderer : public Renderer {
public:
    ShearWarpRenderer();
    explicit ShearWarpRenderer(ShearWarpOptions options);
    ~ShearWarpRenderer() override;

    std::string_view name() const override { return "shearwarp"; }
    Image render(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                 RenderStats& stats) override;
    // The same image, written into `image`: its storage is reused when the size matches (every pixel is written),
    // which spares an interactive caller the allocation and clearing of 32 bytes a pixel every frame.
    void renderInto(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats& stats,
                    Image& image) override;
    // The same image quantized to 8 bits, written directly by the warp (its storage reused likewise).
    void renderInto(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats& stats,
                    Rgba8Image& image);

    // The factorization of the last render.
    const ShearWarpFactorization& lastFactorization() const { return factorization_; }

    struct Intermediate;  // the intermediate image (public for the compositing code's use only)
    struct ShadeEntry;    // a colour shading table's entry (likewise)

private:
    template <class Target>
    void renderTarget(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats& stats,
                      Target& image);
    void renderReduction(const Scene& scene, const Camera& camera, const RenderSettings& settings, int threads,
                         RenderStats& stats, Image& image);

    ShearWarpOptions options_;
    std::weak_ptr<const Volume> volume_;
    ClassifiedVolume classified_;
    // One copy per order of the axes (copyFor: the principal axis, and whether i and j are swapped).
    RleVolume rle_[6];
    ShearWarpFactorization factorization_;
    std::vector<ShadeEntry> shadeTable_;
    // With grey lights (the usual white headlight) the table is two floats a normal (131 KB, in L2) instead of eight.
    std::vector<float> greyShadeTable_;
    bool greyLights_ = false;
    std::vector<double> shadeKey_;
    std::vector<float> alphaCorrection_;  // corrected / uncorrected opacity, with slopes, over [0, 1]
    double alphaCorrectionRatio_ = -1.0;
    std::unique_ptr<Intermediate> intermediate_;  // kept from frame to frame for its storage
    ValueSlices values_[6];                        // Mip, MinIp, Average: the values per order of the axes
    std::unique_ptr<ReducedImage> reduced_;
};

}  // namespace volscope
