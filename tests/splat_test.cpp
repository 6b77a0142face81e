// The splatting renderer (Westover 1990; image-aligned sheet buffers after Mueller & Crawfis 1998): a single voxel's
// footprints over all sheets add up to the kernel's integral; a constant block matches Beer-Lambert with no gaps, and
// a linear ramp shows no ripple beyond a stated bound; no popping between 44.9 and 45.1 degrees; Marschner-Lobb and
// the CT head against the reference within measured RMSEs; thread-count independence; the contributing-voxel list
// is rebuilt only on a TF change; occlusion skipping leaves the image within its bound; bad input is refused.
#include <algorithm>
#include <random>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include <gtest/gtest.h>

#include "core/camera.h"
#include "core/error.h"
#include "core/generators.h"
#include "core/image.h"
#include "core/optics.h"
#include "core/scene.h"
#include "io/image_io.h"
#include "io/preset_io.h"
#include "io/volume_reader.h"
#include "render/reference/reference_renderer.h"
#include "render/splat/splat_renderer.h"
#include "test_scenes.h"

namespace volscope {
namespace {

using namespace test;

Image render(Renderer& renderer, const Scene& scene, const Camera& camera, const RenderSettings& settings,
             RenderStats* statsOut = nullptr) {
    RenderStats stats;
    Image image = renderer.render(scene, camera, settings, stats);
    if (statsOut) *statsOut = stats;
    return image;
}

Image splat(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats* stats = nullptr) {
    SplatRenderer renderer;
    return render(renderer, scene, camera, settings, stats);
}

Image reference(const Scene& scene, const Camera& camera, const RenderSettings& settings) {
    ReferenceRenderer renderer;
    return render(renderer, scene, camera, settings);
}

VolumeGeometry anisotropicRotatedGeometry(glm::ivec3 dims) {
    VolumeGeometry g;
    g.dims = dims;
    g.spacing = {1.0, 0.8, 1.5};
    g.origin = {3.0, -2.0, 10.0};
    g.direction = rotationMatrix({1.0, 2.0, 3.0}, 40.0);
    return g;
}

// --- The footprint ----------------------------------------------------------------------------------------------

TEST(SplatFootprint, SingleVoxelFootprintsIntegrateToTheKernelIntegral) {
    const VolumeGeometry g = anisotropicRotatedGeometry({9, 9, 9});
    Scene scene(makeFloatVolume(g, [](int, int, int) { return 1.0; }), constantTf(0.5, glm::dvec3(1.0)));
    const CameraCase cases[] = {{Projection::Orthographic, 0, 0, 0, 1},    {Projection::Orthographic, 45, 0, 0, 1},
                                {Projection::Orthographic, 37, -23, 11, 1}, {Projection::Perspective, 0, 0, 0, 1},
                                {Projection::Perspective, -71, 33, 17, 1}};
    double worst = 0.0;
    for (const SplatOptions options : {SplatOptions{}, SplatOptions{2.0, 0.6, 0.3, 0.999}}) {
        for (const CameraCase& cc : cases) {
            Camera camera = cameraFor(g, cc);
            camera.zoom = 3.0;  // about 3 pixels a voxel: the footprint spans about 10 pixels
            SplatRenderer renderer(options);
            const double splatted = renderer.splattedIntegral(scene, camera, 96, 80, glm::ivec3(4, 4, 4));
            SplatFootprint footprint;
            const glm::dmat3 viewFromIndex =
                glm::dmat3(camera.viewFromWorld()) * g.direction *
                glm::dmat3(glm::dvec3(g.spacing.x, 0, 0), glm::dvec3(0, g.spacing.y, 0), glm::dvec3(0, 0, g.spacing.z));
            footprint.build(viewFromIndex, options.radius, options.sigma, options.sheetVoxels * g.smallestSpacing());
            const double relative = std::abs(splatted / footprint.integral() - 1.0);
            SCOPED_TRACE(testing::Message() << "az " << cc.azimuth << " radius " << options.radius);
            // The slabs' depth integrals telescope to the whole integral exactly; what is left is the table's 32x32
            // bilinear grid and the pixel sampling of a footprint about 10 pixels across (a 2D midpoint rule).
            EXPECT_LT(relative, 0.01);
            worst = std::max(worst, relative);
        }
    }
    std::printf("single voxel: worst |sum of footprints / kernel integral - 1| = %.2e\n", worst);
}

// --- Gaps and ripples -------------------------------------------------------------------------------------------

TEST(SplatRenderer, ConstantBlockMatchesBeerLambertWithoutGaps) {
    // Every sample of a constant block reconstructs the constant exactly (the kernels' sum is normalized), so each
    // pixel is exact up to float rounding if and only if every slab the ray crosses inside the box has kernel weight
    // there: a gap leaves the pixel short of opacity by at least one slab's share.
    const VolumeGeometry g = anisotropicRotatedGeometry({7, 5, 9});
    constexpr double kAlpha = 0.25;
    const glm::dvec3 kColor(0.5, 0.25, 0.75), kBackground(0.2, 0.4, 0.1);
    Scene scene(makeFloatVolume(g, [](int, int, int) { return 7.0; }), constantTf(kAlpha, kColor));
    scene.material.shade = false;
    scene.background = kBackground;
    const OrientedBox box = volumeBox(g);
    double worst = 0.0;
    for (const CameraCase& cc : {CameraCase{Projection::Orthographic, 0, 0, 0, 1},
                                 CameraCase{Projection::Orthographic, 45, 0, 0, 1},
                                 CameraCase{Projection::Orthographic, 37, -23, 11, 1},
                                 CameraCase{Projection::Perspective, -71, 33, 17, 1},
                                 CameraCase{Projection::Perspective, 20, 10, 0, 0.15}}) {
        const Camera camera = cameraFor(g, cc);
        RenderSettings settings;
        settings.width = 40;
        settings.height = 32;
        settings.threads = 2;
        const Image image = splat(scene, camera, settings);
        SCOPED_TRACE(testing::Message() << "az " << cc.azimuth << " proj " << int(cc.projection));
        int hits = 0;
        for (int y = 0; y < settings.height; ++y)
            for (int x = 0; x < settings.width; ++x) {
                const Ray ray = camera.rayThroughPixel(x, y, settings.width, settings.height);
                const std::optional<Chord> chord = chordThrough(box, ray, tMinFor(camera));
                const double a = chord ? opacityCorrection(kAlpha, chord->length(), scene.unitDistance()) : 0.0;
                const glm::dvec4 exact(a * kColor + (1.0 - a) * kBackground, a);
                hits += a > 0.0;
                for (int c = 0; c < 4; ++c) {
                    const double error = std::abs(image.at(x, y)[c] - exact[c]);
                    worst = std::max(worst, error);
                    // 1e-5: opacities are corrected in double per slab, pixel depths are float.
                    EXPECT_LT(error, 1e-5) << "pixel " << x << "," << y << " channel " << c;
                }
            }
        EXPECT_GT(hits, settings.width * settings.height / 8);
    }
    std::printf("constant block: worst channel error against Beer-Lambert %.2e\n", worst);
}

TEST(SplatRenderer, LinearRampShowsNoRipple) {
    // A ramp along i seen head-on along k, through an opaque TF: each pixel shows the reconstructed value at its
    // point, whose exact value is the i coordinate there. The normalized Gaussian sum reproduces a linear function up
    // to a ripple with the grid's period (truncation breaks the symmetry of the weights); away from the faces (where
    // the kernels are one-sided) it must stay under 5% of a voxel's step: the defaults' ripple, computed for points
    // on a 9^3 grid in a cell, is 4.6% (3.7% measured here) (radius 2 with sigma 0.6 would give 0.9%, at a blur the reference comparison
    // measures as the larger error; see SplatOptions).
    VolumeGeometry g;
    g.dims = {24, 24, 8};
    Scene scene(makeFloatVolume(g, [](int i, int, int) { return double(i); }), greyRampTf(0.0, 23.0));
    scene.material.shade = false;
    Camera camera = frameVolume(g);
    camera.front = {0.0, 0.0, 1.0};  // look along -k
    camera.up = {0.0, 1.0, 0.0};
    camera.zoom = 1.5;
    RenderSettings settings;
    settings.width = settings.height = 67;  // not a multiple of the grid: pixels fall everywhere between voxels
    const Image image = splat(scene, camera, settings);
    const glm::dmat4 indexFromWorld = g.indexFromWorld();
    double worst = 0.0;
    int counted = 0;
    for (int y = 0; y < settings.height; ++y)
        for (int x = 0; x < settings.width; ++x) {
            const Ray ray = camera.rayThroughPixel(x, y, settings.width, settings.height);
            const glm::dvec3 p = glm::dvec3(indexFromWorld * glm::dvec4(ray.origin, 1.0));
            if (p.x < 3.0 || p.x > 20.0 || p.y < 3.0 || p.y > 20.0) continue;
            worst = std::max(worst, std::abs(image.at(x, y).r * 23.0 - p.x));
            ++counted;
        }
    std::printf("linear ramp: worst reconstruction error %.4f voxel steps over %d pixels\n", worst, counted);
    EXPECT_GT(counted, 1000);
    EXPECT_LT(worst, 0.05);
}

// --- Popping ------------------------------------------------------------------------------------------------------

TEST(SplatRenderer, NoPoppingAcrossThePrincipalAxisSwitch) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    auto at = [&](double azimuth) {
        Camera camera = orbitCamera(volume->geometry(), azimuth, 10);
        return splat(scene, camera, settings);
    };
    const Image i447 = at(44.7), i449 = at(44.9), i451 = at(45.1), i453 = at(45.3);
    const double before = compareImages(i447, i449).rmse, across = compareImages(i449, i451).rmse,
                 after = compareImages(i451, i453).rmse;
    std::printf("axis switch: RMSE 44.7 vs 44.9 %.5f, 44.9 vs 45.1 %.5f (across), 45.1 vs 45.3 %.5f\n", before,
                across, after);
    // Image-aligned sheets do not know the principal axis: a 0.2-degree step across 45 is like any other. 1.25x the
    // larger neighbour allows for the view-dependent part of the change; axis-aligned sheets pop by 5-50x.
    EXPECT_LT(across, 1.25 * std::max(before, after));
    EXPECT_GT(across, 0.0);
}

// --- Against the reference ----------------------------------------------------------------------------------------

TEST(SplatRenderer, MarschnerLobbMatchesTheReference) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());  // shaded
    scene.background = glm::dvec3(0.1);
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    settings.stepVoxels = 0.25;
    struct View {
        Projection projection;
        double azimuth, elevation, limit;
    };
    // Limits: about 1.3x the RMSE measured when the test was written (printed below): 0.0107, 0.0099, 0.0078. The
    // error is the method's: normalized Gaussian reconstruction (sigma 0.5) of a signal near the grid's Nyquist rate
    // blurs its rings a little, where the reference interpolates trilinearly; one classification per half-voxel
    // slab. (Shear-warp measures 0.032, 0.044, 0.028 on the same scene and views.)
    const View views[] = {{Projection::Orthographic, 27, 19, 0.014},
                          {Projection::Orthographic, 0, 0, 0.013},
                          {Projection::Perspective, -50, 30, 0.0102}};
    for (const View& v : views) {
        Camera camera = orbitCamera(volume->geometry(), v.azimuth, v.elevation, v.projection);
        const Image s = splat(scene, camera, settings);
        const Image ref = reference(scene, camera, settings);
        const ImageDifference d = compareImages(s, ref);
        std::printf("ML 41^3 %s az %.0f el %.0f: splat vs reference %s\n",
                    v.projection == Projection::Perspective ? "perspective" : "parallel", v.azimuth, v.elevation,
                    differenceSummary(d).c_str());
        EXPECT_TRUE(allFiniteInUnitRange(s));
        EXPECT_LT(d.rmse, v.limit);
        if (v.azimuth == 27) {
            writeImage(s, testImageDirectory("splat_test_images") / "ml_splat.png");
            writeImage(ref, testImageDirectory("splat_test_images") / "ml_reference.png");
        }
    }
}

