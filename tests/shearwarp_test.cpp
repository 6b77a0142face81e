// The shear-warp renderer (Lacroute & Levoy 1994) against answers computed here and against the reference ray caster:
// the factorization multiplies back to the view matrix and its warp is 2D; a uniform box matches Beer-Lambert within
// the error of sampling on slice planes; the image is continuous across the principal-axis switch; Marschner-Lobb and
// the CT head match the reference within measured RMSEs; the image does not depend on the thread count; an empty TF
// gives the background; a TF change reclassifies only what it must, and a camera move reclassifies nothing. MIP,
// MinIP and average: exact for a linear field, within measured RMSEs of the reference on ML (with a TF under which a
// ray's maximum can be transparent), bit-identical across thread counts.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <random>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include "core/camera.h"
#include "core/error.h"
#include "core/generators.h"
#include "core/image.h"
#include "core/optics.h"
#include "core/sampling.h"
#include "core/scene.h"
#include "core/voxel_grid.h"
#include "io/image_io.h"
#include "io/preset_io.h"
#include "io/volume_reader.h"
#include "render/reference/reference_renderer.h"
#include "render/shearwarp/composite.h"
#include "render/shearwarp/internal/tuning.h"
#include "render/shearwarp/post_classified.h"
#include "render/shearwarp/rle_volume.h"
#include "render/shearwarp/shear_warp_renderer.h"
#include "test_scenes.h"

namespace volscope {
namespace {

using namespace test;

// --- Helpers --------------------------------------------------------------------------------------------------

using shearwarp::Rgba8Image;
using shearwarp::Tuning;

// A shear-warp renderer with `tuning`, set through the test hook, to hold a fast path to the plain one.
struct TunedShearWarp : ShearWarpRenderer {
    explicit TunedShearWarp(const Tuning& tuning = {}) {
        shearwarp::testing::setTuning(*this, tuning);
    }
};

Image renderWith(Renderer& renderer, const Scene& scene, const Camera& camera, const RenderSettings& settings,
                 RenderStats* statsOut = nullptr) {
    RenderStats stats;
    Image image = renderer.render(scene, camera, settings, stats);
    if (statsOut) *statsOut = stats;
    return image;
}

Image shearWarp(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats* stats = nullptr) {
    ShearWarpRenderer renderer;
    return renderWith(renderer, scene, camera, settings, stats);
}

Image reference(const Scene& scene, const Camera& camera, const RenderSettings& settings) {
    ReferenceRenderer renderer;
    return renderWith(renderer, scene, camera, settings);
}

std::string describe(const ImageDifference& d) {
    char text[160];
    std::snprintf(text, sizeof text, "RMSE %.5f, PSNR %.2f dB, max %.4f, SSIM %.4f", d.rmse, d.psnr, d.maxAbs, d.ssim);
    return text;
}

// Where test images go, to be looked at: <build>/shearwarp_test_images (the working directory of ctest).
std::filesystem::path imageDirectory() {
    std::filesystem::path dir = std::filesystem::current_path() / "shearwarp_test_images";
    std::filesystem::create_directories(dir);
    return dir;
}

double maxAbsEntry(const glm::dmat4& m) {
    double x = 0.0;
    for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) x = std::max(x, std::abs(m[c][r]));
    return x;
}

// --- The factorization ----------------------------------------------------------------------------------------

TEST(ShearWarpFactorization, MultipliesBackToTheViewMatrixForRandomViews) {
    std::mt19937 rng(6);
    std::uniform_real_distribution<double> angle(-180.0, 180.0), unit(0.0, 1.0);
    int perspectiveViews = 0, axesSeen[3] = {0, 0, 0}, swappedForLength = 0;
    double worstProduct = 0.0, worstKColumn = 0.0, worstRay = 0.0;
    for (int trial = 0; trial < 400; ++trial) {
        VolumeGeometry g;
        g.dims = glm::ivec3(5 + int(unit(rng) * 60), 5 + int(unit(rng) * 60), 5 + int(unit(rng) * 60));
        g.spacing = glm::dvec3(0.5 + unit(rng), 0.5 + unit(rng), 0.5 + 2.0 * unit(rng));
        g.origin = glm::dvec3(angle(rng), angle(rng), angle(rng));
        g.direction = rotationMatrix({unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5 + 1e-3}, angle(rng));
        const Projection projection = trial % 2 ? Projection::Perspective : Projection::Orthographic;
        const double azimuth = angle(rng);  // drawn in this order: the views are the seed's
        Camera camera = orbitCamera(g, azimuth, 0.5 * angle(rng), projection);
        camera.rollDegrees = angle(rng);
        camera.zoom = 0.5 + 2.0 * unit(rng);
        const int width = 16 + int(unit(rng) * 300), height = 16 + int(unit(rng) * 300);
        const ShearWarpFactorization f =
            factorizeView(camera, g, width, height, g.boxMinIndex(), g.boxMaxIndex());
        SCOPED_TRACE(testing::Message() << "trial " << trial);
        perspectiveViews += f.perspective;
        ++axesSeen[f.principalAxis];

        // M_view = M_warp * M_shear * P.
        const glm::dmat4 product = f.warp * f.shear * f.permutation;
        const double scale = maxAbsEntry(f.imageFromIndex);
        const double productError = maxAbsEntry(product - f.imageFromIndex) / scale;
        EXPECT_LT(productError, 1e-9);
        worstProduct = std::max(worstProduct, productError);
        // The warp is 2D: the k column of its X, Y and W rows is zero.
        const double warpScale = maxAbsEntry(f.warp);
        for (int row : {0, 1, 3}) {
            const double kEntry = std::abs(f.warp[2][row]) / warpScale;
            EXPECT_LT(kEntry, 1e-9) << "row " << row;
            worstKColumn = std::max(worstKColumn, kEntry);
        }
        // P is a permutation that puts the principal axis last; the principal axis is the one the viewing direction
        // is most parallel to in index space; parallel shears are at most 1.
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) EXPECT_EQ(f.permutation[c][r], c == f.axes[r] ? 1.0 : 0.0);
        EXPECT_EQ(f.axes.z, f.principalAxis);
        // Scanlines (i) run along the only shear, or with both shears along the slice's longer axis (cyclic on a
        // tie); perspective views keep the cyclic order.
        const bool cyclic = f.axes.x == (f.principalAxis + 1) % 3;
        const bool shearI = f.shearCoefficients.x != 0.0, shearJ = f.shearCoefficients.y != 0.0;
        if (f.perspective || (!shearI && !shearJ)) EXPECT_TRUE(cyclic);
        else if (shearI != shearJ) EXPECT_TRUE(shearI);
        else if (g.dims[f.axes.x] == g.dims[f.axes.y]) EXPECT_TRUE(cyclic);
        else EXPECT_GT(g.dims[f.axes.x], g.dims[f.axes.y]);
        swappedForLength += !f.perspective && shearI && shearJ && !cyclic;
        if (!f.perspective) {
            EXPECT_LE(std::abs(f.shearCoefficients.x), 1.0 + 1e-12);
            EXPECT_LE(std::abs(f.shearCoefficients.y), 1.0 + 1e-12);
            EXPECT_NEAR(f.sampleSpacingMm,
                        glm::length(f.worldFromObject * glm::dvec3(-f.shearCoefficients, 1.0)), 1e-12);
        }
        // M_view agrees with the camera's own rays: points along the ray through pixel (x, y) land on (x, y).
        const glm::dmat4 indexFromWorld = g.indexFromWorld();
        for (int n = 0; n < 3; ++n) {
            const double x = unit(rng) * width, y = unit(rng) * height;
            const Ray ray = camera.rayThroughPixel(x, y, width, height);
            for (double t : {0.3 * camera.distance, camera.distance, 1.7 * camera.distance}) {
                const glm::dvec4 index = indexFromWorld * glm::dvec4(ray.at(t), 1.0);
                const glm::dvec4 image = f.imageFromIndex * index;
                const double error = std::max(std::abs(image.x / image.w - x), std::abs(image.y / image.w - y));
                EXPECT_LT(error, 1e-9 * (width + height));
                worstRay = std::max(worstRay, error);
            }
        }
        // Slices are composited front to back: the first slice is nearer the eye than the last.
        if (f.sliceCount > 1) {
            const glm::dvec3 eyeIndex = glm::dvec3(indexFromWorld * glm::dvec4(camera.eye(), 1.0));
            const double eyeK = eyeIndex[f.principalAxis];
            const int last = f.firstSlice + (f.sliceCount - 1) * f.sliceStep;
            if (f.perspective) {
                EXPECT_LT(std::abs(f.firstSlice - eyeK), std::abs(last - eyeK));
            } else {
                const glm::dvec3 forward =
                    glm::dvec3(indexFromWorld * (camera.worldFromView() * glm::dvec4(0, 0, -1, 0)));
                EXPECT_GT(forward[f.principalAxis] * f.sliceStep, 0.0);
            }
        }
    }
    std::printf("factorization, 400 views: worst |M_warp M_shear P - M_view| %.2e, worst warp k column %.2e, worst "
                "ray-to-pixel error %.2e px; axes x/y/z %d/%d/%d; %d perspective\n",
                worstProduct, worstKColumn, worstRay, axesSeen[0], axesSeen[1], axesSeen[2], perspectiveViews);
    EXPECT_GT(axesSeen[0] * axesSeen[1] * axesSeen[2], 0) << "every principal axis should occur";
    EXPECT_GT(swappedForLength, 0) << "some views should swap i and j for the longer scanlines";
}

// --- Beer-Lambert through a uniform box -----------------------------------------------------------------------
//
// The method's known error. Every slice sample of a uniform box is exact (values clamp to the edge voxels, so the
// bilinear interpolation of a constant is that constant). Along the ray of an intermediate pixel the box occupies
// k in [k_a, k_b] (continuous), L = (k_b - k_a) * Delta mm, Delta the spacing between slices along that ray; the
// samples are the slices k in [k_a, k_b] (integers), N of them, so |N - (k_b - k_a)| <= 1: the optical depth is off by
// at most one slice. With T = (1 - alpha)^(L / unit), |T_sampled - T| <= alpha_Delta = opacityCorrection(alpha,
// Delta, unit), and each channel of the pixel, A * colour + (1 - A) * background, is off by at most
// alpha_Delta * |colour - background|. The final pixel is a bilinear mix of four intermediate pixels, each with its own
// ray: it lies between the smallest and largest of their exact values, widened by that bound. Pixels at the
// silhouette mix rays inside and outside the box; this is what the warp does and the bound follows it.
void expectUniformBox(const VolumeGeometry& g) {
    constexpr double kAlpha = 0.25;
    const glm::dvec3 kColor(0.5, 0.25, 0.75), kBackground(0.2, 0.4, 0.1);
    auto volume = makeFloatVolume(g, [](int, int, int) { return 7.0; });
    Scene scene(volume, constantTf(kAlpha, kColor));
    const double unitDistance = scene.unitDistance();  // 1 mm: the TF states none
    scene.material.shade = false;
    scene.background = kBackground;
    const CameraCase cases[] = {
        {Projection::Orthographic, 0, 0, 0, 1},     {Projection::Orthographic, 90, 0, 0, 1},
        {Projection::Orthographic, 0, 90, 0, 1},    {Projection::Orthographic, 45, 0, 0, 1},
        {Projection::Orthographic, 37, -23, 11, 1}, {Projection::Perspective, 0, 0, 0, 1},
        {Projection::Perspective, 45, 45, 0, 1},    {Projection::Perspective, -71, 33, 17, 1},
        {Projection::Perspective, 20, 10, 0, 0.15},  // close: strong perspective scaling
        {Projection::Perspective, 20, 10, 0, 0.05},  // the eye inside the box
    };
    const glm::dmat4 worldFromIndex = g.worldFromIndex();
    double worstRatio = 0.0;
    for (const CameraCase& cc : cases) {
        const Camera camera = cameraFor(g, cc);
        RenderSettings settings;
        settings.width = 40;
        settings.height = 32;
        settings.threads = 2;
        ShearWarpRenderer renderer;
        const Image image = renderWith(renderer, scene, camera, settings);
        const ShearWarpFactorization& f = renderer.lastFactorization();
        SCOPED_TRACE(testing::Message() << "camera az " << cc.azimuth << " el " << cc.elevation << " proj "
                                        << int(cc.projection) << " axis " << f.principalAxis);
        const glm::dvec3 eyeIndex = glm::dvec3(g.indexFromWorld() * glm::dvec4(camera.eye(), 1.0));

        // Pixel value, bound and whether it hits, for the ray of intermediate pixel (u, w).
        struct RayValue {
            glm::dvec4 exact;
            double bound;
        };
        auto intermediateRay = [&](int u, int w) -> RayValue {
            const RayValue miss{glm::dvec4(kBackground, 0.0), 0.0};
            if (u < 0 || w < 0 || u >= f.intermediateSize.x || w >= f.intermediateSize.y) return miss;
            // Two points of the ray: where it crosses slices k0 and k0 + 1, in (i, j, k), then in index space.
            auto pointAt = [&](double k) {
                const double scale = f.sliceScale(int(k));
                const glm::dvec2 offset = f.sliceOffset(int(k));
                const glm::dvec3 object((u - offset.x) / scale, (w - offset.y) / scale, k);
                glm::dvec3 index;
                for (int a = 0; a < 3; ++a) index[f.axes[a]] = object[a];
                return index;
            };
            const int k0 = f.firstSlice;
            const glm::dvec3 p0 = pointAt(k0), p1 = pointAt(k0 + f.sliceStep);
            const glm::dvec3 perSlice = p1 - p0;  // index units per slice along the ray
            const double delta = glm::length(glm::dvec3(worldFromIndex * glm::dvec4(perSlice, 0.0)));
            Ray ray;  // t in slices
            ray.origin = p0;
            ray.direction = perSlice;
            double tMin = -std::numeric_limits<double>::infinity();
            if (f.perspective) {
                // The eye's parameter along this ray (the ray passes through it).
                const int a = f.principalAxis;
                tMin = (eyeIndex[a] - p0[a]) / perSlice[a];
            }
            const std::optional<RaySegment> s = intersectBox(ray, g.boxMinIndex(), g.boxMaxIndex(), tMin);
            if (!s) return miss;
            const double length = s->length() * delta;
            const double a = opacityCorrection(kAlpha, length, unitDistance);
            const double bound = opacityCorrection(kAlpha, delta, unitDistance);
            return {glm::dvec4(a * kColor + (1.0 - a) * kBackground, a), bound};
        };

        int hits = 0;
        for (int y = 0; y < settings.height; ++y)
            for (int x = 0; x < settings.width; ++x) {
                const glm::dvec3 h = f.intermediateFromImage * glm::dvec3(x, y, 1.0);
                const double u = h.x / h.z, w = h.y / h.z;
                const int u0 = int(std::floor(u)), w0 = int(std::floor(w));
                const double fu = u - u0, fw = w - w0;
                glm::dvec4 lo(1e9), hi(-1e9);
                double bound = 0.0;
                for (int dw = 0; dw < 2; ++dw)
                    for (int du = 0; du < 2; ++du) {
                        const double weight = (du ? fu : 1.0 - fu) * (dw ? fw : 1.0 - fw);
                        if (weight <= 0.0) continue;
                        const RayValue r = intermediateRay(u0 + du, w0 + dw);
                        lo = glm::min(lo, r.exact);
                        hi = glm::max(hi, r.exact);
                        bound = std::max(bound, r.bound);
                    }
                const glm::dvec4 p = image.at(x, y);
                if (p.a > 0.0) ++hits;
                SCOPED_TRACE(testing::Message() << "pixel " << x << "," << y);
                // 1e-4: classified colours are stored in 16 bits and composited in float.
                for (int c = 0; c < 4; ++c) {
                    const double channelBound =
                        bound * (c < 3 ? std::abs(kColor[c] - kBackground[c]) : 1.0) + 1e-4;
                    EXPECT_GE(p[c], lo[c] - channelBound) << "channel " << c;
                    EXPECT_LE(p[c], hi[c] + channelBound) << "channel " << c;
                    const double outside = std::max(lo[c] - p[c], p[c] - hi[c]);
                    if (bound > 0.0 && c == 3) worstRatio = std::max(worstRatio, outside / bound);
                }
            }
        EXPECT_GT(hits, settings.width * settings.height / 8) << "the box should fill part of the view";
    }
    std::printf("uniform box: worst alpha error beyond the neighbours' exact range, as a fraction of one slice's "
                "opacity: %.3f\n",
                worstRatio);
}

TEST(ShearWarpRenderer, UniformBoxMatchesBeerLambertWithinOneSlice) {
    VolumeGeometry g;
    g.dims = {7, 5, 9};
    g.spacing = {1.0, 0.7, 1.3};
    g.origin = {3.0, -2.0, 10.0};
    expectUniformBox(g);
}

TEST(ShearWarpRenderer, UniformBoxMatchesBeerLambertWithinOneSliceRotated) {
    VolumeGeometry g;
    g.dims = {7, 5, 9};
    g.spacing = {1.0, 0.7, 1.3};
    g.origin = {-4.0, 6.0, 1.5};
    g.direction = rotationMatrix({1.0, 2.0, 3.0}, 40.0);
    expectUniformBox(g);
}

