// Software shear-warp volume rendering after Lacroute & Levoy, "Fast Volume Rendering Using a Shear-Warp
// Factorization of the Viewing Transformation", SIGGRAPH 1994.
//
// Per frame:
// 1. Factorize the view (shear_warp_factorization.h): principal axis, shear (and perspective scale) per slice, 2D warp.
// 2. Classify only if the transfer function's table changed (rle_volume.h: bricks whose opacity range is zero are
//    skipped, bricks whose table entries did not change are kept), and run-length encode the copy for this
//    order of the axes if it is out of date (only its slices through bricks that changed). A camera move never
//    reclassifies; it encodes each copy at most once per classification. The copies of (a, b, c) and (a, c, b) share
//    one encoding (RleVolume::borrow, after Sweeney & Mueller 2002): the second of them only points at the first's
//    scanlines.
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
// only, as VolPack's grey pixels do (internal/tuning.h, Tuning::greyIntermediate): the colour path's image, bit for
// bit.
//
// Where each step is, in the order renderTarget calls them: the readable path is shear_warp_factorization.cpp (1),
// rle_volume.cpp (2), composite.h's compositeSample with composite_per_sample.inl (3, sample by sample) and warp.h
// (4). The fast compositing kernels of parallel projections (kernels/composite_kernels.inl) are compiled once per
// instruction set behind one interface (kernels/composite_kernels.h); each speed-up has a switch in
// internal/tuning.h, through which the tests hold it to the plain path.
//
// Differences from the reference ray caster, all inherent to the method: voxels are classified and shaded before
// interpolation (pre-classification); samples sit on slice planes, one per slice (so the number of samples along a
// chord is quantized, see the tests); the final image is resampled from an intermediate image at about the
// volume's resolution; normals are quantized (about 0.7 degrees); in perspective, specular highlights use the
// direction to the volume's centre.
//
// ShearWarpOptions::postClassified (post_classified.h, Sweeney & Mueller 2002's shear-warp deluxe) takes away the
// first three for parallel projections: samples interpolated from values and gradients, classified and shaded
// after, k of them per voxel slice, and on zoom (matchedSampling) an intermediate image at the final one's
// resolution. It is slower by the samples it takes (docs/BENCHMARKS.md, "Shear-warp deluxe").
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
// skipped_occluded, rle_voxels, rle_runs, compact_voxels (1: the encoding's voxels are CompactVoxel), rle_shared (1:
// this view's copy borrows another's encoding), rle_mib (what every copy holds, where encode_ms is given),
// nontransparent_voxels, grey_intermediate, reclassified_bricks, kept_bricks, transparent_bricks, classify_ms,
// encode_ms, encoded_slices, and tf_change_ms when this render followed a transfer-function change).
#pragma once

#include <memory>
#include <string_view>
#include <vector>

#include "render/renderer.h"
#include "render/shearwarp/rle_volume.h"
#include "render/shearwarp/shear_warp_factorization.h"
#include "render/shearwarp/value_projection.h"

namespace volscope {

namespace shearwarp {
struct Tuning;        // internal/tuning.h: the speed-ups' switches, for tests and benchmarks
struct Rgba8Image;    // internal/tuning.h: the 8-bit target of the VolPack comparison
struct Intermediate;  // composite.h
struct ShadeEntry;    // composite.h
struct PixelBox;      // composite.h
class PostClassifiedSlices;  // post_classified.h
class RendererAccess;
}  // namespace shearwarp

struct ShearWarpOptions {
    // Voxels with opacity (per unitDistance) at or below this are transparent: not stored, never sampled. 0 skips
    // only voxels that cannot contribute at all. In [0, 1) (the constructor throws UsageError otherwise); the CLI's
    // `render --opacity-threshold`.
    double opacityThreshold = 0.0;
    // Shear-warp deluxe (post_classified.h, Sweeney & Mueller 2002): samples interpolated from values and gradients,
    // then classified and shaded, instead of interpolated from classified voxels; parallel projections (a perspective
    // frame keeps the pre-classified path). The CLI's `render --post-classified`.
    bool postClassified = false;
    // Samples per voxel slice on the post-classified path (k - 1 intermediate slices between each pair), in [1, 16];
    // more than 1 needs postClassified (the constructor throws UsageError otherwise). `render --intermediate-slices`.
    int intermediateSlices = 1;
    // Matched sampling (post-classified only): where the warp would magnify the intermediate image, make it at this
    // many intermediate pixels per final pixel instead (1: the final image's resolution; 2: twice it, which the warp
    // then minifies), at most 4 intermediate pixels a voxel. On a view about the camera's up axis a whole number puts
    // the intermediate pixels on the final ones (the warp blends nothing), coarser than the voxels too where the
    // view is minified. 0: off. In [0, 4]; `render --matched-sampling`.
    double matchedSampling = 0.0;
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

    // The factorization of the last render.
    const ShearWarpFactorization& lastFactorization() const { return factorization_; }

private:
    friend class shearwarp::RendererAccess;  // the test hook and the 8-bit target (internal/tuning.h)
    struct CompositeResult;

    template <class Target>
    void renderTarget(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats& stats,
                      Target& image);
    // The steps of a composite frame, in order.
    RleVolume& classifyAndEncode(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                 int threads, RenderStats& stats);
    void updateShadeTable(const Scene& scene, const Camera& camera, const Lighting& lighting, int threads);
    void updateOpacityCorrection(double sampleSpacingMm, double unitDistance);
    CompositeResult composite(const Scene& scene, const RenderSettings& settings, const RleVolume& rle, int threads);
    template <class Target>
    std::uint64_t warp(const Scene& scene, const RenderSettings& settings, const CompositeResult& composited,
                       int threads, Target& image);
    // The post-classified frame (post_classified.h); false when this view takes the pre-classified path.
    template <class Target>
    bool renderPostClassified(const Scene& scene, const Camera& camera, const RenderSettings& settings, int threads,
                              RenderStats& stats, Target& image);
    void renderReduction(const Scene& scene, const Camera& camera, const RenderSettings& settings, int threads,
                         RenderStats& stats, Image& image);

    ShearWarpOptions options_;
    std::unique_ptr<shearwarp::Tuning> tuning_;
    std::weak_ptr<const Volume> volume_;
    ClassifiedVolume classified_;
    // One copy per order of the axes (copyFor: the principal axis, and whether i and j are swapped).
    RleVolume rle_[6];
    ShearWarpFactorization factorization_;
    std::vector<shearwarp::ShadeEntry> shadeTable_;
    // With grey lights (the usual white headlight) the table is two floats a normal instead of eight.
    std::vector<float> greyShadeTable_;
    bool greyLights_ = false;
    std::vector<double> shadeKey_;
    std::vector<float> alphaCorrection_;  // corrected / uncorrected opacity, with slopes, over [0, 1]
    double alphaCorrectionRatio_ = -1.0;
    std::vector<float> endCorrection_;  // the same for the deluxe's first and last slices (PostClassifiedFrame)
    double endCorrectionRatio_ = -1.0;
    std::unique_ptr<shearwarp::Intermediate> intermediate_;  // kept from frame to frame for its storage
    ValueSlices values_[6];                                   // Mip, MinIp, Average: the values per order of the axes
    std::unique_ptr<ReducedImage> reduced_;
    std::unique_ptr<shearwarp::PostClassifiedSlices[]> postClassified_;  // per order of the axes, made when first used
};

}  // namespace volscope