// Boundary emphasis, the TF's third axis (Kniss et al. 2002): the sheet carries the kernels' f'' as it carries their
// value, and classifies with it, as the reference does with its trilinear f''. Against the reference with emphasis
// on, splat must be clearly closer than the same renderer ignoring the emphasis, and add little to the method's own
// error on this TF. Measured when written (printed below): 0.0163 with emphasis, 0.1050 ignoring it, 0.0155 for
// the TF without emphasis. ML at 64^3, not shear-warp's 41^3: there the signal is near the grid's Nyquist rate and
// the kernels' blur (0.025 RMSE) is as large as the emphasis's whole effect on the reference (0.028), so the test
// could not tell the two apart (0.0161 with emphasis, 0.0185 ignoring it).
TEST(SplatRenderer, BoundaryEmphasisMatchesTheReference) {
    auto volume = makeMarschnerLobbVolume(64);
    Scene scene(volume, mlBoundaryTf());
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.threads = 2;
    settings.stepVoxels = 0.25;
    Camera camera = orbitCamera(volume->geometry(), 27, 19);
    SplatRenderer renderer;  // one renderer throughout: the TF change alone must rebuild what emphasis needs
    const Image off = render(renderer, scene, camera, settings);
    const ImageDifference method = compareImages(off, reference(scene, camera, settings));
    scene.setTransferFunction(mlBoundaryTf(1.0));
    const Image on = render(renderer, scene, camera, settings);
    const Image ref = reference(scene, camera, settings);
    const ImageDifference d = compareImages(on, ref), ignored = compareImages(off, ref);
    std::printf("ML 64^3, boundary emphasis: splat vs reference %s (emphasis ignored: %s; this TF without emphasis, "
                "both renderers: %s)\n",
                differenceSummary(d).c_str(), differenceSummary(ignored).c_str(), differenceSummary(method).c_str());
    EXPECT_TRUE(allFiniteInUnitRange(on));
    EXPECT_LT(d.rmse, 0.3 * ignored.rmse) << "the emphasis made too little difference";
    EXPECT_LT(d.rmse, 1.3 * method.rmse) << "emphasis adds more than the method's own error on this TF";
}