TEST(ShearWarpComposite, CompositeSampleIsFrontToBackUnderWithCorrectedOpacity) {
    // compositeSample (composite.h) is the compositing rule the per-sample path calls and the kernels' four-wide forms
    // are held to (FourPixelCompositingIsOnePixelAtATime): each sample's premultiplied colour scaled to its opacity
    // corrected for the slice spacing (core/optics.h's opacityCorrection), composited under the pixel as FrontToBack
    // does. In float, within a few ulps of the double accumulation; a grey pixel's channels are a colour pixel's, bit
    // for bit; and a sample of zero opacity (zero in every channel) leaves the pixel exactly as it was, whatever the
    // ratio, which the kernels rely on to composite without a branch.
    using shearwarp::V2;
    using shearwarp::V4;
    const double spacing = 1.7, unitDistance = 1.2;
    struct Sample {
        glm::dvec3 rgb;
        double alpha;
    };
    const Sample samples[] = {{{0.9, 0.2, 0.1}, 0.3}, {{0.1, 0.8, 0.4}, 0.55}, {{0.5, 0.5, 0.5}, 0.0},
                              {{0.3, 0.6, 0.9}, 0.97}, {{1.0, 1.0, 1.0}, 0.02}};
    V4 pixel = shearwarp::splat(0.0f);
    V2 grey{0.0f, 0.0f};
    FrontToBack expected;
    for (const Sample& s : samples) {
        const V4 premultiplied{float(s.rgb.r * s.alpha), float(s.rgb.g * s.alpha), float(s.rgb.b * s.alpha),
                               float(s.alpha)};
        const double corrected = opacityCorrection(float(s.alpha), spacing, unitDistance);
        // The readable path's ratio (composite_per_sample.inl); for a transparent sample, the table's limit at 0.
        const float ratio = s.alpha > 0.0 ? float(corrected / float(s.alpha)) : float(spacing / unitDistance);
        const V4 before = pixel;
        shearwarp::compositeSample(pixel, premultiplied, ratio);
        shearwarp::compositeSample(grey, V2{premultiplied[0], premultiplied[3]}, ratio);
        if (s.alpha > 0.0) {
            const glm::dvec3 rgb = glm::dvec3(premultiplied[0], premultiplied[1], premultiplied[2]) / double(s.alpha);
            expected.add(premultiply(rgb, corrected));
        } else {
            for (int ch = 0; ch < 4; ++ch) EXPECT_EQ(pixel[ch], before[ch]);
        }
        EXPECT_EQ(grey[0], pixel[0]);
        EXPECT_EQ(grey[1], pixel[3]);
        for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(pixel[ch], expected.color[ch], 1e-6) << "channel " << ch;
        EXPECT_NEAR(pixel[3], expected.alpha, 1e-6);
    }
    EXPECT_GT(pixel[3], 0.9f);
}

TEST(ShearWarpRenderer, OpacityCorrectionIsExactForNearlyOpaqueSamples) {
    // The per-sample correction alpha' = 1 - (1 - alpha)^d (d: the sample spacing over the TF's unit distance) comes
    // from a table for parallel views. Where d < 1 it has a cusp at alpha = 1 that linear interpolation misses (by
    // 3% at d = 0.3 and alpha in [0.99, 1)), so those samples are corrected exactly. A slab two voxels thick, seen
    // head-on through both slices, with a nearly opaque TF whose unit distance is 3.3 voxels (d = 0.3) and one of
    // unit distance 1 (d = 1, where the table is exact): the centre pixel's opacity is 1 - (1 - alpha')^2, alpha' from
    // the voxels' 16-bit opacity.
    VolumeGeometry g;
    g.dims = {12, 2, 12};
    auto volume = makeFloatVolume(g, [](int, int, int) { return 7.0; });
    for (const double alpha : {0.9999, 0.99, 0.8})
        for (const double unitDistance : {3.3, 1.0}) {
            TransferFunction tf = constantTf(alpha, glm::dvec3(1.0));
            tf.unitDistance = unitDistance;
            Scene scene(volume, tf);
            scene.material.shade = false;
            RenderSettings settings;
            settings.width = settings.height = 33;
            for (const bool fourPixels : {true, false}) {
                Tuning options;
                options.compositeFourPixels = fourPixels;
                options.opaqueAlpha = 1.0;  // both slices always
                TunedShearWarp renderer(options);
                const Image image = renderWith(renderer, scene, orbitCamera(g, 0.0, 0.0), settings);
                const ShearWarpFactorization& f = renderer.lastFactorization();
                SCOPED_TRACE(testing::Message() << "alpha " << alpha << " unit " << unitDistance << " four "
                                                << fourPixels);
                ASSERT_EQ(f.principalAxis, 1);
                ASSERT_EQ(f.sliceCount, 2);
                const double classified = std::round(alpha * 65535.0) / 65535.0;  // 16-bit classification
                const double corrected = opacityCorrection(classified, f.sampleSpacingMm, unitDistance);
                EXPECT_NEAR(image.at(16, 16).a, 1.0 - (1.0 - corrected) * (1.0 - corrected), 1e-6);
            }
        }
}

TEST(ShearWarpRenderer, OpacityCorrectionTableNeverPassesOne) {
    // Where the corrected opacity 1 - (1 - alpha)^d saturates (alpha d >> 1: sample spacings d of 100 unit distances
    // and more), the table's ratio follows 1 / alpha, which is convex: interpolated linearly it overshoots, and the
    // corrected opacity passed 1 (by 2.5e-5 at d = 100). Evaluated as the kernels do, in float, 16 points an entry:
    // never above 1 but for a float's rounding.
    const int points = 16 * shearwarp::kAlphaEntries;
    for (const double d : {0.3, 1.0, 1.73, 10.0, 100.0, 1e3, 1e4, 1e6}) {
        const std::vector<float> table = shearwarp::opacityCorrectionTable(d);
        ASSERT_EQ(table.size(), std::size_t(2 * shearwarp::kAlphaEntries));
        double above = 0.0, error = 0.0;
        for (int n = 1; n < points; ++n) {
            const float alpha = float(n) / float(points);
            if (d < 1.0 && alpha >= shearwarp::kExactCorrectionFrom) break;  // corrected exactly there
            const double corrected = double(alpha * shearwarp::tableCorrectionRatio(table.data(), alpha));
            above = std::max(above, corrected - 1.0);
            error = std::max(error, std::abs(corrected - opacityCorrection(alpha, d, 1.0)));
        }
        std::printf("d = %g: corrected opacity at most 1 + %.3g, off the exact by at most %.3g\n", d, above, error);
        EXPECT_LE(above, 4.8e-7) << "d = " << d;  // 4 float roundings at 1
        // Measured: 2.4e-7 up to d = 10, 1.3e-5 at 100. Beyond, the first entries span a ratio from d down to
        // about 1 / alpha, which no line follows (1.3e-3 off at d = 1e3, 0.15 at 1e4; then alpha < 1 / 4096 is
        // under-corrected): bounded here only by the clamp.
        if (d <= 100.0) {
            EXPECT_LE(error, d <= 10.0 ? 1e-6 : 2e-5) << "d = " << d;
        }
    }
}

// --- Continuity across the principal-axis switch --------------------------------------------------------------

TEST(ShearWarpRenderer, ImageIsContinuousAcrossThePrincipalAxisSwitch) {
    // A cube of cubic voxels seen from the front, orbiting about the vertical: the viewing direction is equally
    // parallel to x and y at azimuth 45, where the principal axis switches.
    auto volume = std::make_shared<const Volume>(makeMarschnerLobb(41));
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    auto at = [&](double azimuth, int* axis) {
        Camera camera = orbitCamera(volume->geometry(), azimuth, 10);
        ShearWarpRenderer renderer;
        Image image = renderWith(renderer, scene, camera, settings);
        *axis = renderer.lastFactorization().principalAxis;
        return image;
    };
    int a447, a449, a451, a453;
    const Image i447 = at(44.7, &a447), i449 = at(44.9, &a449), i451 = at(45.1, &a451), i453 = at(45.3, &a453);
    ASSERT_EQ(a447, a449);
    ASSERT_NE(a449, a451) << "the principal axis should switch between 44.9 and 45.1 degrees";
    ASSERT_EQ(a451, a453);
    const double before = compareImages(i447, i449).rmse, across = compareImages(i449, i451).rmse,
                 after = compareImages(i451, i453).rmse;
    std::printf("axis switch: RMSE 44.7 vs 44.9 %.5f, 44.9 vs 45.1 %.5f (across), 45.1 vs 45.3 %.5f\n", before,
                across, after);
    // The switch resamples the volume along the other axis: slice positions and the bilinear footprint change, so
    // the step across is somewhat larger than a 0.2-degree step on one side. 3x the larger neighbour still rules
    // out a jump (a wrong shear or a missing opacity correction gives 10-100x).
    EXPECT_LT(across, 3.0 * std::max(before, after));
}

// --- A perspective eye inside the volume ----------------------------------------------------------------------

// A linear field, unshaded, semi-transparent, on an 11x10x9 grid (the stress suite's), with a perspective eye on a
// line from outside the box to near its centre (frameVolume's distance times `distanceScale`).
struct EyeInsideScene {
    VolumeGeometry g;
    Scene scene;
    RenderSettings settings;
    EyeInsideScene() : g(grid()), scene(field(g), tf()) {
        scene.material.shade = false;
        scene.background = glm::dvec3(0.25, 0.5, 0.125);
        settings.width = settings.height = 24;
        settings.stepVoxels = 0.25;
    }
    static VolumeGeometry grid() {
        VolumeGeometry g;
        g.dims = {11, 10, 9};
        return g;
    }
    static std::shared_ptr<const Volume> field(const VolumeGeometry& g) {
        return makeFloatVolume(g, [](int i, int j, int k) { return 40.0 + 3.0 * i + 2.0 * j + 4.0 * k; });
    }
    static TransferFunction tf() {
        TransferFunction tf;
        tf.opacityPoints = {{20.0, 0.0}, {60.0, 0.2}, {100.0, 0.6}};
        tf.colorPoints = {{0.0, {0.2, 0.3, 0.9}}, {50.0, {0.9, 0.5, 0.2}}, {100.0, {1.0, 0.95, 0.9}}};
        return tf;
    }
    Camera camera(double azimuth, double distanceScale) const {
        return cameraFor(g, {Projection::Perspective, azimuth, 15.0, 0.0, distanceScale});
    }
    bool eyeInside(const Camera& camera) const {
        const glm::dvec3 e = glm::dvec3(g.indexFromWorld() * glm::dvec4(camera.eye(), 1.0));
        return glm::all(glm::greaterThan(e, g.boxMinIndex())) && glm::all(glm::lessThan(e, g.boxMaxIndex()));
    }
};

TEST(ShearWarpRenderer, EyeInsideTheVolumeMatchesTheReference) {
    // With the eye inside, the front slice is a fraction of a voxel from it. Two things went wrong there: the
    // reference slice (one intermediate pixel a voxel) was that front slice, so the whole 24-pixel view was warped
    // from 3x3 intermediate rays, and the slices behind it were sampled once every several voxels; and the first
    // slice's sample stood for a whole slab, where the ray starts at the eye (RMSE 0.006-0.075 here before). Measured now: RMSE 0.0004-0.0039 on this smooth field (0.0005 from outside); 0.006
    // leaves room for the slices' placement, which shifts by up to half a slice as the eye moves.
    EyeInsideScene s;
    for (double azimuth : {0.0, 37.0, 90.0, 200.0})
        for (double distanceScale : {0.02, 0.06, 0.1}) {
            const Camera camera = s.camera(azimuth, distanceScale);
            ASSERT_TRUE(s.eyeInside(camera));
            ShearWarpRenderer renderer;
            const Image sw = renderWith(renderer, s.scene, camera, s.settings);
            const ShearWarpFactorization& f = renderer.lastFactorization();
            const ImageDifference d = compareImages(sw, reference(s.scene, camera, s.settings));
            std::printf("eye inside, az %.0f, distance x%.2f: intermediate %dx%d, first slice thickness %.2f, %s\n",
                        azimuth, distanceScale, f.intermediateSize.x, f.intermediateSize.y, f.firstSliceThickness,
                        describe(d).c_str());
            EXPECT_LT(d.rmse, 0.006) << "az " << azimuth << ", distance x" << distanceScale;
            // Every slice is sampled at least once a voxel (at the front slice's scale 1, the back ones were not).
            for (int n = 0; n < f.sliceCount; ++n)
                EXPECT_GE(f.sliceScale(f.firstSlice + n * f.sliceStep), 1.0 - 1e-9) << "slice " << n;
        }
}

TEST(ShearWarpRenderer, ImageIsContinuousAsTheEyeEntersTheVolume) {
    // The eye moves in steps of 1% of frameVolume's distance (0.3-0.4 voxel) from well outside the box, through its
    // face, to near its centre, crossing slices on the way. The view itself changes from step to step (the
    // reference's images differ by RMSE 0.0011-0.0042); shear-warp's steps follow the reference's within 0.002
    // (measured 0.0008 at most, where the eye crosses slice 0 next to the face) and stay within 0.006 of it
    // (measured 0.0014 at most). Before the fix, entering the box jumped by 0.05 and more.
    EyeInsideScene s;
    Image previous, previousReference;
    int inside = 0, outside = 0;
    double worstVsReference = 0.0, worstStepDifference = 0.0;
    for (int n = 30; n >= 2; --n) {
        const double distanceScale = 0.01 * n;
        const Camera camera = s.camera(20.0, distanceScale);
        (s.eyeInside(camera) ? inside : outside)++;
        const Image sw = shearWarp(s.scene, camera, s.settings);
        const Image ref = reference(s.scene, camera, s.settings);
        SCOPED_TRACE(testing::Message() << "distance x" << distanceScale << (s.eyeInside(camera) ? " (inside)" : ""));
        const double vsReference = compareImages(sw, ref).rmse;
        worstVsReference = std::max(worstVsReference, vsReference);
        EXPECT_LT(vsReference, 0.006);
        if (previous.width) {
            const double step = compareImages(sw, previous).rmse;
            const double referenceStep = compareImages(ref, previousReference).rmse;
            worstStepDifference = std::max(worstStepDifference, std::abs(step - referenceStep));
            EXPECT_LT(std::abs(step - referenceStep), 0.002) << "step " << step << ", reference's " << referenceStep;
        }
        previous = sw;
        previousReference = ref;
    }
    std::printf("eye entering the volume: worst RMSE against the reference %.5f, worst step difference %.5f\n",
                worstVsReference, worstStepDifference);
    EXPECT_GT(inside, 5);
    EXPECT_GT(outside, 5);
}

// --- Against the reference ------------------------------------------------------------------------------------

TEST(ShearWarpRenderer, MarschnerLobbMatchesTheReference) {
    auto volume = std::make_shared<const Volume>(makeMarschnerLobb(41));
    Scene scene(volume, mlCompositeTf());  // shaded
    scene.background = glm::dvec3(0.1);
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    settings.stepVoxels = 0.25;
    struct View {
        Projection projection;
        double azimuth, elevation;
        double rmseLimit;
    };
    // Limits: about 1.3x the RMSE measured when the test was written (printed below), so that a regression shows.
    // Measured: 0.0317, 0.0439 (head-on, the rings sampled exactly at voxel columns), 0.0284. The error is the
    // method's: pre-classification of a signal near the grid's Nyquist rate, and a 41-pixel intermediate image
    // magnified to 64 by the warp.
    const View views[] = {{Projection::Orthographic, 27, 19, 0.041},
                          {Projection::Orthographic, 0, 0, 0.057},
                          {Projection::Perspective, -50, 30, 0.037}};
    for (const View& v : views) {
        Camera camera = orbitCamera(volume->geometry(), v.azimuth, v.elevation, v.projection);
        const Image sw = shearWarp(scene, camera, settings);
        const Image ref = reference(scene, camera, settings);
        const ImageDifference d = compareImages(sw, ref);
        std::printf("ML 41^3 %s az %.0f el %.0f: shear-warp vs reference %s\n",
                    v.projection == Projection::Perspective ? "perspective" : "parallel", v.azimuth, v.elevation,
                    describe(d).c_str());
        EXPECT_TRUE(allFiniteInUnitRange(sw));
        EXPECT_LT(d.rmse, v.rmseLimit);
        if (v.azimuth == 27) {
            writeImage(sw, imageDirectory() / "ml_shearwarp.png");
            writeImage(ref, imageDirectory() / "ml_reference.png");
        }
    }
}

TEST(ShearWarpRenderer, ColouredLightsMatchTheReference) {
    // A coloured headlight and a coloured world-space light take the full-colour shading table (the grey one serves
    // only grey lights): each channel's Blinn-Phong must match the reference's, with ML's colour TF.
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    scene.lights.front().color = glm::dvec3(1.0, 0.6, 0.3);
    Light side;
    side.headlight = false;
    side.direction = glm::normalize(glm::dvec3(1.0, -0.5, 0.3));
    side.color = glm::dvec3(0.2, 0.3, 0.8);
    scene.lights.push_back(side);
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    settings.stepVoxels = 0.25;
    Camera camera = orbitCamera(volume->geometry(), 27, 19);
    const ImageDifference d = compareImages(shearWarp(scene, camera, settings), reference(scene, camera, settings));
    std::printf("ML 41^3, coloured lights: shear-warp vs reference %s\n", describe(d).c_str());
    // Measured 0.0345 (the white-light case of MarschnerLobbMatchesTheReference: 0.0317 for this view); its limit.
    EXPECT_LT(d.rmse, 0.041);
}

// Boundary emphasis (the TF's f'' axis, Kniss et al. 2002): voxels are classified with their own f''
// (core/second_derivative.h). The widget of gl_test's case on Marschner-Lobb: with emphasis, shear-warp is closer to
// the reference with emphasis than its image without emphasis is, and adds little to the method's own error on this
// TF (pre-classification of a signal near the grid's Nyquist rate, see MarschnerLobbMatchesTheReference).
TEST(ShearWarpRenderer, BoundaryEmphasisMatchesTheReference) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlBoundaryTf());
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    settings.stepVoxels = 0.25;
    Camera camera = orbitCamera(volume->geometry(), 27, 19);
    const Image off = shearWarp(scene, camera, settings);
    const ImageDifference method = compareImages(off, reference(scene, camera, settings));
    scene.setTransferFunction(mlBoundaryTf(1.0));
    const Image on = shearWarp(scene, camera, settings);
    const Image ref = reference(scene, camera, settings);
    const ImageDifference d = compareImages(on, ref), ignored = compareImages(off, ref);
    std::printf("ML 41^3, boundary emphasis: shear-warp vs reference %s (emphasis ignored: %s; this TF without "
                "emphasis, both renderers: %s)\n",
                describe(d).c_str(), describe(ignored).c_str(), describe(method).c_str());
    EXPECT_LT(d.rmse, 0.7 * ignored.rmse) << "the emphasis made no difference";
    EXPECT_LT(d.rmse, 1.3 * method.rmse) << "emphasis adds more than the method's own error on this TF";
}

std::filesystem::path ctHeadPath() {
    for (std::filesystem::path p : {std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "data/Cranium.inv3",
                                    std::filesystem::path("/usr/share/doc/invesalius-examples/examples/Cranium.inv3")})
        if (std::filesystem::exists(p)) return p;
    return {};
}

