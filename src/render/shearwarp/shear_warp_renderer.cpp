#include "render/shearwarp/shear_warp_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <type_traits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/error.h"
#include "core/classify_and_shade.h"
#include "core/optics.h"
#include "render/shearwarp/composite.h"
#include "render/shearwarp/internal/tuning.h"
#include "render/shearwarp/kernels/composite_kernels.h"
#include "render/shearwarp/parallel.h"
#include "render/shearwarp/post_classified.h"
#include "render/shearwarp/warp.h"

namespace volscope {

using namespace shearwarp;

namespace {

// Tasks per thread: the intermediate image is cut into this many bands of rows per thread, which threads take in
// turn. A band runs through all slices with its rows inner, so it reads each slice's RLE scanlines for its rows as one
// contiguous stretch; bands of a few rows would jump between slices and wait on memory at every row. One thread takes
// the whole image as one band: it has no load to balance, and each band's edge costs a scanline shaded twice and a
// setup of every slice (docs/BENCHMARKS.md, "Shear-warp tuning decisions": kBandsPerThread).
constexpr int kBandsPerThread = 4;

// Matched sampling's largest intermediate pixels per voxel: beyond 4x zoom the image's detail is the trilinear
// field's, which 4 samples a voxel already follow closely, and the intermediate image grows with its square.
constexpr double kMaxSamplingScale = 4.0;

// The warp's magnification along each intermediate axis: the length in final pixels of one intermediate pixel's step
// along u and along w (the columns of imageFromIntermediate's linear part; parallel projections).
glm::dvec2 warpMagnification(const ShearWarpFactorization& f) {
    const glm::dmat3& m = f.imageFromIntermediate;
    return glm::dvec2(std::hypot(m[0][0], m[0][1]), std::hypot(m[1][0], m[1][1])) / std::abs(m[2][2]);
}

// Whether the warp maps intermediate axis `axis` (0: u, 1: w) to one image axis alone (an orbit about the camera's
// up axis, unrolled: u to columns, w to rows) with a whole number of intermediate pixels a final pixel at `scale`
// pixels a voxel: then a phase puts every final pixel's centre on an intermediate pixel's centre
// (alignedSamplingPhase).
bool alignable(const ShearWarpFactorization& f, int axis, double scale) {
    const glm::dmat3& m = f.intermediateFromImage;  // u = m[0][0] x + m[1][0] y + m[2][0], w likewise in row 1
    const double dx = std::abs(m[0][axis] * scale), dy = std::abs(m[1][axis] * scale);
    const double along = std::max(dx, dy), across = std::min(dx, dy);
    constexpr double kExact = 1e-9;  // of a fine pixel, across the image's width
    return across <= kExact && along >= 0.5 && std::abs(along - std::round(along)) <= kExact;
}

// Matched sampling's intermediate pixels per voxel along u and w: `perFinalPixel` intermediate pixels a final pixel,
// at most kMaxSamplingScale; 1 (the slices' own) when off. Coarser than the voxels (a minified view, or an oblique
// view's sheared u axis, which spans fewer final pixels than voxels) only where the grid then sits on the final
// pixels and the warp blends nothing; elsewhere the warp's minification of the voxels' grid is the better filter.
glm::dvec2 matchedSamplingScale(const ShearWarpFactorization& f, double perFinalPixel) {
    glm::dvec2 scale(1.0);
    if (perFinalPixel <= 0.0) return scale;
    const glm::dvec2 magnification = warpMagnification(f);
    for (int axis = 0; axis < 2; ++axis) {
        const double s = perFinalPixel * magnification[axis];
        scale[axis] = s >= 1.0 || alignable(f, axis, s) ? std::min(s, kMaxSamplingScale) : 1.0;
    }
    return scale;
}

// Where the scaled intermediate image's pixel grid can sit on the final one's (alignable), the phase (in [0, 1), fine
// pixels) that puts every final pixel's centre on an intermediate pixel's centre, so that the warp's bilinear weights
// are 1 and 0 and it adds no blur: the composite's samples are then the reference's rays, sampled on the slices.
// Elsewhere 0 (the grid about pixel 0).
glm::dvec2 alignedSamplingPhase(const ShearWarpFactorization& f, const glm::dvec2& scale) {
    glm::dvec2 phase(0.0);
    for (int axis = 0; axis < 2; ++axis) {
        if (!alignable(f, axis, scale[axis])) continue;
        const double origin = f.intermediateFromImage[2][axis] * scale[axis];  // final pixel (0, 0), fine pixels
        phase[axis] = std::ceil(origin) - origin;
    }
    return phase;
}

// The factorization with its intermediate image `scale` times finer along u and w: fine (u, w) = scale (u, w) +
// phase, so that fine pixel (0, 0) is f's, moved by `phase` (alignedSamplingPhase) of a fine pixel.
ShearWarpFactorization scaledIntermediate(const ShearWarpFactorization& f, const glm::dvec2& scale,
                                          const glm::dvec2& phase) {
    ShearWarpFactorization g = f;
    const glm::dmat3 toFine(glm::dvec3(scale.x, 0, 0), glm::dvec3(0, scale.y, 0), glm::dvec3(phase, 1));
    g.intermediateFromImage = toFine * f.intermediateFromImage;
    g.imageFromIntermediate = f.imageFromIntermediate * glm::inverse(toFine);
    // The box reaches at most to (but not) f's pixel intermediateSize (its transparent border): ceil keeps all of it
    // (floor((size - 1) scale) + 1 dropped up to scale - 1 pixels at the far edge: a one-voxel volume lost a third).
    g.intermediateSize = glm::ivec2(glm::ceil(glm::dvec2(f.intermediateSize) * scale + phase));
    return g;
}

// The RLE (and value) copy for the factorization's order of the axes: two per principal axis, i and j cyclic or
// swapped.
int copyFor(const glm::ivec3& axes) {
    return 2 * axes.z + (axes.x == (axes.z + 1) % 3 ? 0 : 1);
}
int copyFor(const ShearWarpFactorization& f) {
    return copyFor(f.axes);
}

ScanlineRule scanlineRule(const Tuning& tuning) {
    return {tuning.scanlinesAlongShear, tuning.scanlinesAlongLongerAxis};
}

// The factorization of the scene's box (its crop, if any) in this view, its scanlines by `rule`.
ShearWarpFactorization factorizeScene(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                      const ScanlineRule& rule) {
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    return factorizeView(camera, scene.volume().geometry(), settings.width, settings.height, boxMin, boxMax, rule);
}

double millisecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

// Warps the composited intermediate image, of pixels P, into `image` (an Image or an Rgba8Image) over the background:
// the bilinear footprint per final pixel, or a row's run at once where the warp is separable (final rows along
// intermediate rows or columns) or, for grey pixels, four final pixels at a time (warpFourPixels). Returns how many
// final pixels were filtered.
template <class P, class Target>
std::uint64_t warpIntermediate(const ShearWarpFactorization& f, Intermediate& intermediate, const PixelBox& occupied,
                               const glm::dvec3& background, bool warpFourPixels, int threads,
                               const RenderSettings& settings, Target& image) {
    const PixelWriter write(background);
#if defined(__SSE2__)
    const GreyFourPixelWriter writeFour(write);
#endif
    // Separable warps. Where a row of the final image runs along an intermediate row (w constant along x: dx.y = 0)
    // or column (u constant: dx.x = 0, the head-on view of a volume stored head to foot), all its pixels read the same
    // pair of intermediate rows (or columns) at the same weight. The pair is lerped once per intermediate pixel the
    // row reaches, into the worker's `line`, and each final pixel does one lerp along it instead of three, and finds
    // its footprint from one coordinate. The result differs from the general footprint's by float rounding only.
    const glm::dvec3 dx = f.intermediateFromImage[0];
    const bool alongRows = !f.perspective && dx.y == 0.0;
    const bool alongColumns = !f.perspective && !alongRows && dx.x == 0.0;
    const bool separable = alongRows || alongColumns;
    const std::ptrdiff_t rowStride = intermediate.stride;
    // The bilinear footprint of intermediate pixel (u0, w0) at (fu, fw).
    const P* const origin = intermediate.row<P>(0);  // intermediate pixel (0, 0)
    // Parallel projections: the footprint kWarpPrefetchDistance pixels on is asked for, as an offset from this
    // one's: the rounded step along the row, in whole rows and pixels. It may miss the true footprint by a pixel or
    // a row (the pair of rows still covers it in the latter case), which costs a hint, not a result; and it may
    // fall outside the image, which a prefetch allows.
    const glm::dvec3 step = f.intermediateFromImage[0] * double(kWarpPrefetchDistance);
    const std::ptrdiff_t aheadBytes =
        (std::ptrdiff_t(std::lround(step.y)) * rowStride + std::ptrdiff_t(std::lround(step.x))) *
        std::ptrdiff_t(sizeof(P));
    const bool prefetch = !f.perspective;
    auto pixel = [origin, rowStride, write, aheadBytes, prefetch](int u0, int w0, float fu, float fw, auto* out) {
        const P* r0 = origin + w0 * rowStride + u0;
        const P* r1 = r0 + rowStride;
        if (prefetch) prefetchFootprintAhead(r0, aheadBytes, rowStride * std::ptrdiff_t(sizeof(P)));
#if defined(__SSE2__)
        if constexpr (std::is_same_v<P, V2>) {
            // Both rows' lerps along u in one register: (r0[0], r1[0]) to (r0[1], r1[1]) gives (top, bottom).
            const __m128 x0 = __m128(loadGreyPair(r0)), x1 = __m128(loadGreyPair(r1));
            const V4 left(_mm_movelh_ps(x0, x1)), right(_mm_movehl_ps(x1, x0));
            const V4 rows = left + splat(fu) * (right - left);  // (top, bottom)
            const V4 bottom(_mm_movehl_ps(__m128(rows), __m128(rows)));
            const __m128 p = __m128(rows + splat(fw) * (bottom - rows));  // (L, alpha) in the low half
            write(V4(_mm_shuffle_ps(p, p, _MM_SHUFFLE(1, 0, 0, 0))), out);
            return;
        }
#endif
        const P top = r0[0] + splatTo<P>(fu) * (r0[1] - r0[0]);
        const P bottom = r1[0] + splatTo<P>(fu) * (r1[1] - r1[0]);
        write(asColour(top + splatTo<P>(fw) * (bottom - top)), out);
    };
    std::vector<std::vector<P>> lines(separable ? threads : 0);
    // A row's visible run written whole: separably, or, for grey pixels elsewhere, four pixels at a time
    // (warpGreyRun); false leaves it to the per-pixel path.
    auto span = [&](int worker, int begin, int end, const glm::dvec3& h0, const FixedPointRow& r, auto* out) {
        if (!separable) {
#if defined(__SSE2__)
            if constexpr (std::is_same_v<P, V2>) {
                if (!warpFourPixels) return false;
                warpGreyRun(r, end - begin, origin, rowStride, aheadBytes, out + begin, writeFour, pixel);
                return true;
            }
#endif
            return false;
        }
        if (begin >= end) return true;
        // n: the coordinate along the line (u along rows, w along columns); m: the constant one.
        const double n0 = alongRows ? h0.x : h0.y, dn = alongRows ? dx.x : dx.y, m = alongRows ? h0.y : h0.x;
        const int m0 = floorToInt(m);
        const P fm = splatTo<P>(static_cast<float>(m - m0));
        const int first = floorToInt(n0 + double(begin) * dn), last = floorToInt(n0 + double(end - 1) * dn);
        const int lo = std::min(first, last), hi = std::max(first, last) + 1;  // the line's reach, in [-1, size]
        std::vector<P>& line = lines[worker];
        line.resize(std::size_t(alongRows ? f.intermediateSize.x : f.intermediateSize.y) + 2);
        P* t = line.data() + 1;  // t[n], n in [-1, size]
        if (alongRows) {
            const P* r0 = intermediate.row<P>(m0);
            const P* r1 = intermediate.row<P>(m0 + 1);
            for (int n = lo; n <= hi; ++n) t[n] = r0[n] + fm * (r1[n] - r0[n]);
        } else {
            const P* p = intermediate.row<P>(lo) + m0;
            for (int n = lo; n <= hi; ++n, p += rowStride) t[n] = p[0] + fm * (p[1] - p[0]);
        }
        for (int x = begin; x < end; ++x) {
            const double n = n0 + double(x) * dn;
            const int i = floorToInt(n);
            write(asColour(t[i] + splatTo<P>(static_cast<float>(n - i)) * (t[i + 1] - t[i])), out + x);
        }
        return true;
    };
    if constexpr (std::is_same_v<Target, Image>)
        return warpToImage(f, threads, settings, image, write.backgroundPixel, occupied, pixel, span);
    else
        return warpRows(f, threads, settings, image.pixels.data(), write.background8, occupied, pixel, span);
}

}  // namespace

namespace shearwarp {

// What the test hook and the 8-bit target reach inside the renderer.
class RendererAccess {
public:
    static Tuning& tuning(ShearWarpRenderer& r) { return *r.tuning_; }
    static void forgetEncodings(ShearWarpRenderer& r) {
        for (RleVolume& rle : r.rle_) rle = RleVolume{};
    }
    static void renderInto(ShearWarpRenderer& r, const Scene& scene, const Camera& camera,
                           const RenderSettings& settings, RenderStats& stats, Rgba8Image& image) {
        r.renderTarget(scene, camera, settings, stats, image);
    }
};

void renderInto(ShearWarpRenderer& renderer, const Scene& scene, const Camera& camera, const RenderSettings& settings,
                RenderStats& stats, Rgba8Image& image) {
    if (image.width != settings.width || image.height != settings.height ||
        image.pixels.size() != std::size_t(settings.width) * settings.height) {
        image.width = settings.width;
        image.height = settings.height;
        image.pixels.assign(std::size_t(settings.width) * settings.height, 0u);
    }
    RendererAccess::renderInto(renderer, scene, camera, settings, stats, image);
}

namespace testing {
void setTuning(ShearWarpRenderer& renderer, const Tuning& tuning) {
    if (tuning.maxFilledGap < 0)
        throw UsageError("shearwarp: the longest gap to fill must be 0 or more voxels, not " +
                         std::to_string(tuning.maxFilledGap));
    Tuning& current = RendererAccess::tuning(renderer);
    if (tuning.maxFilledGap != current.maxFilledGap || tuning.compactVoxels != current.compactVoxels)
        RendererAccess::forgetEncodings(renderer);
    current = tuning;
}
}  // namespace testing

}  // namespace shearwarp

// What the composite step hands the warp.
struct ShearWarpRenderer::CompositeResult {
    Counters total;
    PixelBox occupied;              // intermediate pixels outside it are empty
    bool greyIntermediate = false;  // the intermediate image holds V2 pixels
    bool avx2Kernels = false;
};

ShearWarpRenderer::ShearWarpRenderer() : ShearWarpRenderer(ShearWarpOptions{}) {}
ShearWarpRenderer::ShearWarpRenderer(ShearWarpOptions options)
    : options_(options),
      tuning_(std::make_unique<Tuning>()),
      intermediate_(std::make_unique<Intermediate>()),
      reduced_(std::make_unique<ReducedImage>()) {
    if (!(options_.opacityThreshold >= 0.0 && options_.opacityThreshold < 1.0))
        throw UsageError("shearwarp: the opacity threshold must be in [0, 1), not " +
                         std::to_string(options_.opacityThreshold));
    if (options_.intermediateSlices < 1 || options_.intermediateSlices > 16)
        throw UsageError("shearwarp: the samples per voxel slice must be 1..16, not " +
                         std::to_string(options_.intermediateSlices));
    if (!(options_.matchedSampling >= 0.0 && options_.matchedSampling <= 4.0))
        throw UsageError("shearwarp: matched sampling must be 0 (off) to 4 intermediate pixels a final pixel, not " +
                         std::to_string(options_.matchedSampling));
    if (options_.matchedSampling > 0.0 && !options_.postClassified)
        throw UsageError("shearwarp: matched sampling needs --post-classified");
    if (options_.intermediateSlices > 1 && !options_.postClassified)
        throw UsageError("shearwarp: intermediate slices (" + std::to_string(options_.intermediateSlices) +
                         " samples per slice) need --post-classified");
}
ShearWarpRenderer::~ShearWarpRenderer() = default;

Image ShearWarpRenderer::render(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                RenderStats& stats) {
    Image image;
    renderInto(scene, camera, settings, stats, image);
    return image;
}

void ShearWarpRenderer::renderInto(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                   RenderStats& stats, Image& image) {
    renderTarget(scene, camera, settings, stats, image);
}

template <class Target>
void ShearWarpRenderer::renderTarget(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                     RenderStats& stats, Target& image) {
    VS_CHECK_GT(settings.width, 0);
    VS_CHECK_GT(settings.height, 0);
    const int threads = shearwarp::resolveThreadCount(settings.threads);
    if (volume_.expired() || volume_.lock() != scene.sharedVolume()) {
        classified_.reset();
        for (ValueSlices& v : values_) v.reset();
        postClassified_.reset();
        volume_ = scene.sharedVolume();
    }
    if (settings.mode != CompositeMode::Composite) {
        if constexpr (std::is_same_v<Target, Image>) {
            renderReduction(scene, camera, settings, threads, stats, image);
        } else {
            Image full;
            renderReduction(scene, camera, settings, threads, stats, full);
            for (std::size_t n = 0; n < full.pixels.size(); ++n) image.pixels[n] = packRgba8(full.pixels[n]);
        }
        return;
    }

    if (options_.postClassified && renderPostClassified(scene, camera, settings, threads, stats, image)) return;
    const RleVolume& rle = classifyAndEncode(scene, camera, settings, threads, stats);
    const ShearWarpFactorization& f = factorization_;

    auto start = std::chrono::steady_clock::now();
    updateShadeTable(scene, camera, settings.lighting, threads);
    if (!f.perspective) updateOpacityCorrection(f.sampleSpacingMm, scene.unitDistance());
    stats.addStage("shade", millisecondsSince(start));

    start = std::chrono::steady_clock::now();
    const CompositeResult composited = composite(scene, settings, rle, threads);
    stats.addStage("composite", millisecondsSince(start));

    start = std::chrono::steady_clock::now();
    const std::uint64_t warped = warp(scene, settings, composited, threads, image);
    stats.addStage("warp", millisecondsSince(start));
    stats.extra["warped_pixels"] = double(warped);

    const Counters& total = composited.total;
    stats.raysCast += std::uint64_t(f.intermediateSize.x) * f.intermediateSize.y;
    stats.samplesTaken += total.taken;
    stats.samplesSkipped += total.transparent + total.occluded;
    stats.extra["skipped_transparent"] = double(total.transparent);
    stats.extra["skipped_occluded"] = double(total.occluded);
    stats.extra["principal_axis"] = f.principalAxis;
    stats.extra["shear_i"] = f.shearCoefficients.x;
    stats.extra["shear_j"] = f.shearCoefficients.y;
    stats.extra["intermediate_width"] = f.intermediateSize.x;
    stats.extra["intermediate_height"] = f.intermediateSize.y;
    stats.extra["rle_voxels"] = double(rle.storedVoxels());
    stats.extra["compact_voxels"] = rle.compact() ? 1.0 : 0.0;
    stats.extra["rle_shared"] = rle.borrowed() ? 1.0 : 0.0;
    stats.extra["rle_runs"] = double(rle.runCount());
    stats.extra["nontransparent_voxels"] = double(classified_.nonTransparentVoxels());
    stats.extra["grey_intermediate"] = composited.greyIntermediate ? 1.0 : 0.0;
    stats.extra["threads"] = threads;
    stats.extra["avx2_kernels"] = composited.avx2Kernels ? 1.0 : 0.0;
}

// Step 1: classification and encoding, only when something changed; the factorization of this view, and the RLE
// copy for its order of the axes.
RleVolume& ShearWarpRenderer::classifyAndEncode(const Scene& scene, const Camera& camera,
                                                const RenderSettings& settings, int threads, RenderStats& stats) {
    const auto start = std::chrono::steady_clock::now();
    const Volume& volume = scene.volume();
    const ClassifiedVolume::Stats cs =
        classified_.classify(volume, scene.tfTable(), options_.opacityThreshold, threads, tuning_->compactVoxels,
                             scene.spanMaxGradientMagnitude());
    factorization_ = factorizeScene(scene, camera, settings, scanlineRule(*tuning_));
    const std::uint64_t revision = classified_.revision();
    // The copy of `axes` and the one it shares an encoding with (RleVolume::borrow): one of the two is encoded, the
    // other borrows, so that a tilt from one principal axis to the other encodes nothing and holds no second copy.
    auto partnerOf = [&](const glm::ivec3& axes) -> RleVolume& { return rle_[copyFor(RleVolume::sharingAxes(axes))]; };
    auto ready = [&](const glm::ivec3& axes) {
        return rle_[copyFor(axes)].valid(revision) || (partnerOf(axes).encoded() && partnerOf(axes).valid(revision));
    };
    if (settings.preview && !ready(factorization_.axes)) {
        // A preview takes the other scanline order's copy of this principal axis when that one is ready: the
        // order is a speed choice (ScanlineRule), either gives the image, and a drag then encodes nothing.
        const ScanlineRule other{false, false, copyFor(factorization_) % 2 == 0};
        const ShearWarpFactorization g = factorizeScene(scene, camera, settings, other);
        if (copyFor(g) != copyFor(factorization_) && ready(g.axes)) factorization_ = g;
    }
    RleVolume& rle = rle_[copyFor(factorization_)];
    RleVolume& partner = partnerOf(factorization_.axes);
    bool changed = false;
    double encodeMs = 0.0;
    int encodedSlices = 0;
    auto encode = [&](RleVolume& copy, const glm::ivec3& axes) {
        copy.build(classified_, axes, tuning_->maxFilledGap, threads);
        encodeMs += copy.buildMs();
        encodedSlices += copy.encodedSlices();
    };
    if (!rle.valid(revision)) {
        changed = true;
        if (partner.encoded()) {
            if (!partner.valid(revision)) encode(partner, partner.axes());
            rle.borrow(partner, threads);
            encodeMs += rle.buildMs();
        } else {
            encode(rle, factorization_.axes);
        }
    }
    if (!cs.unchanged || changed) {
        const double ms = millisecondsSince(start);
        stats.addStage("classify", ms);
        if (!cs.unchanged) stats.extra["tf_change_ms"] = ms;
        stats.extra["classify_ms"] = cs.prepareMs + cs.classifyMs;
        stats.extra["encode_ms"] = encodeMs;
        stats.extra["encoded_slices"] = encodedSlices;
        std::size_t rleBytes = 0;  // only changes here
        for (const RleVolume& copy : rle_) rleBytes += copy.bytes();
        stats.extra["rle_mib"] = double(rleBytes) / double(1 << 20);
        stats.extra["reclassified_bricks"] = cs.reclassifiedBricks;
        stats.extra["kept_bricks"] = cs.keptBricks;
        stats.extra["transparent_bricks"] = cs.transparentBricks;
    }
    return rle;
}

// Step 2: the shading table, one entry per quantized normal, only when the lighting changed.
void ShearWarpRenderer::updateShadeTable(const Scene& scene, const Camera& camera, const Lighting& lighting,
                                         int threads) {
    const ShearWarpFactorization& f = factorization_;
    const Volume& volume = scene.volume();
    const glm::dmat3 worldFromView(camera.worldFromView());
    // Perspective: toward the eye from the volume's centre, or the view's backward axis when the eye is at the centre
    // (where that direction is undefined).
    const glm::dvec3 centreToEye = camera.eye() - volume.geometry().centerWorld();
    const glm::dvec3 toEye = f.perspective && glm::length(centreToEye) > 1e-9 * volume.geometry().diagonalLength()
                                 ? glm::normalize(centreToEye)
                                 : worldFromView[2];
    const Material m = lighting.scaled(scene.material);
    std::vector<double> key{double(m.shade), m.ambient, m.diffuse, m.specular, m.specularPower, toEye.x, toEye.y, toEye.z};
    struct WorldLight {
        glm::dvec3 toLight, color;
    };
    std::vector<WorldLight> lights;
    for (const Light& light : scene.lights) {
        const glm::dvec3 d = glm::normalize(light.headlight ? worldFromView * light.direction : light.direction);
        const glm::dvec3 color = lighting.scaled(light);
        lights.push_back({d, color});
        key.insert(key.end(), {d.x, d.y, d.z, color.r, color.g, color.b});
    }
    if (key == shadeKey_) return;
    greyLights_ = true;
    for (const WorldLight& l : lights) greyLights_ = greyLights_ && l.color.r == l.color.g && l.color.g == l.color.b;
    shadeTable_.resize(NormalTable::kSize);
    greyShadeTable_.resize(2 * NormalTable::kSize);
    parallelFor(threads, NormalTable::kSize, 512, [&](int n, int) {
        ShadeEntry& e = shadeTable_[n];
        if (!m.shade) {
            e.a = V4{1.0f, 1.0f, 1.0f, 1.0f};
            e.s = V4{0.0f, 0.0f, 0.0f, 0.0f};
            greyShadeTable_[2 * n] = 1.0f;
            greyShadeTable_[2 * n + 1] = 0.0f;
            return;
        }
        const glm::dvec3 normal = NormalTable::decode(n);  // zero for kZeroNormal: lit as facing the light
        glm::dvec3 a(0.0), s(0.0);
        for (const WorldLight& l : lights) {
            const glm::dvec3 lit = shadeBlinnPhong(glm::dvec3(1.0), normal, 0.0, l.toLight, toEye, l.color, m);
            const glm::dvec3 highlight = shadeBlinnPhong(glm::dvec3(0.0), normal, 0.0, l.toLight, toEye, l.color, m);
            a += lit - highlight;
            s += highlight;
        }
        e.a = V4{float(a.r), float(a.g), float(a.b), 1.0f};
        e.s = V4{float(s.r), float(s.g), float(s.b), 0.0f};
        greyShadeTable_[2 * n] = float(a.r);
        greyShadeTable_[2 * n + 1] = float(s.r);
    });
    shadeKey_ = std::move(key);
}

namespace shearwarp {

std::vector<float> opacityCorrectionTable(double spacingRatio) {
    // corrected(alpha) / alpha at alpha = e / kAlphaEntries (its limit, the ratio itself, at 0), with slopes.
    std::vector<double> value(kAlphaEntries + 1);
    value[0] = spacingRatio;
    for (int e = 1; e <= kAlphaEntries; ++e) {
        const double alpha = double(e) / kAlphaEntries;
        value[e] = opacityCorrection(alpha, spacingRatio, 1.0) / alpha;
    }
    std::vector<float> table(2 * kAlphaEntries);
    for (int e = 0; e < kAlphaEntries; ++e) {
        float v = static_cast<float>(value[e]), s = static_cast<float>(value[e + 1] - value[e]);
        // Interpolated corrected opacity over the interval, t in [0, 1]: g(t) = (e + t) / N (v + t s), a parabola;
        // its largest value is at an end or at g'(t) = 0. Above 1 (beyond a float's rounding, which the ends have
        // anyway): the interval's line scaled down to touch 1.
        const double n = kAlphaEntries;
        auto g = [&](double t) { return (e + t) / n * (double(v) + t * double(s)); };
        double peak = std::max(g(0.0), g(1.0));
        if (s < 0.0f) {
            const double t = -(double(v) + e * double(s)) / (2.0 * double(s));
            if (t > 0.0 && t < 1.0) peak = std::max(peak, g(t));
        }
        if (peak > 1.0 + kCorrectionRounding) {
            v = static_cast<float>(v / peak);
            s = static_cast<float>(s / peak);
        }
        table[2 * e] = v;
        table[2 * e + 1] = s;
    }
    return table;
}

}  // namespace shearwarp

// Step 2 (parallel projections): the table of corrected / uncorrected opacity over [0, 1] for this sample spacing
// over the unit distance (core/optics.h's opacityCorrection), only when that ratio changed.
void ShearWarpRenderer::updateOpacityCorrection(double sampleSpacingMm, double unitDistance) {
    const double ratio = sampleSpacingMm / unitDistance;
    if (ratio == alphaCorrectionRatio_) return;
    alphaCorrection_ = opacityCorrectionTable(ratio);
    alphaCorrectionRatio_ = ratio;
}

// Step 3: the slices composited front to back into the intermediate image, in bands of rows, by the kernel set
// compositeKernels picks.
ShearWarpRenderer::CompositeResult ShearWarpRenderer::composite(const Scene& scene, const RenderSettings& settings,
                                                                const RleVolume& rle, int threads) {
    const ShearWarpFactorization& f = factorization_;
    const Tuning& tuning = *tuning_;
    FrameContext c;
    c.f = &f;
    c.rle = &rle;
    c.colours = rle.compact() ? classified_.compactColours() : nullptr;
    CompositePath path;
    path.greyLights = greyLights_ || !scene.material.shade;
    c.shade = path.greyLights ? static_cast<const void*>(greyShadeTable_.data())
                              : static_cast<const void*>(shadeTable_.data());
    c.alphaCorrection = alphaCorrection_.data();
    const double unitDistance = scene.unitDistance();
    c.spacingRatio = f.sampleSpacingMm / unitDistance;
    c.exactNearOpaque = c.spacingRatio < 1.0;
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    auto permute = [&](const glm::dvec3& v) { return glm::dvec3(v[f.axes.x], v[f.axes.y], v[f.axes.z]); };
    c.boxMin = permute(boxMin);
    c.boxMax = permute(boxMax);
    c.halfSpaces = permutedHalfSpaces(f, scene.rayRegion().halfSpaces);
    c.opaqueAlpha = static_cast<float>(settings.earlyTermination ? settings.terminationAlpha : tuning.opaqueAlpha);
    c.unitDistance = unitDistance;
    c.width = f.intermediateSize.x;
    c.height = f.intermediateSize.y;
    c.fourPixels = tuning.compositeFourPixels;
    path.scanlines = !f.perspective && tuning.shadeScanlinesOnce;
    const glm::dvec3 background = scene.background;
    // Luminance and opacity only, where every colour in the frame is grey (see splatTo): the paths that shade scanlines
    // once (the per-sample path of perspective views keeps colour pixels).
    path.greyIntermediate = tuning.greyIntermediate && path.scanlines && path.greyLights &&
                            classified_.greyColours() && background.r == background.g && background.g == background.b;
    // Cleared to transparent and not opaque; the storage is kept from frame to frame (a fresh allocation of this
    // size is a fresh mapping, and its page faults cost more than the clearing).
    Intermediate& intermediate = *intermediate_;
    intermediate.stride = c.width + 2;
    // Each band clears its own rows just before compositing them (in parallel, and into the cache it is about to
    // work in); the border rows above and below are cleared here.
    intermediate.storage.resize(std::size_t(intermediate.stride) * (c.height + 2));
    intermediate.links.resize(std::size_t(c.width + 1) * c.height);
    auto clearRows = [&](int w0, int w1) {
        path.greyIntermediate ? intermediate.clearRows<V2>(w0, w1) : intermediate.clearRows<V4>(w0, w1);
    };
    clearRows(-1, 0);
    clearRows(c.height, c.height + 1);
    const CompositeKernels& kernels = compositeKernels(tuning.avx2Kernels);
    const int bands = std::clamp(threads == 1 ? 1 : kBandsPerThread * threads, 1, std::max(1, c.height));
    const int bandRows = (c.height + bands - 1) / bands;
    std::vector<Counters> counters(threads);
    parallelFor(threads, bands, 1, [&](int band, int worker) {
        const int w0 = std::min(c.height, band * bandRows), w1 = std::min(c.height, w0 + bandRows);
        clearRows(w0, w1);
        std::fill(intermediate.links.begin() + std::ptrdiff_t(w0) * (c.width + 1),
                  intermediate.links.begin() + std::ptrdiff_t(w1) * (c.width + 1), 0);
        kernels.compositeBand(c, intermediate, w0, w1, path, counters[worker]);
    });
    CompositeResult result;
    for (const Counters& n : counters) {
        result.total.taken += n.taken;
        result.total.transparent += n.transparent;
        result.total.occluded += n.occluded;
        result.total.occupied.add(n.occupied);
    }
    // The rows that shade scanlines once record what they reach; the per-sample path does not.
    result.occupied = path.scanlines && tuning.warpOccupiedBox ? result.total.occupied : wholeIntermediate(f);
    result.greyIntermediate = path.greyIntermediate;
    result.avx2Kernels = &kernels != &baselineKernels();
    return result;
}

// Step 4: the intermediate image warped into the final one, over the scene's background.
template <class Target>
std::uint64_t ShearWarpRenderer::warp(const Scene& scene, const RenderSettings& settings,
                                      const CompositeResult& composited, int threads, Target& image) {
    Intermediate& intermediate = *intermediate_;
    const bool fourPixels = tuning_->warpFourPixels;
    return composited.greyIntermediate
               ? warpIntermediate<V2>(factorization_, intermediate, composited.occupied, scene.background,
                                      fourPixels, threads, settings, image)
               : warpIntermediate<V4>(factorization_, intermediate, composited.occupied, scene.background,
                                      fourPixels, threads, settings, image);
}

// Shear-warp deluxe (post_classified.h): the values and gradients for this order of the axes (once per volume and
// order), the runs the TF can see (once per TF), the shading and opacity tables, then the composite and the same warp.
template <class Target>
bool ShearWarpRenderer::renderPostClassified(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                             int threads, RenderStats& stats, Target& image) {
    const Volume& volume = scene.volume();
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    factorization_ = factorizeScene(scene, camera, settings, scanlineRule(*tuning_));
    if (factorization_.perspective) return false;
    ShearWarpFactorization f = factorization_;  // the slices' own: one intermediate pixel a voxel
    const glm::dvec2 samplingScale = matchedSamplingScale(f, options_.matchedSampling);
    if (samplingScale != glm::dvec2(1.0)) {
        const glm::dvec2 phase = alignedSamplingPhase(f, samplingScale);
        factorization_ = scaledIntermediate(f, samplingScale, phase);  // what the warp reads
        f.translation += phase / samplingScale;  // the composite's fine pixel u at i = (u - phase) / scale - offset
    }
    auto start = std::chrono::steady_clock::now();
    if (!postClassified_) postClassified_ = std::make_unique<PostClassifiedSlices[]>(6);
    PostClassifiedSlices& slices = postClassified_[copyFor(f)];
    if (!slices.valid(&volume)) slices.build(volume, f.axes, threads);
    slices.updateRuns(scene.tfTable(), threads);
    stats.addStage("classify", millisecondsSince(start));

    start = std::chrono::steady_clock::now();
    updateShadeTable(scene, camera, settings.lighting, threads);
    const int k = options_.intermediateSlices;
    const double unitDistance = scene.unitDistance();
    updateOpacityCorrection(f.sampleSpacingMm / k, unitDistance);
    stats.addStage("shade", millisecondsSince(start));

    start = std::chrono::steady_clock::now();
    PostClassifiedFrame c;
    c.f = &f;
    c.slices = &slices;
    c.table = &scene.tfTable();
    c.shade = scene.material.shade && !greyLights_ ? shadeTable_.data() : nullptr;
    c.greyShade = scene.material.shade && greyLights_ ? reinterpret_cast<const GreyShade*>(greyShadeTable_.data())
                                                      : nullptr;
    const double maxGradient = scene.material.shade ? scene.maxGradientMagnitude() : 0.0;
    c.minGradient = maxGradient > 0.0 ? kMinGradientFraction * maxGradient : 0.0;  // as the reference
    // |g| is computed only for shading or a gradient axis of the TF: otherwise no gradient bounds the precision
    // (and an unshaded 1D scene's first frame pays no pass over the volume for its largest gradient).
    const bool gradientsMet = scene.material.shade || scene.tfTable().gradientCount > 1;
    c.floatCoordinates = floatCoordinatesSuffice(scene.tfTable(), gradientsMet ? scene.maxGradientMagnitude() : 0.0,
                                                 c.minGradient);
    c.alphaCorrection = alphaCorrection_.data();
    c.spacingRatio = f.sampleSpacingMm / k / unitDistance;
    c.endSpacingRatio = c.spacingRatio * (f.sliceCount == 1 ? k : 0.5 * k + 0.5);
    if (c.endSpacingRatio != endCorrectionRatio_) {
        endCorrection_ = opacityCorrectionTable(c.endSpacingRatio);
        endCorrectionRatio_ = c.endSpacingRatio;
    }
    c.endCorrection = endCorrection_.data();
    c.fourPixels = tuning_->compositeFourPixels;
    c.unitDistance = unitDistance;
    c.intermediateSlices = k;
    c.samplingScale = samplingScale;
    c.width = factorization_.intermediateSize.x;
    auto permute = [&](const glm::dvec3& v) { return glm::dvec3(v[f.axes.x], v[f.axes.y], v[f.axes.z]); };
    c.boxMin = permute(boxMin);
    c.boxMax = permute(boxMax);
    c.halfSpaces = permutedHalfSpaces(f, scene.rayRegion().halfSpaces);
    c.opaqueAlpha = static_cast<float>(settings.earlyTermination ? settings.terminationAlpha : tuning_->opaqueAlpha);
    Intermediate& intermediate = *intermediate_;
    const glm::ivec2 size = factorization_.intermediateSize;
    const int height = size.y;
    intermediate.stride = size.x + 2;
    intermediate.storage.resize(std::size_t(intermediate.stride) * (height + 2));
    intermediate.links.resize(std::size_t(size.x + 1) * height);
    intermediate.clearRows<V4>(-1, 0);
    intermediate.clearRows<V4>(height, height + 1);
    const int bands = std::clamp(threads == 1 ? 1 : kBandsPerThread * threads, 1, std::max(1, height));
    const int bandRows = (height + bands - 1) / bands;
    std::vector<Counters> counters(threads);
    const CompositeKernels& kernels = compositeKernels(tuning_->avx2Kernels);
    parallelFor(threads, bands, 1, [&](int band, int worker) {
        const int w0 = std::min(height, band * bandRows), w1 = std::min(height, w0 + bandRows);
        intermediate.clearRows<V4>(w0, w1);
        std::fill(intermediate.links.begin() + std::ptrdiff_t(w0) * (size.x + 1),
                  intermediate.links.begin() + std::ptrdiff_t(w1) * (size.x + 1), 0);
        kernels.compositePostClassified(c, intermediate, w0, w1, counters[worker]);
    });
    CompositeResult composited;
    for (const Counters& n : counters) {
        composited.total.taken += n.taken;
        composited.total.transparent += n.transparent;
        composited.total.occluded += n.occluded;
        composited.total.occupied.add(n.occupied);
    }
    composited.occupied = tuning_->warpOccupiedBox ? composited.total.occupied : wholeIntermediate(factorization_);
    stats.addStage("composite", millisecondsSince(start));

    start = std::chrono::steady_clock::now();
    stats.extra["warped_pixels"] = double(warp(scene, settings, composited, threads, image));
    stats.addStage("warp", millisecondsSince(start));
    stats.raysCast += std::uint64_t(size.x) * height;
    stats.samplesTaken += composited.total.taken;
    stats.samplesSkipped += composited.total.transparent + composited.total.occluded;
    stats.extra["post_classified"] = 1.0;
    stats.extra["skipped_transparent"] = double(composited.total.transparent);
    stats.extra["skipped_occluded"] = double(composited.total.occluded);
    stats.extra["intermediate_slices"] = k;
    stats.extra["principal_axis"] = f.principalAxis;
    stats.extra["sampling_scale"] = std::max(samplingScale.x, samplingScale.y);
    stats.extra["intermediate_width"] = size.x;
    stats.extra["intermediate_height"] = height;
    stats.extra["threads"] = threads;
    return true;
}

// Mip, MinIp and Average (value_projection.h): the slices' values reduced per intermediate pixel, warped, and the
// reduced value classified per final pixel at zero gradient, premultiplied and over the background, as the reference
// does. At the box's edge the warp's footprint is partly uncovered: the value is the mean over the covered corners
// and the classified opacity is scaled by the covered fraction (the same edge the composite warp draws).
void ShearWarpRenderer::renderReduction(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                        int threads, RenderStats& stats, Image& image) {
    const Volume& volume = scene.volume();
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    factorization_ = factorizeScene(scene, camera, settings, scanlineRule(*tuning_));
    const ShearWarpFactorization& f = factorization_;
    auto start = std::chrono::steady_clock::now();
    ValueSlices& values = values_[copyFor(f)];
    if (!values.valid(&volume)) {
        values.build(volume, f.axes, threads);
        stats.addStage("resample", millisecondsSince(start));  // the permuted copy, once per volume and axis
    }

    start = std::chrono::steady_clock::now();
    auto permute = [&](const glm::dvec3& v) { return glm::dvec3(v[f.axes.x], v[f.axes.y], v[f.axes.z]); };
    ReducedImage& reduced = *reduced_;
    const std::uint64_t samples =
        reduceSlices(f, values, settings.mode, permute(boxMin), permute(boxMax),
                     permutedHalfSpaces(f, scene.rayRegion().halfSpaces), threads, reduced);
    stats.addStage("reduce", millisecondsSince(start));

    start = std::chrono::steady_clock::now();
    const glm::dvec3 background = scene.background;
    const glm::dvec4 missed(background, 0.0);
    const TfTable& table = scene.tfTable();
    const std::size_t stride = std::size_t(reduced.stride);
    warpToImage(f, threads, settings, image, missed, wholeIntermediate(f),
                [&](int u0, int w0, float fu, float fw, glm::dvec4* out) {
        const std::size_t e = std::size_t(w0 + 1) * stride + std::size_t(u0 + 1);
        const std::size_t corner[4] = {e, e + 1, e + stride, e + stride + 1};
        const double weight[4] = {(1.0 - fu) * (1.0 - fw), double(fu) * (1.0 - fw), (1.0 - fu) * double(fw),
                                  double(fu) * fw};
        double covered = 0.0, value = 0.0;
        int corners = 0;
        for (int n = 0; n < 4; ++n)
            if (reduced.coverage[corner[n]] > 0.0f) {
                covered += weight[n];
                value += weight[n] * reduced.value[corner[n]];
                ++corners;
            }
        if (!(covered > 0.0)) {
            streamStore(out, missed);
            return;
        }
        if (corners == 4) {  // inside: full coverage, and the lerp form (equal corners give exactly their value)
            const float* v = reduced.value.data();
            const double top = v[e] + fu * (double(v[e + 1]) - v[e]);
            const double bottom = v[e + stride] + fu * (double(v[e + stride + 1]) - v[e + stride]);
            value = top + fw * (bottom - top);
            covered = 1.0;
        } else {
            value /= covered;
        }
        const glm::dvec4 classified = table.lookup(value, 0.0);
        FrontToBack accumulated;
        accumulated.add(premultiply(glm::dvec3(classified), classified.a * covered));
        streamStore(out, glm::dvec4(accumulated.over(background), accumulated.alpha));
    });
    stats.addStage("warp", millisecondsSince(start));

    stats.raysCast += std::uint64_t(reduced.width) * reduced.height;
    stats.samplesTaken += samples;
    stats.extra["principal_axis"] = f.principalAxis;
    stats.extra["shear_i"] = f.shearCoefficients.x;
    stats.extra["shear_j"] = f.shearCoefficients.y;
    stats.extra["intermediate_width"] = reduced.width;
    stats.extra["intermediate_height"] = reduced.height;
    stats.extra["threads"] = threads;
}

}  // namespace volscope