TEST(SplatRenderer, CtHeadMatchesTheReference) {
    const std::filesystem::path path = ctHeadFile();
    if (path.empty()) GTEST_SKIP() << "the CT head is not here (scripts/fetch-data.sh fetches data/Cranium.inv3)";
    auto volume = std::make_shared<const Volume>(readVolume(path));
    RenderSettings settings;
    settings.width = settings.height = 96;
    settings.threads = 2;
    settings.stepVoxels = 0.5;  // keeps the reference at a few seconds
    Camera camera = frameVolume(volume->geometry());
    camera.azimuthDegrees = 30;
    camera.zoom = 1.6;
    // The face and the front of the skull (a quarter of the voxels): splatting's work grows with the voxels it
    // splats, and the whole head takes ten seconds or more on two cores.
    const CropBox crop{glm::dvec3(60.0, -0.5, 20.0), glm::dvec3(200.0, 130.0, 100.0)};
    struct Case {
        const char* preset;
        double limit;
    };
    // About 1.3x the RMSE measured when the test was written: 0.0090 and 0.0054, most of it at the bone's and the
    // skin's edges, which the Gaussian softens.
    for (const Case c : {Case{"ct-bone", 0.0117}, Case{"ct-skin", 0.0071}}) {
        const Preset preset = findPreset(c.preset);
        Scene scene(volume, preset.transferFunction, preset.material);
        scene.crop = crop;
        const Image s = splat(scene, camera, settings);
        const Image ref = reference(scene, camera, settings);
        const ImageDifference d = compareImages(s, ref);
        std::printf("CT head cropped, %s, 96^2, az 30: splat vs reference %s\n", c.preset, differenceSummary(d).c_str());
        writeImage(s, testImageDirectory("splat_test_images") / (std::string(c.preset) + "_splat.png"));
        writeImage(ref, testImageDirectory("splat_test_images") / (std::string(c.preset) + "_reference.png"));
        EXPECT_LT(d.rmse, c.limit);
    }
}