TEST(ShearWarpRenderer, CtHeadMatchesTheReference) {
    const std::filesystem::path path = ctHeadPath();
    if (path.empty()) GTEST_SKIP() << "the CT head is not here (scripts/fetch-data.sh fetches data/Cranium.inv3)";
    auto volume = std::make_shared<const Volume>(readVolume(path));
    const Preset bone = findPreset("ct-bone");
    Scene scene(volume, bone.transferFunction, bone.material);
    RenderSettings settings;
    settings.width = settings.height = 128;
    settings.threads = 2;
    settings.stepVoxels = 0.5;  // keeps the reference at a few seconds; 0.25 changes its image by < 0.004 RMSE
    Camera camera = frameVolume(volume->geometry());
    camera.azimuthDegrees = 30;
    const Image sw = shearWarp(scene, camera, settings);
    const Image ref = reference(scene, camera, settings);
    const ImageDifference d = compareImages(sw, ref);
    std::printf("CT head, ct-bone, 128^2, az 30: shear-warp vs reference %s\n", describe(d).c_str());
    writeImage(sw, imageDirectory() / "ct_bone_shearwarp.png");
    writeImage(ref, imageDirectory() / "ct_bone_reference.png");
    // About 1.3x the RMSE measured when the test was written.
    EXPECT_LT(d.rmse, 0.040);
    EXPECT_GT(d.ssim, 0.90);
}

// --- Determinism, degenerate input, modes ---------------------------------------------------------------------

std::vector<Scene> greyScenes();

TEST(ShearWarpRenderer, ImageIsBitIdenticalForAnyThreadCount) {
    // ML in colour, and a grey scene (whose parallel views composite grey pixels).
    const Scene scenes[] = {Scene(std::make_shared<const Volume>(makeMarschnerLobb(41)), mlCompositeTf()),
                            greyScenes().front()};
    RenderSettings settings;
    settings.width = 40;
    settings.height = 56;
    for (const Scene& scene : scenes)
        for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
            Camera camera = orbitCamera(scene.volume().geometry(), 25, -12, projection);
            std::vector<Image> images;
            std::vector<RenderStats> stats(3);
            for (int threads : {1, 2, 3}) {
                settings.threads = threads;
                images.push_back(shearWarp(scene, camera, settings, &stats[threads - 1]));
            }
            EXPECT_TRUE(identical(images[0], images[1]));
            EXPECT_TRUE(identical(images[0], images[2]));
            EXPECT_EQ(stats[0].samplesTaken, stats[2].samplesTaken);
            EXPECT_EQ(stats[0].samplesSkipped, stats[2].samplesSkipped);
            EXPECT_GT(stats[0].samplesTaken, 0u);
            const bool greyPixels = &scene == &scenes[1] && projection == Projection::Orthographic;
            EXPECT_EQ(stats[2].extra.at("grey_intermediate"), greyPixels ? 1.0 : 0.0);
        }
}

// Marschner-Lobb (33^3) over a coloured background, where a pixel the warp misses or mis-blends shows.
Scene mlOnBackground() {
    Scene scene(std::make_shared<const Volume>(makeMarschnerLobb(33)), mlCompositeTf());
    scene.background = glm::dvec3(0.2, 0.4, 0.1);
    return scene;
}

TEST(ShearWarpRenderer, RenderIntoAReusedImageIsRender) {
    // Renderer::renderInto through the interface: shear-warp reuses the Image's storage (it writes every pixel, so a
    // stale one full of NaN comes out as render() gives it, bit for bit); the reference takes the default, render()
    // moved in. An Image of another size is replaced. Head-on and 45 degrees about the vertical (separable warps),
    // oblique (the general warp), perspective, and MIP.
    Scene scene = mlOnBackground();
    const std::shared_ptr<const Volume> volume = scene.sharedVolume();
    RenderSettings settings;
    settings.width = 40;
    settings.height = 36;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    struct View {
        Projection projection;
        double azimuth, elevation;
        CompositeMode mode;
    };
    const View views[] = {{Projection::Orthographic, 0, 0, CompositeMode::Composite},
                          {Projection::Orthographic, 45, 0, CompositeMode::Composite},
                          {Projection::Orthographic, 30, 20, CompositeMode::Composite},
                          {Projection::Perspective, 30, 20, CompositeMode::Composite},
                          {Projection::Orthographic, 30, 20, CompositeMode::Mip}};
    ShearWarpRenderer shearwarp;
    ReferenceRenderer reference;
    for (Renderer* renderer : {static_cast<Renderer*>(&shearwarp), static_cast<Renderer*>(&reference)})
        for (const View& v : views) {
            SCOPED_TRACE(testing::Message() << renderer->name() << " az " << v.azimuth << " el " << v.elevation);
            settings.mode = v.mode;
            const Camera camera = cameraFor(volume->geometry(), {v.projection, v.azimuth, v.elevation, 0, 1});
            RenderStats stats;
            const Image expected = renderer->render(scene, camera, settings, stats);
            Image wrongSize(3, 5, glm::dvec4(nan));
            renderer->renderInto(scene, camera, settings, stats, wrongSize);
            EXPECT_TRUE(identical(wrongSize, expected));
            Image stale(settings.width, settings.height, glm::dvec4(nan));
            const glm::dvec4* storage = stale.pixels.data();
            renderer->renderInto(scene, camera, settings, stats, stale);
            EXPECT_TRUE(identical(stale, expected));
            if (renderer == &shearwarp) {
                EXPECT_EQ(stale.pixels.data(), storage) << "the storage was not reused";
            }
        }
}

TEST(ShearWarpRenderer, SeparableWarpMatchesTheGeneralWarp) {
    // Views whose final rows run along intermediate rows or columns take the separable warp (one lerp per final pixel
    // along a pre-lerped line); the same view turned by 1e-7 degrees takes the general bilinear footprint. Both must
    // give the same image to float rounding and the turn's own change. Here az 0, az 45 and el 30 lerp along
    // intermediate columns, az 90, az 120 and el 90 along rows (halving either lerp's weight fails them).
    Scene scene = mlOnBackground();
    const std::shared_ptr<const Volume> volume = scene.sharedVolume();
    RenderSettings settings;
    settings.width = 64;
    settings.height = 56;
    const double turn = 1e-7;
    for (const auto& [azimuth, elevation] : {std::pair{0.0, 0.0}, {45.0, 0.0}, {90.0, 0.0}, {0.0, 30.0}, {0.0, 90.0},
                                            {120.0, 0.0}}) {
        SCOPED_TRACE(testing::Message() << "az " << azimuth << " el " << elevation);
        Camera camera = orbitCamera(volume->geometry(), azimuth, elevation);
        Camera turned = camera;
        turned.rollDegrees += turn;
        const Image separable = shearWarp(scene, camera, settings);
        const Image general = shearWarp(scene, turned, settings);
        EXPECT_LT(compareImages(separable, general).maxAbs, 1e-4);
        EXPECT_GT(compareImages(separable, Image(settings.width, settings.height, glm::dvec4(scene.background, 0.0)))
                      .maxAbs,
                  0.1);
    }
}

TEST(ShearWarpRenderer, EightBitTargetIsTheImageQuantized) {
    // renderInto(Rgba8Image&) warps straight to 8 bits: each channel is the Image's value times 255, rounded (ties to
    // even in float, so a channel may differ from lround by one level at a tie; measured: none here). Composite
    // (parallel and perspective) and a reduction (MIP, quantized after its warp), on Marschner-Lobb.
    Scene scene = mlOnBackground();
    const std::shared_ptr<const Volume> volume = scene.sharedVolume();
    RenderSettings settings;
    settings.width = 64;
    settings.height = 48;
    for (CompositeMode mode : {CompositeMode::Composite, CompositeMode::Mip})
        for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
            settings.mode = mode;
            const Camera camera = cameraFor(volume->geometry(), {projection, 30, 20, 0, 1});
            ShearWarpRenderer renderer;
            RenderStats stats;
            Image image;
            renderer.renderInto(scene, camera, settings, stats, image);
            Rgba8Image bytes;
            bytes.pixels.assign(7, 0u);  // a wrong size: reallocated
            shearwarp::renderInto(renderer, scene, camera, settings, stats, bytes);
            ASSERT_EQ(bytes.width, settings.width);
            ASSERT_EQ(bytes.height, settings.height);
            ASSERT_EQ(bytes.pixels.size(), image.pixels.size());
            int offByOne = 0, covered = 0;
            for (std::size_t n = 0; n < image.pixels.size(); ++n) {
                if (image.pixels[n].a > 0.0) ++covered;
                for (int ch = 0; ch < 4; ++ch) {
                    const long expected = std::lround(image.pixels[n][ch] * 255.0);
                    const long got = (bytes.pixels[n] >> (8 * ch)) & 0xff;
                    ASSERT_LE(std::abs(got - expected), 1) << "pixel " << n << " channel " << ch;
                    if (got != expected) ++offByOne;
                }
            }
            EXPECT_GT(covered, 200);
            EXPECT_LE(offByOne, 4) << "ties only";
        }
}

// Scenes for comparing two ways of compositing: ML's semi-transparent signal, and a ball in an empty box (scanlines
// that are wholly transparent next to ones that are not, and opaque pixels).
std::vector<Scene> signalAndBallScenes() {
    TransferFunction ballTf;
    ballTf.opacityPoints = {{0.0, 0.0}, {50.0, 0.0}, {100.0, 0.7}, {255.0, 0.7}};
    ballTf.colorPoints = {{0.0, glm::dvec3(1.0, 0.8, 0.6)}, {255.0, glm::dvec3(1.0, 0.8, 0.6)}};
    return {Scene(std::make_shared<const Volume>(makeMarschnerLobb(41)), mlCompositeTf()),
            Scene(std::make_shared<const Volume>(makeBall(40)), ballTf)};
}

TEST(ShearWarpRenderer, ScanlineShadingMatchesPerSampleShading) {
    // Parallel projections shade each voxel scanline once per slice (Tuning::shadeScanlinesOnce); the
    // per-sample path computes the same bilinear samples in another order of float operations.
    const std::vector<Scene> scenes = signalAndBallScenes();
    RenderSettings settings;
    settings.width = 48;
    settings.height = 40;
    Tuning perSample;
    perSample.shadeScanlinesOnce = false;
    struct View {
        double azimuth, elevation, roll;
    };
    // Head-on (fi = fj = 0); sheared along one axis (el 30 and az 120 along i, whose rows fall on voxel scanlines,
    // fj = 0, and are shaded and composited in one pass; az 30 along j, turned along i by scanlinesAlongShear); along
    // both, and both with a roll.
    const View views[] = {{0, 0, 0}, {30, 0, 0}, {0, 30, 0}, {120, 0, 0}, {25, -12, 0}, {-140, 35, 20}};
    for (Scene scene : scenes) {
        for (const View v : views) {
            Camera camera = orbitCamera(scene.volume().geometry(), v.azimuth, v.elevation);
            camera.rollDegrees = v.roll;
            for (bool grey : {true, false}) {
                scene.lights.front().color = grey ? glm::dvec3(1.0) : glm::dvec3(1.0, 0.8, 0.6);
                RenderStats fastStats, slowStats;
                TunedShearWarp fast, slow(perSample);
                const Image a = renderWith(fast, scene, camera, settings, &fastStats);
                const Image b = renderWith(slow, scene, camera, settings, &slowStats);
                SCOPED_TRACE(testing::Message() << "az " << v.azimuth << " el " << v.elevation << " grey " << grey);
                // Float rounding only: a few ulps of the accumulated colour.
                EXPECT_LT(compareImages(a, b).maxAbs, 1e-5);
                EXPECT_GT(fastStats.samplesTaken, 0u);
            }
        }
    }
}

// Orbit views (azimuth, elevation); these three have both shears non-zero.
using OrbitViews = std::vector<std::pair<double, double>>;
const OrbitViews kBothShears = {{25.0, -12.0}, {-140.0, 35.0}, {60.0, 40.0}};
// Views about a volume axis: head-on (fi = fj = 0); sheared along i only (el 30, az 120: fj = 0, rows fall on voxel
// scanlines and are shaded and composited in one pass); az 30, sheared along j in the cyclic order of the axes, which
// Tuning::scanlinesAlongShear turns into a shear along i.
const OrbitViews kAxisViews = {{0.0, 0.0}, {30.0, 0.0}, {0.0, 30.0}, {120.0, 0.0}};
// The one view of kAxisViews sheared along j only: with the cyclic order of the axes (scanlinesAlongShear off) its
// rows read two scanlines with fi = 0.
const OrbitViews kAlongJOnly = {{30.0, 0.0}};
OrbitViews allViews() {
    OrbitViews views = kBothShears;
    views.insert(views.end(), kAxisViews.begin(), kAxisViews.end());
    return views;
}

// Renders `scene` at `views`, with and without early termination (pixels made opaque mid-row, which break runs and
// groups of pixels), with the options `base` and `other`; expects the same image in both targets and the same counts,
// bit for bit. checkStats(base's, other's), when given, looks at each pair of renders' stats too.
void expectOptionsGive(const Scene& scene, const Tuning& base, const Tuning& other,
                       const OrbitViews& views = kBothShears,
                       const std::function<void(const RenderStats&, const RenderStats&)>& checkStats = {}) {
    for (const auto& [azimuth, elevation] : views) {
        for (bool terminate : {false, true}) {
            RenderSettings settings;
            settings.width = 64;
            settings.height = 56;
            settings.earlyTermination = terminate;
            settings.terminationAlpha = 0.6;
            const Camera camera = orbitCamera(scene.volume().geometry(), azimuth, elevation);
            RenderStats defaultStats, otherStats;
            TunedShearWarp byDefault(base), withOther(other);
            const Image a = renderWith(byDefault, scene, camera, settings, &defaultStats);
            const Image b = renderWith(withOther, scene, camera, settings, &otherStats);
            SCOPED_TRACE(testing::Message() << "az " << azimuth << " el " << elevation << " terminate " << terminate);
            if (checkStats) checkStats(defaultStats, otherStats);
            EXPECT_EQ(compareImages(a, b).maxAbs, 0.0);
            EXPECT_EQ(defaultStats.samplesTaken, otherStats.samplesTaken);
            EXPECT_EQ(defaultStats.samplesSkipped, otherStats.samplesSkipped);
            EXPECT_EQ(defaultStats.extra.at("skipped_occluded"), otherStats.extra.at("skipped_occluded"));
            EXPECT_GT(defaultStats.samplesTaken, 0u);
            Rgba8Image aBytes, bBytes;
            shearwarp::renderInto(byDefault, scene, camera, settings, defaultStats, aBytes);
            shearwarp::renderInto(withOther, scene, camera, settings, otherStats, bBytes);
            EXPECT_EQ(aBytes.pixels, bBytes.pixels);
        }
    }
}

// A scene made grey: every colour of the TF grey, a white light, a grey background; and the two scenes so made.
Scene greyed(Scene scene);
std::vector<Scene> greyScenes();

void expectDefaultOptionsGive(const Scene& scene, const Tuning& other, const OrbitViews& views = kBothShears,
                              const std::function<void(const RenderStats&, const RenderStats&)>& checkStats = {}) {
    expectOptionsGive(scene, Tuning{}, other, views, checkStats);
}

// `options` with the cyclic order of the axes.
Tuning cyclicAxes(Tuning options) {
    options.scanlinesAlongShear = false;
    options.scanlinesAlongLongerAxis = false;
    return options;
}

TEST(ShearWarpRenderer, ScanlinesRunAlongTheOnlyShear) {
    // A parallel view sheared along j only takes its voxel scanlines along j instead (scanlinesAlongShear), so that
    // its rows fall on voxel scanlines: the same samples in a transposed intermediate image, which the warp turns
    // back. The image is the cyclic order's but for float rounding: composited, in colour and grey, and as a MIP
    // (whose value copy follows the same order of the axes).
    // No gaps filled (maxFilledGap): filled gaps lie along one order's scanlines, and add to its count of samples.
    Tuning unfilled;
    unfilled.maxFilledGap = 0;
    const Tuning cyclic = cyclicAxes(unfilled);
    RenderSettings settings;
    settings.width = 64;
    settings.height = 56;
    std::vector<Scene> scenes = signalAndBallScenes();
    const std::vector<Scene> grey = greyScenes();
    scenes.insert(scenes.end(), grey.begin(), grey.end());
    for (const Scene& scene : scenes) {
        for (const double azimuth : {30.0, -20.0, 160.0}) {
            for (const CompositeMode mode : {CompositeMode::Composite, CompositeMode::Mip}) {
                settings.mode = mode;
                const Camera camera = orbitCamera(scene.volume().geometry(), azimuth, 0.0);
                SCOPED_TRACE(testing::Message() << "az " << azimuth << " mode " << int(mode));
                RenderStats alongShearStats, cyclicStats;
                TunedShearWarp alongShear(unfilled), inCyclicOrder(cyclic);
                const Image a = renderWith(alongShear, scene, camera, settings, &alongShearStats);
                const Image b = renderWith(inCyclicOrder, scene, camera, settings, &cyclicStats);
                // The cyclic order shears along j only; the swapped one along i only, and its rows need one scanline.
                EXPECT_EQ(cyclicStats.extra.at("shear_i"), 0.0);
                EXPECT_NE(cyclicStats.extra.at("shear_j"), 0.0);
                EXPECT_EQ(alongShearStats.extra.at("shear_j"), 0.0);
                EXPECT_EQ(alongShearStats.extra.at("shear_i"), cyclicStats.extra.at("shear_j"));
                EXPECT_EQ(alongShearStats.extra.at("intermediate_width"), cyclicStats.extra.at("intermediate_height"));
                EXPECT_EQ(alongShearStats.extra.at("intermediate_height"), cyclicStats.extra.at("intermediate_width"));
                EXPECT_EQ(alongShearStats.samplesTaken, cyclicStats.samplesTaken);
                EXPECT_GT(alongShearStats.samplesTaken, 0u);
                EXPECT_LT(compareImages(a, b).maxAbs, 1e-5);
            }
        }
    }
    // One renderer going between the orders keeps a copy of the RLE and of the values for each: every image is a
    // fresh renderer's.
    for (const CompositeMode mode : {CompositeMode::Composite, CompositeMode::Mip}) {
        settings.mode = mode;
        ShearWarpRenderer going;
        for (const double elevation : {0.0, 10.0, 0.0, 10.0}) {
            const Camera camera = orbitCamera(scenes.front().volume().geometry(), 30.0, elevation);
            ShearWarpRenderer fresh;
            SCOPED_TRACE(testing::Message() << "el " << elevation << " mode " << int(mode));
            EXPECT_EQ(compareImages(renderWith(going, scenes.front(), camera, settings),
                                    renderWith(fresh, scenes.front(), camera, settings))
                          .maxAbs,
                      0.0);
        }
    }
    // The swapped factorization multiplies back to the view, and its warp is 2D.
    const VolumeGeometry& g = scenes.front().volume().geometry();
    for (const double azimuth : {30.0, -20.0, 160.0}) {
        const ShearWarpFactorization f = factorizeView(orbitCamera(g, azimuth, 0.0), g, settings.width,
                                                       settings.height, g.boxMinIndex(), g.boxMaxIndex());
        EXPECT_EQ(f.axes, glm::ivec3((f.principalAxis + 2) % 3, (f.principalAxis + 1) % 3, f.principalAxis));
        EXPECT_LT(maxAbsEntry(f.warp * f.shear * f.permutation - f.imageFromIndex) / maxAbsEntry(f.imageFromIndex),
                  1e-9);
        for (int row : {0, 1, 3}) EXPECT_LT(std::abs(f.warp[2][row]) / maxAbsEntry(f.warp), 1e-9);
    }
    // Perspective views keep the cyclic order: their rays diverge, and no row falls on a scanline.
    const ShearWarpFactorization f = factorizeView(cameraFor(g, {Projection::Perspective, 30, 0, 0, 1}), g,
                                                   settings.width, settings.height, g.boxMinIndex(), g.boxMaxIndex());
    EXPECT_EQ(f.axes, glm::ivec3((f.principalAxis + 1) % 3, (f.principalAxis + 2) % 3, f.principalAxis));
}

// A preview (RenderSettings::preview, the viewer's frames while the view moves) takes the copy of the other scanline
// order of its principal axis when only that one is encoded: a drag from a view sheared along j only (swapped) to
// one sheared along both (cyclic) encodes nothing, and draws the exact frame's image but for float rounding; a
// refined frame encodes its own order.
TEST(ShearWarpRenderer, APreviewDrawsFromTheOtherScanlineOrdersCopy) {
    const Scene scene = signalAndBallScenes().front();
    const VolumeGeometry& g = scene.volume().geometry();
    RenderSettings settings;
    settings.width = 64;
    settings.height = 56;
    const Camera rested = orbitCamera(g, 30.0, 0.0), dragged = orbitCamera(g, 30.0, 10.0);
    ShearWarpRenderer going;
    RenderStats stats;
    renderWith(going, scene, rested, settings, &stats);
    ASSERT_EQ(stats.extra.at("shear_j"), 0.0) << "the rested view is sheared along one axis: swapped";
    RenderSettings preview = settings;
    preview.preview = true;
    const Image drawn = renderWith(going, scene, dragged, preview, &stats);
    EXPECT_EQ(stats.extra.count("encode_ms"), 0u) << "the preview encoded a copy";
    EXPECT_NE(stats.extra.at("shear_i"), 0.0);
    ShearWarpRenderer fresh;
    const Image exact = renderWith(fresh, scene, dragged, settings);
    EXPECT_LT(compareImages(drawn, exact).maxAbs, 1e-5);
    renderWith(going, scene, dragged, settings, &stats);
    EXPECT_GT(stats.extra.at("encode_ms"), 0.0) << "the refined frame encodes its own order";
}

// A preview also takes an order whose copy it can borrow (RleVolume::borrow): a drag from the front (principal axis y,
// scanlines along x) up towards the top (principal axis z, sheared along y only, whose own order runs the scanlines
// along y) draws from the order with scanlines along x, which borrows the front's encoding, and encodes nothing; the
// refined frame encodes its own order.
TEST(ShearWarpRenderer, APreviewBorrowsRatherThanEncodes) {
    const Scene scene = signalAndBallScenes().front();
    const VolumeGeometry& g = scene.volume().geometry();
    RenderSettings settings;
    settings.width = 64;
    settings.height = 56;
    const Camera front = orbitCamera(g, 0.0, 0.0), tilted = orbitCamera(g, 0.0, 60.0);
    ShearWarpRenderer going;
    RenderStats stats;
    renderWith(going, scene, front, settings, &stats);
    ASSERT_EQ(stats.extra.at("principal_axis"), 1.0);
    RenderSettings preview = settings;
    preview.preview = true;
    const Image drawn = renderWith(going, scene, tilted, preview, &stats);
    ASSERT_EQ(stats.extra.at("principal_axis"), 2.0);
    EXPECT_EQ(stats.extra.at("rle_shared"), 1.0);
    EXPECT_EQ(stats.extra.at("encoded_slices"), 0.0) << "the preview encoded a copy";
    ShearWarpRenderer fresh;
    RenderStats freshStats;
    const Image exact = renderWith(fresh, scene, tilted, settings, &freshStats);
    EXPECT_NE(freshStats.extra.at("intermediate_width"), stats.extra.at("intermediate_width"))
        << "the refined order is the other one";
    EXPECT_LT(compareImages(drawn, exact).maxAbs, 1e-5);
    renderWith(going, scene, tilted, settings, &stats);
    EXPECT_EQ(stats.extra.at("rle_shared"), 0.0);
    EXPECT_GT(stats.extra.at("encoded_slices"), 0.0) << "the refined frame encodes its own order";
}

// The ML signal on 40 x 40 x 20 voxels of 1 x 1 x 2 mm, a stack of thick slices as CT acquires them: a slice with
// principal axis y has 20 voxels along i in the cyclic order (z) and 40 along j (x).
Scene thickSliceScene() {
    VolumeGeometry g;
    g.dims = glm::ivec3(40, 40, 20);
    g.spacing = glm::dvec3(1.0, 1.0, 2.0);
    const auto volume = makeFloatVolume(g, [&](int i, int j, int k) {
        const glm::dvec3 signal = 2.0 * glm::dvec3(i, j, k) / glm::dvec3(g.dims - 1) - 1.0;
        return MarschnerLobb{}.value(signal);
    });
    return Scene(volume, mlCompositeTf());
}

TEST(ShearWarpRenderer, AnUnshearedViewTakesItsScanlinesAlongTheImageRows) {
    // Head-on (principal axis y, no shear), the cyclic order would run the scanlines along z, the image's columns; the
    // rule runs them along x, the image's rows, which a turn about the up axis shears along: the refined frames of
    // that turn's first steps encode nothing more. The image is the cyclic order's but for float rounding. Rolled a
    // quarter turn, the rows run along z, and the cyclic order stays.
    const Scene scene = thickSliceScene();  // 40 voxels along x, 20 along z
    const VolumeGeometry& g = scene.volume().geometry();
    RenderSettings settings;
    settings.width = 64;
    settings.height = 56;
    for (const double roll : {0.0, 90.0}) {
        SCOPED_TRACE(testing::Message() << "roll " << roll);
        Camera headOn = orbitCamera(g, 0.0, 0.0), turned = orbitCamera(g, 5.0, 0.0);
        headOn.rollDegrees = turned.rollDegrees = roll;
        ShearWarpRenderer going;
        RenderStats stats;
        const Image drawn = renderWith(going, scene, headOn, settings, &stats);
        ASSERT_EQ(stats.extra.at("principal_axis"), 1.0);
        ASSERT_EQ(stats.extra.at("shear_i"), 0.0);
        ASSERT_EQ(stats.extra.at("shear_j"), 0.0);
        TunedShearWarp inCyclicOrder(cyclicAxes(Tuning{}));
        RenderStats cyclicStats;
        const Image cyclic = renderWith(inCyclicOrder, scene, headOn, settings, &cyclicStats);
        EXPECT_LT(compareImages(drawn, cyclic).maxAbs, 1e-5);
        // The intermediate image is the cyclic one's transposed exactly when the rows run along x.
        EXPECT_EQ(stats.extra.at("intermediate_width"),
                  roll == 0.0 ? cyclicStats.extra.at("intermediate_height") : cyclicStats.extra.at("intermediate_width"));
        renderWith(going, scene, turned, settings, &stats);
        if (roll == 0.0)
            EXPECT_EQ(stats.extra.count("encode_ms"), 0u) << "the turn encoded another copy";
        else
            EXPECT_GT(stats.extra.at("encode_ms"), 0.0) << "a turn across the scanlines takes the other order";
    }
}

TEST(ShearWarpRenderer, ScanlinesRunAlongTheLongerAxis) {
    // A parallel view sheared along both in-slice axes takes its voxel scanlines along the slice's longer axis
    // (Tuning::scanlinesAlongLongerAxis): where that is j in the cyclic order, i and j swap, and the
    // samples are the same in a transposed intermediate image; elsewhere nothing changes, bit for bit. In colour and
    // in grey, composited and as a MIP.
    // No gaps filled, as in ScanlinesRunAlongTheOnlyShear.
    Tuning unfilled;
    unfilled.maxFilledGap = 0;
    Tuning cyclic = unfilled;
    cyclic.scanlinesAlongLongerAxis = false;
    RenderSettings settings;
    settings.width = 64;
    settings.height = 56;
    const Scene colour = thickSliceScene(), grey = greyed(thickSliceScene());
    const OrbitViews views = {{25.0, -12.0}, {-160.0, 30.0}, {10.0, 25.0}, {60.0, 40.0}, {100.0, 20.0}, {20.0, 70.0}};
    int swappedViews = 0;
    for (const Scene* scene : {&colour, &grey}) {
        for (const auto& [azimuth, elevation] : views) {
            for (const CompositeMode mode : {CompositeMode::Composite, CompositeMode::Mip}) {
                settings.mode = mode;
                const Camera camera = orbitCamera(scene->volume().geometry(), azimuth, elevation);
                SCOPED_TRACE(testing::Message() << "az " << azimuth << " el " << elevation << " mode " << int(mode)
                                                << " grey " << (scene == &grey));
                RenderStats longerStats, cyclicStats;
                TunedShearWarp alongLonger(unfilled), inCyclicOrder(cyclic);
                const Image a = renderWith(alongLonger, *scene, camera, settings, &longerStats);
                const Image b = renderWith(inCyclicOrder, *scene, camera, settings, &cyclicStats);
                ASSERT_NE(cyclicStats.extra.at("shear_i"), 0.0);
                ASSERT_NE(cyclicStats.extra.at("shear_j"), 0.0);
                if (mode == CompositeMode::Composite) {
                    EXPECT_EQ(longerStats.extra.at("grey_intermediate"), scene == &grey ? 1.0 : 0.0);
                }
                EXPECT_EQ(longerStats.samplesTaken, cyclicStats.samplesTaken);
                EXPECT_GT(longerStats.samplesTaken, 0u);
                if (longerStats.extra.at("shear_i") == cyclicStats.extra.at("shear_i")) {
                    // Not swapped: the cyclic i is the longer axis already, or as long as j.
                    EXPECT_NE(longerStats.extra.at("principal_axis"), 1.0);
                    EXPECT_EQ(compareImages(a, b).maxAbs, 0.0);
                    continue;
                }
                ++swappedViews;
                EXPECT_EQ(longerStats.extra.at("principal_axis"), 1.0);
                EXPECT_EQ(longerStats.extra.at("shear_i"), cyclicStats.extra.at("shear_j"));
                EXPECT_EQ(longerStats.extra.at("shear_j"), cyclicStats.extra.at("shear_i"));
                EXPECT_EQ(longerStats.extra.at("intermediate_width"), cyclicStats.extra.at("intermediate_height"));
                EXPECT_EQ(longerStats.extra.at("intermediate_height"), cyclicStats.extra.at("intermediate_width"));
                EXPECT_LT(compareImages(a, b).maxAbs, 1e-5);
            }
        }
    }
    EXPECT_GE(swappedViews, 8);  // at least two views with principal axis y, four renders each
    // The rule reads the box that is rendered. Cropped to 10 voxels along x, a slice with principal axis y is longer
    // along z, its cyclic i, and keeps the cyclic order; one with principal axis z is longer along y, its cyclic j.
    Scene cropped = thickSliceScene();
    cropped.crop = CropBox{glm::dvec3(14.5, -0.5, -0.5), glm::dvec3(24.5, 39.5, 19.5)};
    settings.mode = CompositeMode::Composite;
    int principalSeen[3] = {0, 0, 0};
    for (const auto& [azimuth, elevation] : views) {
        const Camera camera = orbitCamera(cropped.volume().geometry(), azimuth, elevation);
        SCOPED_TRACE(testing::Message() << "cropped, az " << azimuth << " el " << elevation);
        RenderStats longerStats, cyclicStats;
        TunedShearWarp alongLonger(unfilled), inCyclicOrder(cyclic);
        const Image a = renderWith(alongLonger, cropped, camera, settings, &longerStats);
        const Image b = renderWith(inCyclicOrder, cropped, camera, settings, &cyclicStats);
        const int principal = int(longerStats.extra.at("principal_axis"));
        ++principalSeen[principal];
        const bool swapped = longerStats.extra.at("shear_i") != cyclicStats.extra.at("shear_i");
        EXPECT_EQ(swapped, principal == 2);
        EXPECT_EQ(longerStats.samplesTaken, cyclicStats.samplesTaken);
        EXPECT_LT(compareImages(a, b).maxAbs, 1e-5);
    }
    EXPECT_GT(principalSeen[1], 0);
    EXPECT_GT(principalSeen[2], 0);
}

TEST(ShearWarpRenderer, FourPixelCompositingIsOnePixelAtATime) {
    // Rows composite four pixels at a time (Tuning::compositeFourPixels), whether they read two shaded
    // scanlines or one in a single pass, with the opacity correction, transmittance and opaque test four wide: the
    // same float operations per pixel, so the image and the counts are those of one pixel at a time, bit for bit. In
    // colour and in grey (whose voxels are shaded in pairs).
    Tuning oneAtATime;
    oneAtATime.compositeFourPixels = false;
    for (const std::vector<Scene>& scenes : {signalAndBallScenes(), greyScenes()})
        for (const Scene& scene : scenes) {
            expectDefaultOptionsGive(scene, oneAtATime, allViews());
            expectOptionsGive(scene, cyclicAxes({}), cyclicAxes(oneAtATime), kAlongJOnly);
        }
}

TEST(ShearWarpRenderer, FourPixelWarpIsOnePixelAtATime) {
    // A grey scene's warp filters and writes four final pixels at a time where final rows cross intermediate rows
    // obliquely (Tuning::warpFourPixels): the same float operations per pixel, so both targets are one pixel
    // at a time's, bit for bit. Rows of 64 pixels leave a remainder, and the grey background of 0.25 shows through
    // the footprints' edges.
    Tuning oneAtATime;
    oneAtATime.warpFourPixels = false;
    for (const Scene& scene : greyScenes()) {
        expectDefaultOptionsGive(scene, oneAtATime, allViews());
        // Magnified: each intermediate pixel spreads over several final ones, at as many weights, which a filter
        // that differs in the last bit of a weight turns into a different byte somewhere. A background of 0.3, which
        // no float is, tells the double background pixel from its float.
        Scene onGrey = scene;
        onGrey.background = glm::dvec3(0.3);
        RenderSettings settings;
        settings.width = 509;
        settings.height = 431;
        const Camera camera = orbitCamera(scene.volume().geometry(), 25.0, -12.0);
        TunedShearWarp four, single(oneAtATime);
        EXPECT_EQ(
            compareImages(renderWith(four, onGrey, camera, settings), renderWith(single, onGrey, camera, settings))
                .maxAbs,
            0.0);
        RenderStats stats;
        Rgba8Image a, b;
        shearwarp::renderInto(four, onGrey, camera, settings, stats, a);
        shearwarp::renderInto(single, onGrey, camera, settings, stats, b);
        EXPECT_EQ(a.pixels, b.pixels);
        EXPECT_EQ(stats.extra.at("grey_intermediate"), 1.0);
    }
}

TEST(ShearWarpRenderer, WarpOfTheOccupiedBoxIsTheWholeWarp) {
    // Parallel projections filter only the final pixels whose footprint meets the box of intermediate pixels that a
    // non-transparent voxel reached (Tuning::warpOccupiedBox); the others get the background, which is what
    // the filter gives an empty footprint: both targets and the counts are the whole warp's, bit for bit, in colour
    // and in grey (over a background of 0.25), about a volume axis and with both shears. The ball fills 0.8 of its
    // box, so that fewer pixels are filtered at every view (TransparentTfGivesExactlyTheBackground: none at all).
    Tuning whole;
    whole.warpOccupiedBox = false;
    for (const std::vector<Scene>& scenes : {signalAndBallScenes(), greyScenes()})
        for (std::size_t n = 0; n < scenes.size(); ++n) {
            const bool ball = n == 1;
            auto fewerFiltered = [ball](const RenderStats& box, const RenderStats& all) {
                if (ball) EXPECT_LT(box.extra.at("warped_pixels"), all.extra.at("warped_pixels"));
                else EXPECT_LE(box.extra.at("warped_pixels"), all.extra.at("warped_pixels"));
            };
            expectDefaultOptionsGive(scenes[n], whole, allViews(), fewerFiltered);
        }
}

TEST(ShearWarpRenderer, Avx2KernelsRenderTheBaselineImage) {
    // Where the CPU has AVX2 (and GCC on x86-64 built them), the compositing kernels compiled for it
    // (Tuning::avx2Kernels) run the baseline's float operations, VEX-encoded: the same image in both
    // targets and the same counts, bit for bit, in colour and in grey, with both shears and about a volume axis, and
    // in perspective (the per-sample path).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    const double hasAvx2 = __builtin_cpu_supports("avx2") ? 1.0 : 0.0;
#else
    const double hasAvx2 = 0.0;
#endif
    Tuning baselineKernels;
    baselineKernels.avx2Kernels = false;
    auto tookEach = [hasAvx2](const RenderStats& byDefault, const RenderStats& baseline) {
        EXPECT_EQ(byDefault.extra.at("avx2_kernels"), hasAvx2);
        EXPECT_EQ(baseline.extra.at("avx2_kernels"), 0.0);
    };
    RenderSettings settings;
    settings.width = 64;
    settings.height = 56;
    for (const std::vector<Scene>& scenes : {signalAndBallScenes(), greyScenes()})
        for (const Scene& scene : scenes) {
            expectDefaultOptionsGive(scene, baselineKernels, allViews(), tookEach);
            Camera camera = orbitCamera(scene.volume().geometry(), 25.0, -12.0);
            camera.projection = Projection::Perspective;
            TunedShearWarp byDefault, baseline(baselineKernels);
            RenderStats a, b;
            EXPECT_EQ(compareImages(renderWith(byDefault, scene, camera, settings, &a),
                                    renderWith(baseline, scene, camera, settings, &b))
                          .maxAbs,
                      0.0);
            EXPECT_EQ(a.samplesTaken, b.samplesTaken);
            tookEach(a, b);
        }
}