// --- Determinism, the contributing voxels, occlusion, bad input ----------------------------------------------------

// For makeBall (0 outside, 200 inside): transparent below `from`, rising to `alpha` at `to`, one skin colour.
TransferFunction ballTf(double from, double to, double alpha) {
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {from, 0.0}, {to, alpha}, {255.0, alpha}};
    tf.colorPoints = {{0.0, glm::dvec3(1.0, 0.8, 0.6)}, {255.0, glm::dvec3(1.0, 0.8, 0.6)}};
    return tf;
}

TEST(SplatRenderer, ImageIsBitIdenticalForAnyThreadCount) {
    auto volume = makeMarschnerLobbVolume(21);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = 40;
    settings.height = 56;
    for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
        Camera camera = orbitCamera(volume->geometry(), 25, -12, projection);
        std::vector<Image> images;
        for (int threads : {1, 2, 3}) {
            settings.threads = threads;
            images.push_back(splat(scene, camera, settings));
        }
        EXPECT_TRUE(identical(images[0], images[1]));
        EXPECT_TRUE(identical(images[0], images[2]));
    }
}

TEST(SplatRenderer, ContributingVoxelsAreRebuiltOnlyWhenTheTfChanges) {
    auto volume = std::make_shared<const Volume>(makeBall(64));
    Scene scene(volume, ballTf(150.0, 200.0, 0.6));
    RenderSettings settings;
    settings.width = settings.height = 32;
    SplatRenderer renderer;
    Camera camera = frameVolume(volume->geometry());
    auto hasListStage = [](const RenderStats& s) {
        return std::any_of(s.stageMilliseconds.begin(), s.stageMilliseconds.end(),
                           [](const auto& stage) { return stage.first == "list"; });
    };
    RenderStats first, moved, changed;
    render(renderer, scene, camera, settings, &first);
    camera.azimuthDegrees = 60;
    render(renderer, scene, camera, settings, &moved);
    EXPECT_TRUE(hasListStage(first));
    EXPECT_FALSE(hasListStage(moved)) << "a camera move must not rebuild the list";
    // The ball's outside is transparent; voxels more than ceil(2 radius) = 3 voxels (a cube's half-width) from its
    // visible part are not in the list: a ball of radius 25.6 + 3 sqrt(3) voxels is at most 40% of the box.
    const double ballVoxels = first.extra.at("contributing_voxels");
    EXPECT_GT(ballVoxels, 0.0);
    EXPECT_LT(ballVoxels, 0.42 * double(volume->voxelCount()));
    // A TF that makes everything visible: rebuilt, every voxel contributes.
    scene.setTransferFunction(constantTf(0.1, glm::dvec3(1.0)));
    render(renderer, scene, camera, settings, &changed);
    EXPECT_TRUE(hasListStage(changed));
    EXPECT_EQ(changed.extra.at("contributing_voxels"), double(volume->voxelCount()));
    // The list of a cached renderer draws what a fresh one draws.
    SplatRenderer fresh;
    EXPECT_TRUE(identical(render(renderer, scene, camera, settings), render(fresh, scene, camera, settings)));
}