Scene greyed(Scene scene) {
    TransferFunction grey = scene.transferFunction();
    for (auto& [value, rgb] : grey.colorPoints) rgb = glm::dvec3((rgb.r + rgb.g + rgb.b) / 3.0);
    scene.setTransferFunction(grey);
    scene.lights.front().color = glm::dvec3(1.0);
    scene.background = glm::dvec3(0.25);
    return scene;
}

std::vector<Scene> greyScenes() {
    std::vector<Scene> scenes = signalAndBallScenes();
    for (Scene& scene : scenes) scene = greyed(scene);
    return scenes;
}

TEST(ShearWarpRenderer, GreyIntermediateIsTheColourPath) {
    // A grey scene composites and warps luminance and opacity only (Tuning::greyIntermediate), through the
    // same float operations per channel as the colour pixels: the image (both targets) and the counts are the colour
    // path's, bit for bit. Views sheared along both axes (rows read two scanlines: paired shading and four-pixel
    // compositing) and about a volume axis (kAxisViews).
    Tuning colour;
    colour.greyIntermediate = false;
    auto tookGreyPath = [](const RenderStats& grey, const RenderStats& inColour) {
        EXPECT_EQ(grey.extra.at("grey_intermediate"), 1.0);
        EXPECT_EQ(inColour.extra.at("grey_intermediate"), 0.0);
    };
    for (const Scene& scene : greyScenes()) {
        ASSERT_TRUE(scene.tfTable().greyColours());
        expectDefaultOptionsGive(scene, colour, allViews(), tookGreyPath);
        expectOptionsGive(scene, cyclicAxes({}), cyclicAxes(colour), kAlongJOnly, tookGreyPath);
    }
}

TEST(ShearWarpRenderer, GreyIntermediateOnlyWhereEveryColourIsGrey) {
    // A colour in the TF, the light or the background, or a perspective view (whose samples are not shaded once per
    // scanline), keeps colour pixels.
    const Scene grey = greyScenes().front();
    RenderSettings settings;
    settings.width = 32;
    settings.height = 28;
    auto usesGrey = [&](const Scene& scene, Projection projection) {
        RenderStats stats;
        shearWarp(scene, cameraFor(scene.volume().geometry(), {projection, 30, 20, 0, 1}), settings, &stats);
        return stats.extra.at("grey_intermediate") == 1.0;
    };
    EXPECT_TRUE(usesGrey(grey, Projection::Orthographic));
    EXPECT_FALSE(usesGrey(grey, Projection::Perspective));
    Scene colouredBackground = grey;
    colouredBackground.background = glm::dvec3(0.25, 0.25, 0.3);
    EXPECT_FALSE(usesGrey(colouredBackground, Projection::Orthographic));
    Scene colouredLight = grey;
    colouredLight.lights.front().color = glm::dvec3(1.0, 0.9, 1.0);
    EXPECT_FALSE(usesGrey(colouredLight, Projection::Orthographic));
    Scene colouredTf = grey;
    TransferFunction tf = grey.transferFunction();
    tf.colorPoints.front().rgb = glm::dvec3(0.5, 0.5, 0.6);
    colouredTf.setTransferFunction(tf);
    EXPECT_FALSE(usesGrey(colouredTf, Projection::Orthographic));
    Scene unshaded = colouredLight;
    unshaded.material.shade = false;  // the light's colour no longer matters
    EXPECT_TRUE(usesGrey(unshaded, Projection::Orthographic));
}

TEST(ShearWarpRenderer, TransparentTfGivesExactlyTheBackground) {
    auto volume = std::make_shared<const Volume>(makeMarschnerLobb(21));
    Scene scene(volume, constantTf(0.0, glm::dvec3(1.0)));
    scene.background = glm::dvec3(0.3, 0.2, 0.1);
    RenderSettings settings;
    settings.width = settings.height = 32;
    RenderStats stats;
    for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
        const Image image = shearWarp(scene, frameVolume(volume->geometry(), projection), settings, &stats);
        for (const glm::dvec4& p : image.pixels) EXPECT_EQ(p, glm::dvec4(scene.background, 0.0));
        EXPECT_EQ(stats.samplesTaken, 0u);
        EXPECT_EQ(stats.extra.at("rle_voxels"), 0.0);
        // Parallel: nothing reached, so the warp of the occupied box filters no pixel.
        if (projection == Projection::Orthographic) {
            EXPECT_EQ(stats.extra.at("warped_pixels"), 0.0);
        }
    }
}

// --- Mip, MinIp, Average -------------------------------------------------------------------------------------

const char* modeName(CompositeMode mode) {
    switch (mode) {
        case CompositeMode::Mip: return "mip";
        case CompositeMode::MinIp: return "minip";
        case CompositeMode::Average: return "average";
        case CompositeMode::Composite: break;
    }
    return "composite";
}

// Pixels whose 3x3 neighbourhood is covered (alpha 1 under an opaque TF) in both images: away from the box's edge,
// where the warp's footprint straddles it and the two renderers draw the edge differently.
double maxInteriorDifference(const Image& a, const Image& b, int* interiorPixels) {
    double worst = 0.0;
    int count = 0;
    for (int y = 1; y + 1 < a.height; ++y)
        for (int x = 1; x + 1 < a.width; ++x) {
            bool inside = true;
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx)
                    inside = inside && a.at(x + dx, y + dy).a == 1.0 && b.at(x + dx, y + dy).a == 1.0;
            if (!inside) continue;
            ++count;
            for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(a.at(x, y)[c] - b.at(x, y)[c]));
        }
    *interiorPixels = count;
    return worst;
}

TEST(ShearWarpRenderer, ProjectionsOfALinearFieldAreExactInside) {
    // value = x + 2 y + 3 z (scaled to [0, 1]), seen head-on (rays along an index axis). Bilinear resampling in a
    // slice and the warp's bilinear filter reproduce a linear field exactly; along the ray the reference's samples
    // beyond the first and last voxel centres are clamped to them (VoxelGrid::sample), so its maximum and minimum are
    // the values at those centres, which are shear-warp's first and last slice samples, and its length-weighted mean
    // of the clamped line is, by symmetry, their mean, as is the mean of shear-warp's equally spaced slice samples.
    // So inside the box the two agree to float rounding (values <= 1, a sum of <= 17 samples: 1e-5 is ample).
    VolumeGeometry g;
    g.dims = glm::ivec3(17, 13, 11);
    const double scale = 1.0 / (16 + 2 * 12 + 3 * 10);
    auto volume = makeFloatVolume(g, [&](int i, int j, int k) { return scale * (i + 2 * j + 3 * k); });
    Scene scene(volume, greyRampTf(0.0, 1.0));  // opaque, red = value
    RenderSettings settings;
    settings.width = settings.height = 48;
    settings.stepVoxels = 0.125;
    for (double azimuth : {0.0, 90.0}) {
        Camera camera = frameVolume(g);
        camera.azimuthDegrees = azimuth;
        for (CompositeMode mode : {CompositeMode::Mip, CompositeMode::MinIp, CompositeMode::Average}) {
            settings.mode = mode;
            RenderStats stats;
            const Image sw = shearWarp(scene, camera, settings, &stats);
            const Image ref = reference(scene, camera, settings);
            int interior = 0;
            const double worst = maxInteriorDifference(sw, ref, &interior);
            std::printf("linear field %s, az %.0f: %d interior pixels, max difference %.2e\n", modeName(mode), azimuth,
                        interior, worst);
            EXPECT_GT(interior, 100);
            EXPECT_LT(worst, 1e-5) << modeName(mode) << " az " << azimuth;
            EXPECT_GT(stats.samplesTaken, 0u);
        }
    }
}

TEST(ShearWarpRenderer, ProjectionsMatchTheReference) {
    // ML's signal reduced along the ray, then classified: a grey ramp (red = value) and one whose opacity falls to 0
    // above 0.7, so that a ray's largest value can be transparent: the TF must apply after the reduction, and a MIP
    // that skipped transparent voxels would show the largest visible value there instead.
    auto volume = makeMarschnerLobbVolume(33);
    TransferFunction window;
    window.opacityPoints = {{0.0, 0.2}, {0.6, 1.0}, {0.7, 0.0}, {1.0, 0.0}};
    window.colorPoints = {{0.0, glm::dvec3(0.1, 0.2, 0.9)}, {1.0, glm::dvec3(1.0, 0.9, 0.2)}};
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    settings.stepVoxels = 0.25;
    struct View {
        Projection projection;
        double azimuth, elevation;
    };
    const View views[] = {{Projection::Orthographic, 0, 0}, {Projection::Orthographic, 27, 19},
                          {Projection::Perspective, -50, 30}};
    // Limits: about 1.3x the largest RMSE measured over the three views when the test was written (printed below;
    // grey: MIP 0.063, MinIP 0.062, average 0.060; window TF: MIP 0.034, average 0.024). Most of it is the box's
    // edge, where the grey ramp is opaque against the background: the warp's bilinear footprint blends the edge
    // over about two final pixels (the intermediate image has one pixel per voxel, 33 here, magnified to 64) where
    // the reference's rays either hit the box or miss it. The rest is the method's: one sample per slice, where the
    // reference takes four per voxel, so a MIP of ML's near-Nyquist rings finds slightly lower maxima.
    struct Case {
        CompositeMode mode;
        bool windowTf;
        double rmseLimit;
    };
    const Case cases[] = {{CompositeMode::Mip, false, 0.082},    {CompositeMode::Mip, true, 0.045},
                          {CompositeMode::MinIp, false, 0.081},  {CompositeMode::Average, false, 0.078},
                          {CompositeMode::Average, true, 0.032}};
    for (const Case& cs : cases) {
        Scene scene(volume, cs.windowTf ? window : greyRampTf(0.0, 1.0));
        scene.background = glm::dvec3(0.2, 0.1, 0.0);
        settings.mode = cs.mode;
        for (const View& v : views) {
            Camera camera = orbitCamera(volume->geometry(), v.azimuth, v.elevation, v.projection);
            const Image sw = shearWarp(scene, camera, settings);
            const Image ref = reference(scene, camera, settings);
            const ImageDifference d = compareImages(sw, ref);
            std::printf("ML 33^3 %s%s %s az %.0f el %.0f: %s\n", modeName(cs.mode), cs.windowTf ? " (window TF)" : "",
                        v.projection == Projection::Perspective ? "perspective" : "parallel", v.azimuth, v.elevation,
                        describe(d).c_str());
            EXPECT_TRUE(allFiniteInUnitRange(sw));
            EXPECT_LT(d.rmse, cs.rmseLimit) << modeName(cs.mode);
            if (cs.mode == CompositeMode::Mip && v.azimuth == 27) {
                writeImage(sw, imageDirectory() / (cs.windowTf ? "ml_mip_window_shearwarp.png" : "ml_mip_shearwarp.png"));
                writeImage(ref, imageDirectory() / (cs.windowTf ? "ml_mip_window_reference.png" : "ml_mip_reference.png"));
            }
        }
    }
}

TEST(ShearWarpRenderer, AMipWhoseMaximumIsTransparentShowsTheBackground) {
    // A ball: value 200 inside, 0 outside, a one-voxel linear edge between (core/generators.h). TF: 0 and 200 up
    // transparent, the values between opaque. Every ray through the ball's middle has 200 as its maximum, so MIP
    // shows the background there, exactly; a MIP over the visible voxels only would show the edge's values.
    auto volume = std::make_shared<const Volume>(makeBall(32));
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {1.0, 1.0}, {199.0, 1.0}, {200.0, 0.0}, {255.0, 0.0}};
    tf.colorPoints = {{0.0, glm::dvec3(1.0)}, {255.0, glm::dvec3(1.0)}};
    Scene scene(volume, tf);
    scene.background = glm::dvec3(0.0, 0.0, 1.0);
    RenderSettings settings;
    settings.width = settings.height = 32;
    settings.mode = CompositeMode::Mip;
    const Image sw = shearWarp(scene, frameVolume(volume->geometry()), settings);
    const Image ref = reference(scene, frameVolume(volume->geometry()), settings);
    for (int y = 12; y < 20; ++y)
        for (int x = 12; x < 20; ++x) {
            EXPECT_EQ(sw.at(x, y), glm::dvec4(scene.background, 0.0)) << x << "," << y;
            EXPECT_EQ(ref.at(x, y), glm::dvec4(scene.background, 0.0)) << x << "," << y;
        }
}

TEST(ShearWarpRenderer, ProjectionsAreBitIdenticalForAnyThreadCount) {
    auto volume = makeMarschnerLobbVolume(21);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = 40;
    settings.height = 56;
    for (CompositeMode mode : {CompositeMode::Mip, CompositeMode::MinIp, CompositeMode::Average})
        for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
            Camera camera = orbitCamera(volume->geometry(), 25, -12, projection);
            settings.mode = mode;
            std::vector<Image> images;
            for (int threads : {1, 2, 3}) {
                settings.threads = threads;
                images.push_back(shearWarp(scene, camera, settings));
            }
            EXPECT_TRUE(identical(images[0], images[1])) << modeName(mode);
            EXPECT_TRUE(identical(images[0], images[2])) << modeName(mode);
        }
}

TEST(ShearWarpRenderer, SkipsTransparentAndOccludedWorkWithoutChangingTheImage) {
    // An opaque ball: most of the box is transparent (skipped by the RLE), and the back of the ball is hidden
    // (skipped by the opaque-pixel links).
    auto volume = std::make_shared<const Volume>(makeBall(48));
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {50.0, 0.0}, {100.0, 1.0}, {255.0, 1.0}};
    tf.colorPoints = {{0.0, glm::dvec3(1.0, 0.8, 0.6)}, {255.0, glm::dvec3(1.0, 0.8, 0.6)}};
    Scene scene(volume, tf);
    RenderSettings settings;
    settings.width = settings.height = 48;
    Camera camera = frameVolume(volume->geometry());
    camera.azimuthDegrees = 20;
    RenderStats stats;
    const Image image = shearWarp(scene, camera, settings, &stats);
    std::printf("ball: %llu samples, %.0f skipped as transparent, %.0f as occluded\n",
                (unsigned long long)stats.samplesTaken, stats.extra.at("skipped_transparent"),
                stats.extra.at("skipped_occluded"));
    EXPECT_GT(stats.extra.at("skipped_transparent"), double(stats.samplesTaken));
    EXPECT_GT(stats.extra.at("skipped_occluded"), 0.0);
    EXPECT_EQ(stats.samplesSkipped,
              std::uint64_t(stats.extra.at("skipped_transparent") + stats.extra.at("skipped_occluded")));
    // With links disabled (never opaque), the image differs by at most what the opacity threshold allows.
    Tuning noLinks;
    noLinks.opaqueAlpha = 2.0;
    TunedShearWarp plain(noLinks);
    RenderStats plainStats;
    const Image reference = renderWith(plain, scene, camera, settings, &plainStats);
    EXPECT_EQ(plainStats.extra.at("skipped_occluded"), 0.0);
    EXPECT_GT(plainStats.samplesTaken, stats.samplesTaken);
    // 1 - opaqueAlpha of the brightest shaded colour (ambient + diffuse + specular = 1.2).
    EXPECT_LE(compareImages(image, reference).maxAbs, (1.0 - Tuning{}.opaqueAlpha) * 1.2 + 1e-6);
    // Rows that read two scanlines too (elevation 25: sheared along both axes), in colour and grey: with no pixel
    // opaque, every pixel a voxel reaches is sampled, none counted as occluded.
    camera.elevationDegrees = 25;
    for (bool grey : {false, true}) {
        renderWith(plain, grey ? greyed(scene) : scene, camera, settings, &plainStats);
        EXPECT_EQ(plainStats.extra.at("grey_intermediate"), grey ? 1.0 : 0.0);
        EXPECT_EQ(plainStats.extra.at("skipped_occluded"), 0.0);
        EXPECT_GT(plainStats.samplesTaken, 0u);
    }
}

TEST(RleVolume, SlicesRecordTheExtentOfTheirVoxels) {
    // A box of non-transparent voxels, x in [5, 9], y in [3, 11], z in [2, 7], in a transparent 20 x 16 x 12 volume,
    // encoded with i, j, k = x, y, z: each slice through the box holds them in padded scanlines [4, 13) (pad voxels at
    // j = -1 and j = ny repeat the edges, so padded scanline j + 1 holds j) at padded positions [6, 11) along i; the
    // other slices hold none, and record empty extents. The warp of the occupied box relies on these.
    VolumeGeometry g;
    g.dims = glm::ivec3(20, 16, 12);
    auto volume = makeFloatVolume(g, [](int i, int j, int k) {
        return i >= 5 && i <= 9 && j >= 3 && j <= 11 && k >= 2 && k <= 7 ? 200.0 : 0.0;
    });
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {50.0, 0.0}, {100.0, 0.5}, {200.0, 0.5}};
    const Scene scene(volume, tf);
    ClassifiedVolume classified;
    classified.classify(*volume, scene.tfTable(), 0.0, 1);
    for (int gap : {0, 16}) {
        RleVolume rle;
        rle.build(classified, glm::ivec3(0, 1, 2), gap, 1);
        for (int k = 0; k < g.dims.z; ++k) {
            const RleSlice& s = rle.slice(k);
            SCOPED_TRACE(testing::Message() << "slice " << k << " gap " << gap);
            if (k >= 2 && k <= 7) {
                EXPECT_EQ(s.occupiedBegin, 4);
                EXPECT_EQ(s.occupiedEnd, 13);
                EXPECT_EQ(s.occupiedIBegin, 6);
                EXPECT_EQ(s.occupiedIEnd, 11);
            } else {
                EXPECT_EQ(s.occupiedBegin, s.occupiedEnd);
                EXPECT_EQ(s.occupiedIBegin, s.occupiedIEnd);
            }
        }
    }
}

TEST(ShearWarpRenderer, FilledGapsChangeNoPixel) {
    // Stripes along z, two voxels on and three off. With gaps of up to three voxels filled (Tuning::
    // maxFilledGap), a head-on view's copy (principal axis y, scanlines along z) has one non-transparent run per
    // padded scanline: 3 runs a scanline (transparent, non-transparent, transparent) instead of one per stripe; with
    // gaps of up to two, the runs of none. At every view, parallel and perspective, in colour and grey, with and
    // without early termination, the image is the unfilled one's, bit for bit, and the filled render samples the zero
    // voxels too.
    VolumeGeometry g;
    g.dims = glm::ivec3(12, 14, 23);
    auto volume = makeFloatVolume(g, [](int i, int j, int k) { return k % 5 < 2 ? 100.0 + 5.0 * i + 3.0 * j : 0.0; });
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {50.0, 0.0}, {100.0, 0.3}, {200.0, 0.8}};
    tf.colorPoints = {{0.0, glm::dvec3(0.2, 0.5, 1.0)}, {200.0, glm::dvec3(1.0, 0.7, 0.3)}};
    std::vector<Scene> scenes = signalAndBallScenes();
    scenes.push_back(Scene(volume, tf));
    scenes.push_back(greyed(scenes.back()));
    Tuning unfilled, shorter, upToThree;
    unfilled.maxFilledGap = 0;
    shorter.maxFilledGap = 2;
    upToThree.maxFilledGap = 3;
    RenderSettings settings;
    settings.width = 64;
    settings.height = 56;
    {
        // The cyclic order of the axes: scanlinesAlongShear would take this unsheared view's scanlines along the
        // image's rows (x), across the stripes.
        const Camera headOn = orbitCamera(g, 0.0, 0.0);
        RenderStats none, two, three;
        Tuning cyclicUnfilled = unfilled, cyclicShorter = shorter, cyclicUpToThree = upToThree;
        for (Tuning* t : {&cyclicUnfilled, &cyclicShorter, &cyclicUpToThree}) t->scanlinesAlongShear = false;
        TunedShearWarp a(cyclicUnfilled), b(cyclicShorter), c(cyclicUpToThree);
        renderWith(a, scenes[2], headOn, settings, &none);
        renderWith(b, scenes[2], headOn, settings, &two);
        renderWith(c, scenes[2], headOn, settings, &three);
        ASSERT_EQ(none.extra.at("principal_axis"), 1.0);
        const double scanlines = (g.dims.x + 2) * g.dims.y;  // padded, along z: j = x, k = y
        EXPECT_EQ(three.extra.at("rle_runs"), 3.0 * scanlines);
        EXPECT_EQ(two.extra.at("rle_runs"), none.extra.at("rle_runs"));
        EXPECT_GT(none.extra.at("rle_runs"), three.extra.at("rle_runs"));
        // Each padded scanline holds the pad voxel before z = 0 and 5 stripes of 2 (z = 20, 21 the last, then z = 22
        // and its pad, transparent): 11 voxels, and 4 gaps of 3 filled.
        EXPECT_EQ(none.extra.at("rle_voxels"), 11.0 * scanlines);
        EXPECT_EQ(three.extra.at("rle_voxels"), 23.0 * scanlines);
    }
    int filledViews = 0;
    for (const Scene& scene : scenes) {
        for (const auto& [azimuth, elevation] : allViews()) {
            for (const Projection projection : {Projection::Orthographic, Projection::Perspective}) {
                for (bool terminate : {false, true}) {
                    settings.earlyTermination = terminate;
                    settings.terminationAlpha = 0.6;
                    const Camera camera = orbitCamera(scene.volume().geometry(), azimuth, elevation, projection);
                    SCOPED_TRACE(testing::Message() << "az " << azimuth << " el " << elevation << " perspective "
                                                    << (projection == Projection::Perspective) << " terminate "
                                                    << terminate);
                    RenderStats unfilledStats, filledStats;
                    TunedShearWarp plain(unfilled), filled;
                    const Image a = renderWith(plain, scene, camera, settings, &unfilledStats);
                    const Image b = renderWith(filled, scene, camera, settings, &filledStats);
                    EXPECT_EQ(compareImages(a, b).maxAbs, 0.0);
                    EXPECT_GE(filledStats.extra.at("rle_voxels"), unfilledStats.extra.at("rle_voxels"));
                    EXPECT_LE(filledStats.extra.at("rle_runs"), unfilledStats.extra.at("rle_runs"));
                    EXPECT_GE(filledStats.samplesTaken, unfilledStats.samplesTaken);
                    EXPECT_EQ(filledStats.samplesTaken + filledStats.samplesSkipped,
                              unfilledStats.samplesTaken + unfilledStats.samplesSkipped);
                    filledViews += filledStats.extra.at("rle_runs") < unfilledStats.extra.at("rle_runs");
                    Rgba8Image aBytes, bBytes;
                    shearwarp::renderInto(plain, scene, camera, settings, unfilledStats, aBytes);
                    shearwarp::renderInto(filled, scene, camera, settings, filledStats, bBytes);
                    EXPECT_EQ(aBytes.pixels, bBytes.pixels);
                }
            }
        }
    }
    EXPECT_GT(filledViews, 20);
    Tuning bad;
    bad.maxFilledGap = -1;
    EXPECT_THROW(TunedShearWarp{bad}, UsageError);
}

// --- Transfer-function changes and camera moves ---------------------------------------------------------------

TEST(ShearWarpRenderer, OpacityThresholdDropsExactlyTheVoxelsAtOrBelowIt) {
    // ML under its composite TF: the voxels kept are those whose classified opacity (TfTable::lookup of the voxel's
    // value, at zero gradient) is above the threshold, counted here independently (ML's TF has no gradient axis); the image stays within the
    // opacity left out. A threshold outside [0, 1) is a usage error.
    auto volume = makeMarschnerLobbVolume(21);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 32;
    const Camera camera = frameVolume(volume->geometry());
    std::vector<Image> images;
    for (double threshold : {0.0, 0.05}) {
        std::uint64_t expected = 0;
        for (int k = 0; k < 21; ++k)
            for (int j = 0; j < 21; ++j)
                for (int i = 0; i < 21; ++i)
                    {
                        // kept: above the threshold, and not 0 once quantized to 16 bits (ClassifiedVoxel)
                        const double a = scene.tfTable().lookup(volume->value(i, j, k), 0.0).a;
                        expected += a > threshold && std::lround(a * 65535.0) > 0;
                    }
        ShearWarpOptions options;
        options.opacityThreshold = threshold;
        ShearWarpRenderer renderer(options);
        RenderStats stats;
        images.push_back(renderWith(renderer, scene, camera, settings, &stats));
        std::printf("threshold %.2f: %.0f voxels kept (expected %llu)\n", threshold,
                    stats.extra.at("nontransparent_voxels"), (unsigned long long)expected);
        EXPECT_EQ(stats.extra.at("nontransparent_voxels"), double(expected));
        EXPECT_GT(expected, 0u);
    }
    EXPECT_FALSE(identical(images[0], images[1]));
    // Each dropped voxel had opacity <= 0.05 per unit distance; a ray crosses at most 2 * 21 sample spacings of them.
    EXPECT_LT(compareImages(images[0], images[1]).maxAbs, 1.0 - std::pow(1.0 - 0.05, 2 * 21));
    for (double bad : {-0.1, 1.0, std::nan("")}) {
        ShearWarpOptions options;
        options.opacityThreshold = bad;
        EXPECT_THROW(ShearWarpRenderer{options}, UsageError);
    }
}

TEST(ShearWarpRenderer, TfChangeEncodesOnlyTheSlicesItChanges) {
    // value = j (the index axis a head-on view looks along, so k of the run-length encoding). A TF change above
    // value 15.5 changes only the bricks of j = 16..23: the slices of the other two brick layers keep their
    // encoding, and the image is what a fresh renderer draws.
    VolumeGeometry g;
    g.dims = glm::ivec3(20, 24, 18);
    auto volume = makeFloatVolume(g, [](int, int j, int) { return double(j); });
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.05}, {15.5, 0.05}, {23.0, 0.1}};
    tf.colorPoints = {{0.0, glm::dvec3(0.2, 0.5, 1.0)}, {23.0, glm::dvec3(1.0, 0.5, 0.2)}};
    Scene scene(volume, tf);
    RenderSettings settings;
    settings.width = settings.height = 32;
    const Camera camera = frameVolume(g);
    ShearWarpRenderer renderer;
    RenderStats first, changed;
    renderWith(renderer, scene, camera, settings, &first);
    ASSERT_EQ(first.extra.at("principal_axis"), 1.0);
    EXPECT_EQ(first.extra.at("encoded_slices"), 24.0);
    tf.opacityPoints.back().y = 0.6;
    scene.setTransferFunction(tf);
    const Image incremental = renderWith(renderer, scene, camera, settings, &changed);
    EXPECT_EQ(changed.extra.at("encoded_slices"), 8.0);
    EXPECT_TRUE(identical(incremental, shearWarp(scene, camera, settings)));
}

TEST(ClassifiedVolume, ClassificationByStoredValueMatchesALookupPerVoxel) {
    // int16 voxels are classified once per stored value and copied; float voxels are looked up one by one. The same
    // values (exact in both types, with a slope and intercept) must give the same classified voxels, bit for bit.
    VolumeGeometry g;
    g.dims = glm::ivec3(19, 12, 10);  // not a multiple of the brick size
    auto stored = [](int i, int j, int k) { return double((i * 37 + j * 11 + k * 5) % 300 - 100); };
    const ValueMapping mapping{0.5, -20.0};
    auto asInt16 = makeVolume<std::int16_t>(g, stored, mapping);
    auto asFloat = makeFloatVolume(g, [&](int i, int j, int k) { return mapping.apply(stored(i, j, k)); });
    TransferFunction tf;
    tf.opacityPoints = {{-80.0, 0.0}, {-30.0, 0.0}, {20.0, 0.6}, {60.0, 0.2}, {100.0, 0.9}};
    tf.colorPoints = {{-80.0, glm::dvec3(0.2, 0.3, 0.9)}, {100.0, glm::dvec3(1.0, 0.7, 0.1)}};
    const Scene scene(asFloat, tf);
    ClassifiedVolume a, b;
    a.classify(*asInt16, scene.tfTable(), 0.0, 2);
    b.classify(*asFloat, scene.tfTable(), 0.0, 2);
    ASSERT_EQ(a.nonTransparentVoxels(), b.nonTransparentVoxels());
    EXPECT_GT(a.nonTransparentVoxels(), 0u);
    int compared = 0;
    for (int k = 0; k < g.dims.z; ++k)
        for (int j = 0; j < g.dims.y; ++j)
            for (int i = 0; i < g.dims.x; ++i) {
                const std::optional<ClassifiedVoxel> va = a.voxel({i, j, k});
                const std::optional<ClassifiedVoxel> vb = b.voxel({i, j, k});
                ASSERT_EQ(va.has_value(), vb.has_value()) << i << "," << j << "," << k;
                if (!va) continue;
                ++compared;
                for (int c = 0; c < 4; ++c) EXPECT_EQ(va->premultiplied[c], vb->premultiplied[c]);
                EXPECT_EQ(va->normal, vb->normal);
            }
    EXPECT_GT(compared, 100);
}

TEST(ShearWarpRenderer, TfChangeReclassifiesOnlyWhatChangesAndCameraMovesReclassifyNothing) {
    auto volume = std::make_shared<const Volume>(makeSheppLogan(64));
    const ValueRange range = volume->range();
    TransferFunction tf;
    const double mid = range.min + 0.5 * range.width();
    tf.opacityPoints = {{range.min, 0.0}, {range.min + 0.1 * range.width(), 0.0}, {mid, 0.3}, {range.max, 0.6}};
    tf.colorPoints = {{range.min, glm::dvec3(0.9, 0.5, 0.3)}, {range.max, glm::dvec3(1.0)}};
    Scene scene(volume, tf);
    RenderSettings settings;
    settings.width = settings.height = 48;
    Camera camera = frameVolume(volume->geometry());
    camera.azimuthDegrees = 10;
    // Wide encodings (which hold colours, so that a colour change re-encodes): the Shepp-Logan phantom's voxels are
    // integers, which would be encoded compactly (TfEditOfCompactVoxelsEncodesOnlyWhereVisibilityChanges).
    Tuning wide;
    wide.compactVoxels = false;
    TunedShearWarp renderer(wide);
    RenderStats first, moved, changed;
    renderWith(renderer, scene, camera, settings, &first);
    EXPECT_GT(first.extra.count("tf_change_ms"), 0u);

    // A camera move within the same principal axis: no classification, no encoding.
    camera.azimuthDegrees = 20;
    renderWith(renderer, scene, camera, settings, &moved);
    for (const auto& [stage, ms] : moved.stageMilliseconds) EXPECT_NE(stage, "classify");

    // Changing only the upper half of the opacity ramp: bricks whose values stay below it keep their classification.
    tf.opacityPoints.back().y = 0.9;
    scene.setTransferFunction(tf);
    const Image incremental = renderWith(renderer, scene, camera, settings, &changed);
    std::printf("TF change: %.0f bricks reclassified, %.0f kept, %.0f transparent, latency %.2f ms\n",
                changed.extra.at("reclassified_bricks"), changed.extra.at("kept_bricks"),
                changed.extra.at("transparent_bricks"), changed.extra.at("tf_change_ms"));
    ASSERT_EQ(changed.extra.at("compact_voxels"), 0.0);
    EXPECT_GT(changed.extra.at("kept_bricks"), 0.0);
    EXPECT_GT(changed.extra.at("reclassified_bricks"), 0.0);
    std::printf("TF change: %.0f of 64 slices encoded again\n", changed.extra.at("encoded_slices"));
    EXPECT_GT(changed.extra.at("encoded_slices"), 0.0);
    // And the result is exactly what a fresh renderer draws with the new TF.
    EXPECT_TRUE(identical(incremental, shearWarp(scene, camera, settings)));
}

TEST(ShearWarpRenderer, TfEditOfCompactVoxelsEncodesOnlyWhereVisibilityChanges) {
    // uint8 voxels, value = 10 + 8 (j / 8) + (i + k) % 8: brick layer b along y holds values [10 + 8 b, 17 + 8 b].
    // A compact encoding (CompactVoxel) holds stored values, their colours looked up while shading: an edit that
    // changes colours and opacities but no voxel's visibility re-encodes nothing and reclassifies no brick; one that
    // makes layer 2's values transparent re-encodes only the slices of that layer (a head-on view encodes along y).
    // Each image is what a fresh renderer draws.
    VolumeGeometry g;
    g.dims = glm::ivec3(20, 32, 18);
    auto volume = makeVolume<std::uint8_t>(g, [](int i, int j, int k) { return 10.0 + 8 * (j / 8) + (i + k) % 8; });
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {9.0, 0.0}, {10.0, 0.05}, {41.0, 0.1}, {42.0, 0.0}};
    tf.colorPoints = {{10.0, glm::dvec3(0.2, 0.5, 1.0)}, {41.0, glm::dvec3(1.0, 0.5, 0.2)}};
    Scene scene(volume, tf);
    RenderSettings settings;
    settings.width = settings.height = 32;
    const Camera camera = frameVolume(g);
    ShearWarpRenderer renderer;
    RenderStats first, recoloured, cleared;
    renderWith(renderer, scene, camera, settings, &first);
    ASSERT_EQ(first.extra.at("principal_axis"), 1.0);
    ASSERT_EQ(first.extra.at("compact_voxels"), 1.0);
    EXPECT_EQ(first.extra.at("encoded_slices"), 32.0);
    const double visible = first.extra.at("nontransparent_voxels");
    EXPECT_EQ(visible, 20.0 * 32 * 18);

    tf.opacityPoints[3].y = 0.6;
    tf.colorPoints[0].rgb = glm::dvec3(0.9, 0.9, 0.1);
    scene.setTransferFunction(tf);
    Image image = renderWith(renderer, scene, camera, settings, &recoloured);
    EXPECT_EQ(recoloured.extra.at("encoded_slices"), 0.0);
    EXPECT_EQ(recoloured.extra.at("reclassified_bricks"), 0.0);
    EXPECT_EQ(recoloured.extra.at("nontransparent_voxels"), visible);
    EXPECT_TRUE(identical(image, shearWarp(scene, camera, settings)));

    // Values 26..33 (brick layer 2) transparent; 25 (layer 1's top) and 34 (layer 3's) stay visible.
    tf.opacityPoints = {{0.0, 0.0}, {9.0, 0.0}, {10.0, 0.05}, {25.0, 0.1}, {25.5, 0.0}, {33.5, 0.0}, {34.0, 0.1},
                        {41.0, 0.6}, {42.0, 0.0}};
    scene.setTransferFunction(tf);
    image = renderWith(renderer, scene, camera, settings, &cleared);
    EXPECT_EQ(cleared.extra.at("encoded_slices"), 8.0);
    EXPECT_EQ(cleared.extra.at("nontransparent_voxels"), visible - 20.0 * 8 * 18);
    EXPECT_TRUE(identical(image, shearWarp(scene, camera, settings)));
}

TEST(ShearWarpRenderer, CompactVoxelsGiveTheWideEncodingsImage) {
    // Integer voxels under a 1D table are encoded as (stored value, normal) and their colours looked up while shading
    // (Tuning::compactVoxels); the wide encoding holds each voxel's colour. The same images (both targets) and
    // counts, bit for bit: an int16 volume with colours (colour pixels, and perspective views: the per-sample path),
    // the grey ball (grey intermediate), and the CT head under ct-bone when it is here.
    Tuning wide;
    wide.compactVoxels = false;
    auto tookCompact = [](const RenderStats& compact, const RenderStats& other) {
        EXPECT_EQ(compact.extra.at("compact_voxels"), 1.0);
        EXPECT_EQ(other.extra.at("compact_voxels"), 0.0);
        EXPECT_EQ(compact.extra.at("rle_voxels"), other.extra.at("rle_voxels"));
    };
    VolumeGeometry g;
    g.dims = glm::ivec3(26, 22, 19);
    g.spacing = glm::dvec3(1.0, 1.2, 0.9);
    auto volume = makeVolume<std::int16_t>(
        g,
        [](int i, int j, int k) {
            const double r = glm::length(glm::dvec3(i - 12.5, j - 10.0, k - 9.0));
            return std::round(900.0 - 60.0 * r + 40.0 * std::sin(0.7 * i + 0.3 * j));
        },
        ValueMapping{0.5, -100.0});
    TransferFunction tf;
    tf.opacityPoints = {{-400.0, 0.0}, {0.0, 0.0}, {120.0, 0.3}, {250.0, 0.05}, {400.0, 0.9}};
    tf.colorPoints = {{0.0, glm::dvec3(0.9, 0.3, 0.1)}, {200.0, glm::dvec3(0.2, 0.8, 0.4)},
                      {400.0, glm::dvec3(1.0, 1.0, 0.8)}};
    Scene scene(volume, tf);
    scene.lights.front().color = glm::dvec3(1.0, 0.8, 0.6);
    expectDefaultOptionsGive(scene, wide, allViews(), tookCompact);
    const Scene ball = greyScenes().back();
    ASSERT_EQ(ball.volume().scalarType(), ScalarType::UInt8);
    expectDefaultOptionsGive(ball, wide, kBothShears, [&](const RenderStats& compact, const RenderStats& other) {
        tookCompact(compact, other);
        EXPECT_EQ(compact.extra.at("grey_intermediate"), 1.0);
    });

    std::vector<Scene> scenes = {scene};
    if (const std::filesystem::path path = ctHeadPath(); !path.empty()) {
        const Preset bone = findPreset("ct-bone");
        scenes.emplace_back(std::make_shared<const Volume>(readVolume(path)), bone.transferFunction, bone.material);
    } else {
        std::printf("the CT head is not here (scripts/fetch-data.sh): only the analytic volume\n");
    }
    for (const Scene& s : scenes) {
        TunedShearWarp compact, other(wide);
        RenderSettings settings;
        settings.width = settings.height = 96;
        for (Projection projection : {Projection::Orthographic, Projection::Perspective})
            for (double azimuth : {30.0, 100.0}) {
                SCOPED_TRACE(testing::Message() << "projection " << int(projection) << " az " << azimuth);
                const Camera camera = orbitCamera(s.volume().geometry(), azimuth, 15.0, projection);
                RenderStats a, b;
                const Image imageA = renderWith(compact, s, camera, settings, &a);
                const Image imageB = renderWith(other, s, camera, settings, &b);
                tookCompact(a, b);
                EXPECT_EQ(a.samplesTaken, b.samplesTaken);
                EXPECT_GT(a.samplesTaken, 0u);
                EXPECT_TRUE(identical(imageA, imageB));
            }
    }
}