// The list holds exactly the voxels whose value range over the cube of half-width ceil(2 radius) around them (clipped
// to the grid) can be visible: counted by brute force on a noisy grid whose odd size puts bricks across its edges and
// list words across its slices, for the default kernel and a wide one (a cube that reaches past the next brick).
TEST(SplatRenderer, ContributingVoxelsAreThoseWithAVisibleNeighbourhood) {
    VolumeGeometry g;
    g.dims = {19, 23, 17};
    std::mt19937 random(3);
    std::vector<float> values(std::size_t(g.voxelCount()));
    for (float& v : values) v = float(random() % 500);
    for (int hot = 0; hot < 4; ++hot) values[random() % values.size()] = 992.0f;
    const auto volume = makeFloatVolume(g, [&](int i, int j, int k) {
        return values[(std::size_t(k) * 23 + std::size_t(j)) * 19 + std::size_t(i)];
    });
    TransferFunction tf;  // visible only over [990, 995]: the four hot voxels' neighbourhoods
    tf.opacityPoints = {{989.0, 0.0}, {990.0, 0.5}, {995.0, 0.5}, {996.0, 0.0}};
    tf.colorPoints = {{0.0, glm::dvec3(1.0)}, {1000.0, glm::dvec3(1.0)}};
    const Scene scene(volume, tf);
    for (const double radius : {1.3, 4.0}) {
        const int reach = int(std::ceil(2.0 * radius));
        std::int64_t expected = 0;
        for (int k = 0; k < g.dims.z; ++k)
            for (int j = 0; j < g.dims.y; ++j)
                for (int i = 0; i < g.dims.x; ++i) {
                    double lo = 1e9, hi = -1e9;
                    for (int c = std::max(0, k - reach); c <= std::min(g.dims.z - 1, k + reach); ++c)
                        for (int b = std::max(0, j - reach); b <= std::min(g.dims.y - 1, j + reach); ++b)
                            for (int a = std::max(0, i - reach); a <= std::min(g.dims.x - 1, i + reach); ++a) {
                                lo = std::min(lo, volume->value(a, b, c));
                                hi = std::max(hi, volume->value(a, b, c));
                            }
                    if (scene.tfTable().maxAlphaOver(lo, hi) > 0.0) ++expected;
                }
        SplatOptions options;
        options.radius = radius;
        options.sigma = 0.5;
        SplatRenderer renderer(options);
        RenderSettings settings;
        settings.width = settings.height = 16;
        RenderStats stats;
        render(renderer, scene, frameVolume(g), settings, &stats);
        EXPECT_GT(expected, 0) << radius;
        EXPECT_LT(expected, g.voxelCount()) << radius;
        EXPECT_EQ(stats.extra.at("contributing_voxels"), double(expected)) << "radius " << radius;
    }
}