TEST(ClassifiedVolume, TfEditsReclassifyOnlyTheBricksWhoseRangeTheyMeet) {
    // The min-max brick index (VolPack's vpCreateMinMaxOctree, one level): value = 100 bx + (i + j + k) % 8 in brick
    // column bx = i / 8, so the 4 bricks of each column hold exactly the values [100 bx, 100 bx + 7]. Each edit
    // moves opacity points between two others, which changes the table only between those two:
    //   outside: between 150 and 190, where no brick has values: every brick kept, none reclassified;
    //   inside:  the points at 202 and 204 (a dip to 0 in column 2's values: its voxels of value 203 transparent):
    //            those 4 bricks reclassified, the 4 x 64 voxels of value 203 visible (their normals computed only
    //            now), the others untouched;
    //   clear:   columns 1's points to 0: its 4 bricks become transparent, the others untouched.
    // After each edit the renderer that followed them draws what a fresh one draws, bit for bit, at two views (one
    // of them encoded only after the edits), for int16 voxels (classified by stored value) and float ones.
    VolumeGeometry g;
    g.dims = glm::ivec3(24, 16, 16);
    auto value = [](int i, int j, int k) { return 100.0 * (i / 8) + double((i % 8 + j % 8 + k % 8) % 8); };
    TransferFunction initial;
    initial.opacityPoints = {{0.0, 0.1},  {10.0, 0.1},  {90.0, 0.0},  {100.0, 0.2}, {107.0, 0.2}, {117.0, 0.0},
                        {150.0, 0.0}, {170.0, 0.0}, {190.0, 0.0}, {200.0, 0.3}, {202.0, 0.0}, {204.0, 0.0},
                               {207.0, 0.3}};
    initial.colorPoints = {{0.0, glm::dvec3(0.9, 0.5, 0.3)}, {207.0, glm::dvec3(0.4, 0.8, 1.0)}};
    RenderSettings settings;
    settings.width = settings.height = 40;
    const Camera front = orbitCamera(g, 20.0, 10.0), side = orbitCamera(g, 100.0, 10.0);
    for (const auto& volume : {makeVolume<std::int16_t>(g, value), makeFloatVolume(g, value)}) {
        SCOPED_TRACE(volume->scalarType() == ScalarType::Float32 ? "float" : "int16");
        TransferFunction tf = initial;
        Scene scene(volume, tf);
        ClassifiedVolume classified;
        ShearWarpRenderer renderer;
        ClassifiedVolume::Stats stats = classified.classify(*volume, scene.tfTable(), 0.0, 2);
        ASSERT_EQ(stats.bricks, 12);
        EXPECT_EQ(stats.reclassifiedBricks, 12);
        renderWith(renderer, scene, front, settings);
        auto revisions = [&] {
            std::vector<std::uint64_t> r;
            for (int b = 0; b < 12; ++b) r.push_back(classified.brickRevision(b));
            return r;
        };
        auto column = [&](int b) { return b % 3; };  // brick dims 3 x 2 x 2, x fastest
        struct Edit {
            const char* name;
            std::vector<std::pair<double, double>> points;  // (x, new y)
            int changedColumn;                              // -1: none
            int reclassified, transparent;
        };
        const std::vector<Edit> edits = {{"outside", {{170.0, 0.4}}, -1, 0, 0},
                                         {"inside", {{202.0, 0.6}, {204.0, 0.6}}, 2, 4, 0},
                                         {"clear", {{100.0, 0.0}, {107.0, 0.0}}, 1, 0, 4}};
        for (const Edit& edit : edits) {
            SCOPED_TRACE(edit.name);
            for (const auto& [x, y] : edit.points)
                for (ScalarPoint& p : tf.opacityPoints)
                    if (p.x == x) p.y = y;
            scene.setTransferFunction(tf);
            const std::vector<std::uint64_t> old = revisions();
            const std::uint64_t visibleBefore = classified.nonTransparentVoxels();
            stats = classified.classify(*volume, scene.tfTable(), 0.0, 2);
            if (edit.changedColumn == 2) {
                EXPECT_EQ(classified.nonTransparentVoxels(), visibleBefore + 4 * 64);
            }
            EXPECT_FALSE(stats.unchanged);
            EXPECT_EQ(stats.reclassifiedBricks, edit.reclassified);
            EXPECT_EQ(stats.transparentBricks, edit.transparent);
            const std::vector<std::uint64_t> now = revisions();
            for (int b = 0; b < 12; ++b)
                EXPECT_EQ(now[b] != old[b], column(b) == edit.changedColumn) << "brick " << b;
            for (const Camera& camera : {front, side}) {
                const Image incremental = renderWith(renderer, scene, camera, settings);
                EXPECT_TRUE(identical(incremental, shearWarp(scene, camera, settings)));
            }
        }
        // Columns 0 and 2 are visible throughout now (203 at opacity 0.6), column 1 not at all.
        EXPECT_EQ(classified.nonTransparentVoxels(), 2u * 8 * 16 * 16);
    }
}

TEST(ClassifiedVolume, NormalsFollowTheScenesLargestGradient) {
    // A linear ramp along x (gradient 1 per voxel, spacing 1) has a usable normal everywhere by the volume's own
    // largest gradient (also 1). Spanning a volume whose largest gradient is 2e6 (Scene::setSpan), the threshold
    // kMinGradientFraction x 2e6 = 2 is above it: no voxel has a normal, as the post-classified path and the reference
    // take it from the same scene. Back without the span, the normals return.
    VolumeGeometry g;
    g.dims = glm::ivec3(12, 10, 9);
    auto volume = makeFloatVolume(g, [](int i, int, int) { return double(i); });
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.3}, {11.0, 0.3}};
    Scene scene(volume, tf);
    ASSERT_FALSE(scene.spanMaxGradientMagnitude().has_value());
    scene.setSpan(volume->range(), 2e6);
    ASSERT_EQ(scene.spanMaxGradientMagnitude(), std::optional<double>(2e6));
    ClassifiedVolume classified;
    auto normalAt = [&](const glm::ivec3& v) {
        const std::optional<ClassifiedVoxel> c = classified.voxel(v);
        return c ? int(c->normal) : -1;
    };
    for (int pass = 0; pass < 3; ++pass) {
        const bool spanned = pass == 1;
        classified.classify(*volume, scene.tfTable(), 0.0, 1, true,
                            spanned ? scene.spanMaxGradientMagnitude() : std::nullopt);
        SCOPED_TRACE(spanned ? "spanned" : "own");
        for (const glm::ivec3 v : {glm::ivec3(5, 4, 4), glm::ivec3(0, 0, 0), glm::ivec3(11, 9, 8)}) {
            if (spanned) EXPECT_EQ(normalAt(v), NormalTable::kZeroNormal);
            else EXPECT_EQ(normalAt(v), NormalTable::encode(glm::dvec3(1.0, 0.0, 0.0)));
        }
    }
}

// Every order of the axes an RleVolume may be encoded in.
const glm::ivec3 kAxisOrders[] = {{0, 1, 2}, {1, 0, 2}, {1, 2, 0}, {2, 1, 0}, {2, 0, 1}, {0, 2, 1}};

// A value pattern over 21 x 18 x 13 voxels that reaches every face, in int16 (compact encodings) and float (wide)
// voxels, and a TF that shows part of it in colour.
std::vector<std::shared_ptr<const Volume>> patternVolumes() {
    VolumeGeometry g;
    g.dims = glm::ivec3(21, 18, 13);
    auto value = [](int i, int j, int k) { return double((i * 7 + j * 3 + k * 11) % 40) - 5.0 * (i > 10); };
    return {makeVolume<std::int16_t>(g, value), makeFloatVolume(g, value)};
}
TransferFunction patternTf() {
    TransferFunction tf;
    tf.opacityPoints = {{-5.0, 0.0}, {8.0, 0.0}, {20.0, 0.4}, {34.0, 0.0}};
    tf.colorPoints = {{-5.0, glm::dvec3(0.2, 0.5, 1.0)}, {34.0, glm::dvec3(1.0, 0.7, 0.3)}};
    return tf;
}

TEST(RleVolume, EncodingsDoNotDependOnTheThreadCount) {
    // Classification and every order of the axes' encoding, with 1 and with 3 threads, int16 and float voxels: the
    // same runs and voxels, byte for byte.
    const TransferFunction tf = patternTf();
    for (const auto& volume : patternVolumes()) {
        const Scene scene(volume, tf);
        ClassifiedVolume one, three;
        one.classify(*volume, scene.tfTable(), 0.0, 1);
        three.classify(*volume, scene.tfTable(), 0.0, 3);
        ASSERT_EQ(one.nonTransparentVoxels(), three.nonTransparentVoxels());
        EXPECT_GT(one.nonTransparentVoxels(), 100u);
        for (const glm::ivec3& axes : kAxisOrders) {
            RleVolume a, b;
            a.build(one, axes, 4, 1);
            b.build(three, axes, 4, 3);
            EXPECT_EQ(a.compact(), volume->scalarType() == ScalarType::Int16);  // int16: CompactVoxel
            ASSERT_EQ(a.storedVoxels(), b.storedVoxels());
            for (int k = 0; k < a.dims().z; ++k) {
                const RleSlice &sa = a.slice(k), &sb = b.slice(k);
                EXPECT_EQ(sa.runs, sb.runs);
                EXPECT_EQ(sa.runStart, sb.runStart);
                EXPECT_EQ(sa.voxelStart, sb.voxelStart);
                // One of the two spans is empty (its data() may be null, which memcmp must not see).
                ASSERT_EQ(sa.voxels.size(), sb.voxels.size());
                if (!sa.voxels.empty()) {
                    EXPECT_EQ(std::memcmp(sa.voxels.data(), sb.voxels.data(),
                                          sa.voxels.size() * sizeof(ClassifiedVoxel)),
                              0);
                }
                ASSERT_EQ(sa.compactVoxels.size(), sb.compactVoxels.size());
                if (!sa.compactVoxels.empty()) {
                    EXPECT_EQ(std::memcmp(sa.compactVoxels.data(), sb.compactVoxels.data(),
                                          sa.compactVoxels.size() * sizeof(CompactVoxel)),
                              0);
                }
                EXPECT_EQ(sa.voxels.size() + sa.compactVoxels.size(), sa.voxelStart.back());
            }
        }
    }
}

TEST(RleVolume, ABorrowedCopyHoldsTheEncodedCopysScanlines) {
    // The copy of (a, c, b) borrowed from an encoding of (a, b, c) (RleVolume::borrow) against one encoded itself: the
    // same runs and voxels in every padded scanline, the pads included (the value pattern reaches every face of the
    // volume), the same extents, for every order and both voxel types; a fraction of the bytes (the borrower reads the
    // owner's store, which also holds the owner's own pad scanlines, so their stored voxels differ). A new build of the
    // owner makes the borrower invalid.
    TransferFunction tf = patternTf();
    for (const auto& volume : patternVolumes()) {
        Scene scene(volume, tf);
        ClassifiedVolume classified;
        classified.classify(*volume, scene.tfTable(), 0.0, 1);
        for (const glm::ivec3& axes : kAxisOrders) {
            SCOPED_TRACE(testing::Message() << "axes " << axes.x << axes.y << axes.z << " compact "
                                            << (volume->scalarType() == ScalarType::Int16));
            RleVolume owner, borrowed, encoded;
            owner.build(classified, axes, 4, 1);
            borrowed.borrow(owner, 3);
            encoded.build(classified, RleVolume::sharingAxes(axes), 4, 1);
            EXPECT_TRUE(borrowed.borrowed() && !borrowed.encoded() && borrowed.valid(classified.revision()));
            ASSERT_EQ(borrowed.axes(), encoded.axes());
            ASSERT_EQ(borrowed.dims(), encoded.dims());
            ASSERT_EQ(borrowed.compact(), encoded.compact());
            const std::size_t voxelBytes = encoded.compact() ? sizeof(CompactVoxel) : sizeof(ClassifiedVoxel);
            std::uint64_t nonTransparentRuns = 0;
            for (int k = 0; k < encoded.dims().z; ++k) {
                const RleSlice &b = borrowed.slice(k), &e = encoded.slice(k);
                ASSERT_EQ(b.scanlines.size(), std::size_t(encoded.dims().y + 2));
                ASSERT_EQ(b.scanlines.size(), e.scanlines.size());
                for (std::size_t pj = 0; pj < e.scanlines.size(); ++pj) {
                    const RleScanline &lb = b.scanlines[pj], &le = e.scanlines[pj];
                    ASSERT_EQ(lb.runCount, le.runCount) << "slice " << k << " scanline " << pj;
                    ASSERT_TRUE(std::equal(le.runs, le.runs + le.runCount, lb.runs));
                    std::size_t voxels = 0;
                    for (std::uint32_t r = 1; r < le.runCount; r += 2) voxels += le.runs[r];
                    nonTransparentRuns += le.runCount / 2;
                    if (voxels > 0) {
                        EXPECT_EQ(std::memcmp(lb.voxels, le.voxels, voxels * voxelBytes), 0);
                    }
                }
                EXPECT_EQ(b.occupiedBegin, e.occupiedBegin);
                EXPECT_EQ(b.occupiedEnd, e.occupiedEnd);
                EXPECT_EQ(b.occupiedIBegin, e.occupiedIBegin);
                EXPECT_EQ(b.occupiedIEnd, e.occupiedIEnd);
            }
            EXPECT_GT(nonTransparentRuns, 100u);
            EXPECT_LT(borrowed.bytes() * 2, encoded.bytes());
        }
        // A TF change: the owner's next build invalidates what was borrowed, even at the same classification.
        RleVolume owner, borrowed;
        owner.build(classified, glm::ivec3(0, 1, 2), 4, 1);
        borrowed.borrow(owner, 1);
        tf.opacityPoints[2].y = 0.8;
        scene.setTransferFunction(tf);
        classified.classify(*volume, scene.tfTable(), 0.0, 1);
        EXPECT_FALSE(borrowed.valid(classified.revision()));
        owner.build(classified, glm::ivec3(0, 1, 2), 4, 1);
        EXPECT_FALSE(borrowed.valid(classified.revision()));
        borrowed.borrow(owner, 1);
        EXPECT_TRUE(borrowed.valid(classified.revision()));
        owner.build(classified, glm::ivec3(0, 1, 2), 4, 1);
        EXPECT_FALSE(borrowed.valid(classified.revision())) << "a rebuilt owner's scanlines may have moved";
        tf.opacityPoints[2].y = 0.4;
    }
}

TEST(ShearWarpRenderer, TwoPrincipalAxesShareOneEncoding) {
    // One renderer turned through views of all three principal axes and both scanline orders, against a fresh renderer
    // per view: every image the same, bit for bit, in colour with shading, for compact (int16) and wide (float)
    // voxels. The views whose order pairs with an encoded one borrow it (rle_shared: no slice encoded), so that the
    // renderer never holds more than three encodings. A TF change then: the borrowing view re-encodes its owner where
    // the change reaches, and still draws the fresh renderer's image.
    VolumeGeometry g;
    g.dims = glm::ivec3(22, 19, 15);
    g.spacing = glm::dvec3(1.0, 1.1, 1.4);
    auto value = [](int i, int j, int k) { return double((i * 5 + j * 3 + k * 7) % 31) + (i + j + k) * 0.5; };
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {12.0, 0.0}, {20.0, 0.35}, {40.0, 0.1}};
    tf.colorPoints = {{0.0, glm::dvec3(0.9, 0.4, 0.2)}, {40.0, glm::dvec3(0.3, 0.6, 1.0)}};
    RenderSettings settings;
    settings.width = settings.height = 48;
    // Front (principal y), top (z), left (x), and oblique views of each, in an order that meets each pair twice.
    const std::pair<double, double> views[] = {{0, 0},   {0, 80},   {90, 0},    {10, -75}, {95, 12}, {0, 60},
                                               {30, 5},  {80, 70},  {-90, 20},  {45, 88},  {180, 3}, {60, -40}};
    for (const auto& volume : {makeVolume<std::int16_t>(g, value), makeFloatVolume(g, value)}) {
        SCOPED_TRACE(testing::Message() << "compact " << (volume->scalarType() == ScalarType::Int16));
        Scene scene(volume, tf);
        ShearWarpRenderer turned;
        int shared = 0, encodedViews = 0;
        Camera lastShared;
        for (const auto& [azimuth, elevation] : views) {
            SCOPED_TRACE(testing::Message() << "azimuth " << azimuth << " elevation " << elevation);
            const Camera camera = orbitCamera(g, azimuth, elevation);
            RenderStats stats;
            const Image image = renderWith(turned, scene, camera, settings, &stats);
            EXPECT_TRUE(identical(image, shearWarp(scene, camera, settings)));
            if (stats.extra.at("rle_shared") == 1.0) {
                ++shared;
                lastShared = camera;
                if (stats.extra.count("encoded_slices")) {
                    EXPECT_EQ(stats.extra.at("encoded_slices"), 0.0);
                }
            } else if (stats.extra.count("encoded_slices") && stats.extra.at("encoded_slices") > 0.0) {
                ++encodedViews;
            }
        }
        EXPECT_GE(shared, 4);
        EXPECT_LE(encodedViews, 3) << "more than one encoding per pair of orders";
        // A TF change seen first from a borrowing view.
        TransferFunction changed = tf;
        changed.opacityPoints[1] = {16.0, 0.0};  // values in (12, 16] turn transparent: the runs change
        scene.setTransferFunction(changed);
        RenderStats stats;
        const Image image = renderWith(turned, scene, lastShared, settings, &stats);
        EXPECT_EQ(stats.extra.at("rle_shared"), 1.0);
        EXPECT_GT(stats.extra.at("encoded_slices"), 0.0);
        EXPECT_TRUE(identical(image, shearWarp(scene, lastShared, settings)));
    }
}

// --- Shear-warp deluxe (post_classified.h) ---------------------------------------------------------------------

ShearWarpOptions deluxe(int samplesPerSlice, double matchedSampling = 0.0) {
    ShearWarpOptions o;
    o.postClassified = true;
    o.intermediateSlices = samplesPerSlice;
    o.matchedSampling = matchedSampling;
    return o;
}

Image shearWarpWith(const ShearWarpOptions& options, const Scene& scene, const Camera& camera,
                    const RenderSettings& settings, RenderStats* stats = nullptr) {
    ShearWarpRenderer renderer(options);
    return renderWith(renderer, scene, camera, settings, stats);
}

// Intermediate slices: the error against the reference does not grow as k goes 1, 2, 4 at an oblique view (samples
// 1.3 voxels apart at k = 1), and k = 4 is well below the pre-classified path. With matched sampling, so that the
// warp's magnification (the images are larger than the volumes) does not hide what the slices change.
void expectConvergenceOverSamplesPerSlice(const char* what, const Scene& scene, const Camera& camera,
                                          const RenderSettings& settings) {
    const Image ref = reference(scene, camera, settings);
    const double pre = compareImages(shearWarp(scene, camera, settings), ref).rmse;
    double previous = 1.0;
    for (int k : {1, 2, 4}) {
        RenderStats stats;
        const Image image = shearWarpWith(deluxe(k, 1.0), scene, camera, settings, &stats);
        EXPECT_EQ(stats.extra.at("post_classified"), 1.0);
        const ImageDifference d = compareImages(image, ref);
        std::printf("%s: post-classified, matched, %d samples a slice: %s (pre-classified: RMSE %.5f)\n", what, k,
                    describe(d).c_str(), pre);
        EXPECT_TRUE(allFiniteInUnitRange(image));
        EXPECT_LE(d.rmse, previous) << k << " samples a slice";
        previous = d.rmse;
    }
    EXPECT_LT(previous, 0.8 * pre);
}

TEST(ShearWarpDeluxe, IntermediateSlicesConvergeOnMarschnerLobb) {
    auto volume = makeMarschnerLobbVolume(25);
    Scene scene(volume, mlCompositeTf());
    scene.background = glm::dvec3(0.1);
    scene.material.shade = false;  // the quantized normals' error would hide the slices' past k = 2
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    settings.stepVoxels = 0.125;
    expectConvergenceOverSamplesPerSlice("ML 25^3 unshaded az 40 el 30", scene,
                                         orbitCamera(volume->geometry(), 40, 30, Projection::Orthographic), settings);
}

// A 40^3 crop of the CT head (when it is here: scripts/fetch-data.sh, or VOLSCOPE_TEST_CT naming a volume), ct-bone.
TEST(ShearWarpDeluxe, IntermediateSlicesConvergeOnACtCrop) {
    std::filesystem::path path = ctHeadPath();
    if (const char* named = std::getenv("VOLSCOPE_TEST_CT"); path.empty() && named) path = named;
    if (path.empty()) GTEST_SKIP() << "no CT head (scripts/fetch-data.sh, or VOLSCOPE_TEST_CT=volume)";
    const Volume head = readVolume(path);
    VolumeGeometry g;
    g.dims = glm::ivec3(40);
    g.spacing = head.geometry().spacing;
    const glm::ivec3 corner = head.dims() / 2 - glm::ivec3(20);
    auto crop = visitVoxelGrid(head, [&](const auto& grid) {
        return makeVolume<float>(g, [&](int i, int j, int k) {
            return float(grid.mapping.apply(grid.stored(corner.x + i, corner.y + j, corner.z + k)));
        });
    });
    const Preset bone = findPreset("ct-bone");
    Scene scene(crop, bone.transferFunction, bone.material);
    RenderSettings settings;
    settings.width = settings.height = 48;
    settings.threads = 2;
    settings.stepVoxels = 0.125;
    expectConvergenceOverSamplesPerSlice("CT crop 40^3 az 35 el 25", scene,
                                         orbitCamera(g, 35, 25, Projection::Orthographic), settings);
}

// Matched sampling: zoomed in 3x on a 17^3 volume, the warp no longer magnifies a 17-pixel intermediate image; the
// error against the reference falls, and the intermediate image is about the final one's size.
TEST(ShearWarpDeluxe, MatchedSamplingFollowsTheZoom) {
    auto volume = makeMarschnerLobbVolume(17);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    const Camera camera = orbitCamera(volume->geometry(), 20, 10, Projection::Orthographic);
    const Image ref = reference(scene, camera, settings);
    RenderStats plain, matched;
    const double without = compareImages(shearWarpWith(deluxe(2), scene, camera, settings, &plain), ref).rmse;
    const double with = compareImages(shearWarpWith(deluxe(2, 1.0), scene, camera, settings, &matched), ref).rmse;
    std::printf("ML 17^3 in 64^2: post-classified k=2 RMSE %.5f, with matched sampling %.5f (scale %.2f, %gx%g "
                "intermediate pixels against %gx%g)\n",
                without, with, matched.extra.at("sampling_scale"), matched.extra.at("intermediate_width"),
                matched.extra.at("intermediate_height"), plain.extra.at("intermediate_width"),
                plain.extra.at("intermediate_height"));
    EXPECT_EQ(plain.extra.at("sampling_scale"), 1.0);
    EXPECT_GT(matched.extra.at("sampling_scale"), 2.0);
    EXPECT_GE(matched.extra.at("intermediate_width"), 1.9 * plain.extra.at("intermediate_width"));
    EXPECT_LT(with, 0.8 * without);
}

// The deluxe loop jumps over opaque intermediate pixels by their links: what it leaves out is at most 1 - 0.999 of
// the brightest shaded colour a pixel (internal/tuning.h's opaqueAlpha), against a frame that never calls a pixel
// opaque. And the image does not depend on the thread count. Matched sampling on anisotropic voxels (spacing 1:1:2.5)
// scales each intermediate axis by its own magnification, so the intermediate image is finer along the thick axis.
TEST(ShearWarpDeluxe, OpaquePixelLinksLeaveOutAtMostTheThresholdAndThreadsChangeNothing) {
    auto volume = makeMarschnerLobbVolume(21);
    TransferFunction tf = mlCompositeTf();
    for (ScalarPoint& p : tf.opacityPoints) p.y = std::min(1.0, 8.0 * p.y);  // opaque enough to stop rays early
    Scene scene(volume, tf);
    RenderSettings settings;
    settings.width = settings.height = 48;
    settings.threads = 2;
    const Camera camera = orbitCamera(volume->geometry(), 30, 20, Projection::Orthographic);
    RenderStats linked, unlinked;
    const Image image = shearWarpWith(deluxe(2, 1.0), scene, camera, settings, &linked);
    RenderSettings never = settings;
    never.earlyTermination = true;
    never.terminationAlpha = 2.0;  // no pixel is ever opaque
    const Image all = shearWarpWith(deluxe(2, 1.0), scene, camera, never, &unlinked);
    const ImageDifference d = compareImages(image, all);
    std::printf("opaque-pixel links: %g of %g samples jumped, max difference %.3g\n",
                linked.extra.at("skipped_occluded"), double(unlinked.samplesTaken), d.maxAbs);
    EXPECT_GT(linked.extra.at("skipped_occluded"), 0.1 * double(unlinked.samplesTaken));
    EXPECT_EQ(unlinked.extra.at("skipped_occluded"), 0.0);
    EXPECT_LE(d.maxAbs, 1.01e-3);
    RenderSettings one = settings;
    one.threads = 1;
    EXPECT_TRUE(identical(image, shearWarpWith(deluxe(2, 1.0), scene, camera, one)));
}

// The deluxe loop composites four intermediate pixels at a time (kernels/post_classified_kernels.inl): the image is
// the one a pixel at a time gives, bit for bit, in both kernel sets, with a gradient-opacity TF (its 2D table's
// bilinear lookup), shading, sub-slices (their own correction at the first and last slice), matched sampling and
// opaque pixels; and it stays near the reference (the convergence tests above hold the error).
TEST(ShearWarpDeluxe, FourPixelsAtATimeAreOnePixelAtATime) {
    auto volume = makeMarschnerLobbVolume(21);
    TransferFunction tf = mlCompositeTf();
    for (ScalarPoint& p : tf.opacityPoints) p.y = std::min(1.0, 8.0 * p.y);  // some pixels turn opaque
    tf.gradientOpacityPoints = {{0.0, 0.8}, {0.2, 1.0}};
    Scene scene(volume, tf);
    scene.background = glm::dvec3(0.1);
    RenderSettings settings;
    settings.width = settings.height = 56;
    settings.threads = 2;
    for (const Camera& camera : {orbitCamera(volume->geometry(), 30, 20, Projection::Orthographic),
                                 orbitCamera(volume->geometry(), -50, 35, Projection::Orthographic)}) {
        Image first;
        for (int variant = 0; variant < 4; ++variant) {
            ShearWarpRenderer renderer(deluxe(2, 1.0));
            Tuning tuning;
            tuning.compositeFourPixels = variant % 2 == 0;
            tuning.avx2Kernels = variant < 2;
            shearwarp::testing::setTuning(renderer, tuning);
            RenderStats stats;
            const Image image = renderWith(renderer, scene, camera, settings, &stats);
            EXPECT_EQ(stats.extra.at("post_classified"), 1.0);
            EXPECT_GT(stats.extra.at("skipped_occluded"), 0.0);
            if (variant == 0) {
                first = image;
                const Image ref = reference(scene, camera, settings);
                const ImageDifference d = compareImages(image, ref);
                const double pre = compareImages(shearWarp(scene, camera, settings), ref).rmse;
                std::printf("deluxe, four pixels at a time: %s against the reference (pre-classified: RMSE %.5f)\n",
                            describe(d).c_str(), pre);
                EXPECT_LT(d.rmse, pre);
            } else {
                EXPECT_TRUE(identical(first, image)) << "variant " << variant;
            }
        }
    }
}

// A 2D table that is 1D points times gradient opacity is factored (PostClassifiedSlices::factoredValues): opacity(v)
// and the gradient's factor, each interpolated, multiply to the 2D table's bilinear lookup within float rounding. A
// Kniss widget's table is not a product, and stays whole.
TEST(ShearWarpDeluxe, GradientOpacityTableIsFactored) {
    auto volume = makeMarschnerLobbVolume(9);
    TransferFunction tf = mlCompositeTf();
    tf.gradientOpacityPoints = {{0.0, 0.1}, {1.5, 0.7}, {3.0, 1.0}};
    const TfTable table = rasterize(tf, 0.0, 1.0, 4.0, 1.0, 256, 32);
    shearwarp::PostClassifiedSlices slices;
    slices.build(*volume, glm::ivec3(0, 1, 2), 1);
    slices.updateRuns(table, 1);
    const glm::vec4* values = slices.factoredValues();
    ASSERT_NE(values, nullptr);
    const float* factors = slices.gradientFactors();
    double worst = 0.0;
    for (double v = 0.0; v <= 1.0; v += 0.0137)
        for (double g = 0.0; g <= 4.0; g += 0.031) {
            const double x = v / table.valueStep(), y = g / table.gradientStep();
            const int e = std::min(int(x), table.valueCount - 2), r = std::min(int(y), table.gradientCount - 2);
            const glm::dvec4 row = glm::mix(glm::dvec4(values[e]), glm::dvec4(values[e + 1]), x - e);
            const double alpha = row.a * glm::mix(double(factors[r]), double(factors[r + 1]), y - r);
            const glm::dvec4 whole = table.lookup(v, g);
            worst = std::max({worst, std::abs(alpha - whole.a), glm::length(glm::dvec3(row) - glm::dvec3(whole))});
        }
    EXPECT_LT(worst, 4e-6);
    TfWidget widget;
    widget.center = 0.6;
    widget.width = 0.3;
    widget.height = 3.0;
    tf.widgets = {widget};
    slices.updateRuns(rasterize(tf, 0.0, 1.0, 4.0, 1.0, 256, 32), 1);
    EXPECT_EQ(slices.factoredValues(), nullptr);
}

TEST(ShearWarpDeluxe, MatchedSamplingScalesEachAxisByItsOwnMagnification) {
    VolumeGeometry g;
    g.dims = {17, 17, 7};
    g.spacing = {1.0, 1.0, 2.5};
    auto volume = makeFloatVolume(g, [](int i, int j, int k) { return 10.0 * (i + j + k); });
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 32;  // under 4 intermediate pixels a voxel along z: no clamp
    RenderStats stats;
    shearWarpWith(deluxe(2, 1.0), scene, orbitCamera(g, 90, 0, Projection::Orthographic), settings, &stats);
    // Looking along x: slices along x, the intermediate image (u, w) along (y, z) or (z, y); z's voxels 2.5x thicker.
    ASSERT_EQ(stats.extra.at("principal_axis"), 0.0);
    const double width = stats.extra.at("intermediate_width"), height = stats.extra.at("intermediate_height");
    std::printf("17x17x7 at 1:1:2.5 in 32^2: intermediate %gx%g, scale %g\n", width, height,
                stats.extra.at("sampling_scale"));
    // Both axes span about the same final pixels (17 mm and 17.5 mm), so the intermediate image is about square
    // although z has 7 voxels to y's 17; one scale for both would have made it 17:7.
    EXPECT_NEAR(width / height, 1.0, 0.15);
}

// Matched sampling on a view about the camera's up axis: the intermediate grid sits on the final pixels (a phase per
// axis), so at one intermediate pixel a final pixel the warp blends nothing, and two a final pixel read the same
// samples (the in-between ones unread): the two images agree to the warp's fixed-point rounding, where a grid off
// the pixels by a fraction would blur the first by up to half a pixel against the second. And that grid, with fewer
// samples, is nearer the reference than the unaligned 1.25 a final pixel. An elevated view's warp turns u into both
// image axes: no phase, and the same image as before (the 1.25 grid's behaviour).
TEST(ShearWarpDeluxe, MatchedSamplingPutsTheFinalPixelsOnIntermediatePixels) {
    auto volume = makeMarschnerLobbVolume(21);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 72;  // about 2.4 final pixels a voxel
    settings.threads = 2;
    for (double azimuth : {0.0, 30.0}) {
        const Camera camera = orbitCamera(volume->geometry(), azimuth, 0, Projection::Orthographic);
        const Image ref = reference(scene, camera, settings);
        RenderStats one, two, between;
        const Image onPixels = shearWarpWith(deluxe(2, 1.0), scene, camera, settings, &one);
        const Image twice = shearWarpWith(deluxe(2, 2.0), scene, camera, settings, &two);
        const Image offPixels = shearWarpWith(deluxe(2, 1.25), scene, camera, settings, &between);
        const double sameSamples = compareImages(onPixels, twice).rmse;
        const double aligned = compareImages(onPixels, ref).rmse, unaligned = compareImages(offPixels, ref).rmse;
        std::printf("ML 21^3 in 72^2 at azimuth %g: matched 1 against 2 RMSE %.2e; against the reference: matched 1 "
                    "%.5f (%g samples), 1.25 %.5f (%g samples)\n",
                    azimuth, sameSamples, aligned, double(one.samplesTaken), unaligned,
                    double(between.samplesTaken));
        EXPECT_LT(sameSamples, 1e-4);
        EXPECT_LT(one.samplesTaken, between.samplesTaken);
        EXPECT_LT(aligned, unaligned);
    }
    // Elevated: the warp is not axis-aligned, and matched 1 and 2 are two resamplings again.
    const Camera elevated = orbitCamera(volume->geometry(), 30, 25, Projection::Orthographic);
    const double apart = compareImages(shearWarpWith(deluxe(2, 1.0), scene, elevated, settings),
                                       shearWarpWith(deluxe(2, 2.0), scene, elevated, settings))
                             .rmse;
    std::printf("elevated 25 degrees: matched 1 against 2 RMSE %.2e\n", apart);
    EXPECT_GT(apart, 1e-3);
}

TEST(ShearWarpDeluxe, RefusesKnobsWithoutPostClassification) {
    ShearWarpOptions o;
    o.intermediateSlices = 2;
    EXPECT_THROW(ShearWarpRenderer{o}, UsageError);
    o = deluxe(0);
    EXPECT_THROW(ShearWarpRenderer{o}, UsageError);
    o = deluxe(17);
    EXPECT_THROW(ShearWarpRenderer{o}, UsageError);
    o = ShearWarpOptions{};
    o.matchedSampling = 1.0;
    EXPECT_THROW(ShearWarpRenderer{o}, UsageError);
    o = deluxe(1, 4.5);
    EXPECT_THROW(ShearWarpRenderer{o}, UsageError);
}

// A perspective frame takes the pre-classified path (post_classified.h covers parallel projections only).
TEST(ShearWarpDeluxe, PerspectiveKeepsThePreClassifiedPath) {
    auto volume = makeMarschnerLobbVolume(17);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 24;
    const Camera camera = orbitCamera(volume->geometry(), 20, 10, Projection::Perspective);
    RenderStats stats;
    const Image image = shearWarpWith(deluxe(2), scene, camera, settings, &stats);
    EXPECT_EQ(stats.extra.count("post_classified"), 0u);
    EXPECT_TRUE(identical(image, shearWarp(scene, camera, settings)));
}

}  // namespace
}  // namespace volscope