TEST(SplatRenderer, TransparentTfGivesExactlyTheBackground) {
    auto volume = makeMarschnerLobbVolume(15);
    Scene scene(volume, constantTf(0.0, glm::dvec3(1.0)));
    scene.background = glm::dvec3(0.3, 0.2, 0.1);
    RenderSettings settings;
    settings.width = settings.height = 24;
    RenderStats stats;
    const Image image = splat(scene, frameVolume(volume->geometry()), settings, &stats);
    for (const glm::dvec4& p : image.pixels) EXPECT_EQ(p, glm::dvec4(scene.background, 0.0));
    EXPECT_EQ(stats.extra.at("contributing_voxels"), 0.0);
}

TEST(SplatRenderer, SkipsOccludedVoxelsWithinItsBound) {
    auto volume = std::make_shared<const Volume>(makeBall(40));
    Scene scene(volume, ballTf(50.0, 100.0, 1.0));
    RenderSettings settings;
    settings.width = settings.height = 64;
    Camera camera = frameVolume(volume->geometry());
    camera.zoom = 2.5;  // the ball fills the view, so that every 16x16 tile turns opaque
    RenderStats skipping, all;
    SplatRenderer skipper;
    SplatOptions never;
    never.opaqueAlpha = 2.0;  // no pixel ever reaches it
    SplatRenderer everything(never);
    const Image a = render(skipper, scene, camera, settings, &skipping);
    const Image b = render(everything, scene, camera, settings, &all);
    // Occluded voxels are skipped one by one until a band is wholly opaque, then the band stops.
    std::printf("opaque ball: %.0f footprint splats with occlusion skipping, %.0f without (%.0f skipped one by one)\n",
                skipping.extra.at("footprint_splats"), all.extra.at("footprint_splats"),
                skipping.extra.at("occluded_splats"));
    EXPECT_GT(skipping.extra.at("occluded_splats"), 0.0);
    EXPECT_LT(skipping.extra.at("footprint_splats"), 0.7 * all.extra.at("footprint_splats"));
    EXPECT_EQ(all.extra.at("occluded_splats"), 0.0);
    // What is left unseen behind alpha >= 0.999 changes a pixel by at most 1e-3.
    EXPECT_LT(compareImages(a, b).maxAbs, 1e-3);
}

TEST(SplatRenderer, RefusesOtherModesAndBadKernels) {
    auto volume = makeMarschnerLobbVolume(9);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 8;
    for (CompositeMode mode : {CompositeMode::Mip, CompositeMode::MinIp, CompositeMode::Average}) {
        settings.mode = mode;
        EXPECT_THROW(splat(scene, frameVolume(volume->geometry()), settings), UsageError);
    }
    EXPECT_THROW(SplatRenderer(SplatOptions{0.3, 0.2, 0.5, 0.999}), UsageError);  // radius < 0.5: gaps
    EXPECT_THROW(SplatRenderer(SplatOptions{1.3, 0.0, 0.5, 0.999}), UsageError);
    EXPECT_THROW(SplatRenderer(SplatOptions{1.3, 0.5, 0.0, 0.999}), UsageError);
}

}  // namespace
}  // namespace volscope
