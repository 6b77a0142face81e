// Bricked GPU volumes (src/render/gl/brick_pool.h): the layout and the pool's ranges on the CPU (label cpu); per GL
// backend (labels gl;egl and gl;osmesa; a backend this machine lacks skips with a message), both GL renderers with
// bricks forced small against the same renderer on one texture, every mode, parallel and perspective; the lowered
// texture limit; empty bricks never uploaded and a TF edit uploading only the newly visible; the budget's errors.
// Volumes of 41^3 (3x3x3 bricks of 16) and images of 48^2: seconds on llvmpipe.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/camera.h"
#include "core/error.h"
#include "core/image.h"
#include "core/scene.h"
#include "render/gl/brick_grid.h"
#include "core/volume_pyramid.h"
#include "render/gl/brick_pool.h"
#include "render/gl/raymarch_renderer.h"
#include "render/gl/slicing_renderer.h"
#include "render/render_options.h"
#include "test_scenes.h"

namespace volscope {
namespace {

using gl::GlBackend;
using namespace test;

// --- CPU: layout and ranges ----------------------------------------------------------------------------------------

TEST(BrickLayout, BrickEdgeIsTheTextureLimitLessTheApronsInMultiplesOfSixteen) {
    const std::size_t lots = std::size_t(1) << 40;
    gl::BrickLayout l = gl::planBrickLayout({256, 256, 2408}, 2, gl::kDefaultBrickSize, 2048, lots, 16);
    EXPECT_EQ(l.brickSize, 128);
    EXPECT_EQ(l.brickCount, glm::ivec3(2, 2, 19));
    EXPECT_EQ(l.slotSize, 131);
    EXPECT_EQ(l.capacity(), 77);  // 76 bricks; the fewest slots in a grid of at most 15 (2048 / 131) per axis: 7x11
    for (int a = 0; a < 3; ++a) EXPECT_LE(l.poolDims()[a], 2048);
    // 64 - 3 = 61, down to 48 and 32, whose one slot per axis holds too few of the bricks; 16 fits 27 slots.
    l = gl::planBrickLayout({24, 24, 72}, 4, gl::kDefaultBrickSize, 64, lots, 16);
    EXPECT_EQ(l.brickSize, 16);
    EXPECT_EQ(l.brickCount, glm::ivec3(2, 2, 5));
    EXPECT_EQ(l.capacity(), 27);
    for (int a = 0; a < 3; ++a) EXPECT_LE(l.poolDims()[a], 64);
    // 41^3 voxels and their aprons cannot fit one 32^3 texture at any brick size.
    try {
        gl::planBrickLayout({41, 41, 41}, 4, gl::kDefaultBrickSize, 32, lots, 16);
        ADD_FAILURE() << "a pool past the texture limit";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::BadInput);
    }
    l = gl::planBrickLayout({41, 41, 41}, 4, 8, 2048, lots, 16);  // below 16 stays as asked
    EXPECT_EQ(l.brickSize, 8);
    EXPECT_EQ(l.capacity(), 216);
}

TEST(BrickLayout, BudgetBoundsThePoolAndOneSlotIsTheLeast) {
    const gl::BrickLayout l = gl::planBrickLayout({100, 100, 100}, 2, 16, 2048, 10 * 19 * 19 * 19 * 2 + 5, 16);
    EXPECT_EQ(l.capacity(), 10);
    EXPECT_LE(l.slotBytes() * std::size_t(l.capacity()), std::size_t(10 * 19 * 19 * 19 * 2 + 5));
    EXPECT_THROW(gl::planBrickLayout({100, 100, 100}, 2, 16, 2048, 19 * 19 * 19 * 2 - 1, 16), UsageError);
    // The same when the edge asked for is first rounded down to a multiple of 16 (40 -> 32, a 35^3 slot).
    EXPECT_THROW(gl::planBrickLayout({100, 100, 100}, 2, 40, 2048, 35 * 35 * 35 * 2 - 1, 16), UsageError);
    EXPECT_TRUE(gl::needsBricks({100, 100, 100}, 2, 64, std::size_t(1) << 30, 0));  // past the limit
    EXPECT_TRUE(gl::needsBricks({100, 100, 100}, 2, 2048, 1999999, 0));            // past the budget
    EXPECT_TRUE(gl::needsBricks({100, 100, 100}, 2, 2048, std::size_t(1) << 30, 16));  // forced
    EXPECT_FALSE(gl::needsBricks({100, 100, 100}, 2, 2048, 2000000, 0));
}

// The pool's ranges come from the occupancy grid's: each must hold the range the voxels give directly.
TEST(BrickGrid, CoarsenedRangesHoldTheDirectOnes) {
    auto volume = makeMarschnerLobbVolume(41);
    const gl::BrickGrid fine = gl::computeBrickGrid(*volume, 8);
    const gl::BrickGrid coarse = gl::coarsenBrickGrid(fine, 2), direct = gl::computeBrickGrid(*volume, 16);
    ASSERT_EQ(coarse.count, direct.count);
    for (std::size_t b = 0; b < direct.brickCount(); ++b) {
        EXPECT_LE(coarse.minValue[b], direct.minValue[b]) << b;
        EXPECT_GE(coarse.maxValue[b], direct.maxValue[b]) << b;
        // ... and not much more: the fine bricks' aprons reach no further than the coarse one's.
        EXPECT_NEAR(coarse.minValue[b], direct.minValue[b], 1e-4) << b;
        EXPECT_NEAR(coarse.maxValue[b], direct.maxValue[b], 1e-4) << b;
    }
}

TEST(GpuMemoryOption, OutOfRangeIsAUsageError) {
    const RenderOption* o = findRenderOption("gpu-memory");
    ASSERT_NE(o, nullptr);
    RenderConfig config;
    EXPECT_THROW(setOption(config, *o, "-1"), UsageError);
    EXPECT_THROW(setOption(config, *o, "1e9"), UsageError);
    EXPECT_THROW(setOption(config, *o, "lots"), UsageError);
    setOption(config, *o, "300");
    EXPECT_EQ(config.options.raymarch.bricking.gpuMemoryMib, 300);
    EXPECT_EQ(config.options.slicing.bricking.gpuMemoryMib, 300);
}

// A row of 8 bricks seen from +x (priority -x): 5 slots hold level 1's 4 bricks and then one split, the nearest.
TEST(BrickLevels, NearestBricksStayFineAndTheRestComeFromCoarserLevels) {
    const glm::ivec3 row(8, 1, 1);
    std::vector<std::uint8_t> needed(8, std::uint8_t{1});
    std::vector<double> priority(8);
    for (int x = 0; x < 8; ++x) priority[std::size_t(x)] = -x;
    EXPECT_EQ(gl::chooseBrickLevels(row, needed, priority, 5, 3), (std::vector<int>{1, 1, 1, 1, 1, 1, 0, 0}));
    // Everything fits: all fine, as without levels.
    EXPECT_EQ(gl::chooseBrickLevels(row, needed, priority, 8, 3), std::vector<int>(8, 0));
    // Only visible bricks count: 0 and 1 transparent, so level 1 needs 3 slots and 2 more split the two nearest.
    needed[0] = needed[1] = 0;
    EXPECT_EQ(gl::chooseBrickLevels(row, needed, priority, 5, 3), (std::vector<int>{-1, -1, 1, 1, 0, 0, 0, 0}));
    // A split that costs no slot (one needed child) is taken whatever its priority: 6 and 7 would need one more.
    needed[2] = 0;
    EXPECT_EQ(gl::chooseBrickLevels(row, needed, priority, 3, 3), (std::vector<int>{-1, -1, -1, 0, 1, 1, 1, 1}));
    // A transparent brick under a coarse one reads the coarse level, never a hole beside its neighbours.
    needed = {1, 0, 1, 1, 1, 1, 1, 1};
    EXPECT_EQ(gl::chooseBrickLevels(row, needed, priority, 2, 3), std::vector<int>(8, 2));
    // One slot: the whole row from level 3's one brick; none at all is refused (exit 3).
    EXPECT_EQ(gl::chooseBrickLevels(row, needed, priority, 1, 3), std::vector<int>(8, 3));
    try {
        gl::chooseBrickLevels(row, needed, priority, 0, 3);
        ADD_FAILURE() << "a choice with no slot";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::BadInput);
        EXPECT_NE(std::string(e.what()).find("coarsest level"), std::string::npos) << e.what();
    }
}

// --- GL: bricked against one texture -------------------------------------------------------------------------------

struct Case {
    const char* name;
    CompositeMode mode = CompositeMode::Composite;
    bool shade = false, emphasis = false, preintegration = false, exactFiltering = false, gradientTf = false;
};

class BrickingTest : public testing::TestWithParam<GlBackend> {
protected:
    void SetUp() override {
        try {
            (void)makeRaymarchRenderer(GetParam());
        } catch (const GlUnavailable& e) {
            GTEST_SKIP() << "no " << gl::glBackendName(GetParam()) << " context on this machine: " << e.what();
        }
    }
    static gl::BrickingOptions forced(int brickSize = 16, int textureLimit = 0) {
        gl::BrickingOptions b;
        b.brickSize = brickSize;
        b.textureLimit = textureLimit;
        return b;
    }
};

std::string backendName(const testing::TestParamInfo<GlBackend>& info) {
    return info.param == GlBackend::Egl ? "Egl" : "OsMesa";
}

Scene sceneFor(const Case& c, std::shared_ptr<const Volume> volume) {
    TransferFunction tf = c.emphasis ? mlBoundaryTf(1.0) : c.gradientTf ? mlBoundaryTf() : mlCompositeTf();
    Scene scene(std::move(volume), tf);
    scene.material.shade = c.shade;
    return scene;
}

// Samples read the texels the one texture gives them (brick_pool.h), so the images agree to float rounding (the
// compiled shaders differ: measured at most 3e-7 RMSE, 7e-6 max here, exact filtering or not); held to the stress
// suite's ray-marcher tolerance (tests/stress_test.cpp, RMSE 5e-5, max 5e-4).
constexpr double kRmse = 5e-5, kMaxAbs = 5e-4;

// The one-texture image against the bricked one, within the stress suite's tolerance; and not an empty picture, which
// would match any other empty one.
void expectBrickedMatches(const Image& one, const Image& bricked, const std::string& label) {
    const ImageDifference d = compareImages(one, bricked);
    std::printf("[ bricked  ] %-40s RMSE %.3g max %.3g\n", label.c_str(), d.rmse, d.maxAbs);
    EXPECT_LE(d.rmse, kRmse) << label;
    EXPECT_LE(d.maxAbs, kMaxAbs) << label;
    EXPECT_GT(compareImages(one, Image(one.width, one.height)).rmse, 0.01) << label << ": the picture is empty";
}

TEST_P(BrickingTest, RaymarcherBrickedEqualsOneTextureInEveryMode) {
    auto volume = makeMarschnerLobbVolume(41);
    const Case cases[] = {{"composite"},
                          {"mip", CompositeMode::Mip},
                          {"minip", CompositeMode::MinIp},
                          {"average", CompositeMode::Average},
                          {"shaded", CompositeMode::Composite, true},
                          {"shaded exact", CompositeMode::Composite, true, false, false, true},
                          {"gradient tf", CompositeMode::Composite, false, false, false, false, true},
                          {"boundary emphasis", CompositeMode::Composite, false, true},
                          {"preintegrated", CompositeMode::Composite, false, false, true}};
    for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
        for (const Case& c : cases) {
            RaymarchOptions options;
            options.preintegration = c.preintegration;
            if (c.exactFiltering) options.filtering = RaymarchOptions::Filtering::Exact;
            auto one = makeRaymarchRenderer(GetParam(), options);
            options.bricking = forced();
            auto bricked = makeRaymarchRenderer(GetParam(), options);
            const Scene scene = sceneFor(c, volume);
            const Camera camera = orbitCamera(volume->geometry(), 35, 25, projection);
            RenderSettings settings;
            settings.width = settings.height = 48;
            settings.mode = c.mode;
            RenderStats s1, s2;
            const Image a = one->render(scene, camera, settings, s1);
            const Image b = bricked->render(scene, camera, settings, s2);
            const std::string label = std::string(c.name) + (projection == Projection::Perspective ? ", perspective" : "");
            EXPECT_EQ(s1.extra["bricked"], 0.0) << label;
            EXPECT_EQ(s2.extra["bricked"], 1.0) << label;
            EXPECT_EQ(s2.extra["brick_size"], 16.0) << label;
            expectBrickedMatches(a, b, "raymarch " + label + " (" + std::to_string(int(s2.extra["bricks_resident"])) +
                                           " of 27 bricks resident)");
        }
    }
}

TEST_P(BrickingTest, SlicerBrickedEqualsOneTexture) {
    auto volume = makeMarschnerLobbVolume(41);
    const Case cases[] = {{"composite"},
                          {"shaded", CompositeMode::Composite, true},
                          {"boundary emphasis", CompositeMode::Composite, false, true},
                          {"preintegrated", CompositeMode::Composite, false, false, true}};
    for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
        for (const Case& c : cases) {
            SlicingOptions options;
            options.preintegration = c.preintegration;
            auto one = makeSlicingRenderer(GetParam(), options);
            options.bricking = forced();
            auto bricked = makeSlicingRenderer(GetParam(), options);
            const Scene scene = sceneFor(c, volume);
            const Camera camera = orbitCamera(volume->geometry(), 35, 25, projection);
            RenderSettings settings;
            settings.width = settings.height = 48;
            RenderStats s1, s2;
            const Image a = one->render(scene, camera, settings, s1);
            const Image b = bricked->render(scene, camera, settings, s2);
            const std::string label = std::string(c.name) + (projection == Projection::Perspective ? ", perspective" : "");
            EXPECT_EQ(s2.extra["bricked"], 1.0) << label;
            expectBrickedMatches(a, b, "slice " + label);
        }
    }
}

// An axis past the texture limit bricks by itself, with the limit as the brick-size parameter.
TEST_P(BrickingTest, LoweredTextureLimitBricksTheVolume) {
    VolumeGeometry g;
    g.dims = {24, 24, 72};  // the long axis past a limit of 64, as 2408 slices are past 2048
    auto volume = makeFloatVolume(g, [](int i, int j, int k) {
        return 0.5 + 0.5 * std::cos(i / 4.0) * std::sin(j / 5.0 + 0.3) * std::cos(k / 6.0);
    });
    const Scene scene(volume, mlCompositeTf());
    const Camera camera = orbitCamera(volume->geometry(), 20, 40);
    RenderSettings settings;
    settings.width = settings.height = 48;
    RaymarchOptions options;
    auto one = makeRaymarchRenderer(GetParam(), options);
    options.bricking = forced(0, 64);
    auto limited = makeRaymarchRenderer(GetParam(), options);
    SlicingOptions slicingOptions;
    slicingOptions.bricking = options.bricking;
    auto slicer = makeSlicingRenderer(GetParam(), slicingOptions);
    auto slicerOne = makeSlicingRenderer(GetParam());
    RenderStats s1, s2, s3, s4;
    const Image a = one->render(scene, camera, settings, s1), b = limited->render(scene, camera, settings, s2);
    EXPECT_EQ(s2.extra["bricked"], 1.0);
    EXPECT_EQ(s1.extra["bricked"], 0.0);
    EXPECT_EQ(s2.extra["brick_size"], 16.0);  // as planBrickLayout's test says
    const ImageDifference d = compareImages(a, b);
    EXPECT_LE(d.rmse, kRmse);
    EXPECT_LE(d.maxAbs, kMaxAbs);
    const Image c = slicerOne->render(scene, camera, settings, s3), e = slicer->render(scene, camera, settings, s4);
    EXPECT_EQ(s4.extra["bricked"], 1.0);
    EXPECT_GT(compareImages(a, Image(48, 48)).rmse, 0.01) << "the picture is empty";
    const ImageDifference ds = compareImages(c, e);
    EXPECT_LE(ds.rmse, kRmse);
    EXPECT_LE(ds.maxAbs, kMaxAbs);
}

// A ball in one corner: the bricks the TF makes empty are never uploaded, a TF edit uploads only those it makes
// visible, and an unchanged TF uploads nothing.
TEST_P(BrickingTest, EmptyBricksStayOffTheGpuAndATfEditUploadsOnlyTheNewlyVisible) {
    VolumeGeometry g;
    g.dims = {48, 48, 48};
    auto volume = makeFloatVolume(g, [](int i, int j, int k) {
        const double r = std::sqrt(double((i - 8) * (i - 8) + (j - 8) * (j - 8) + (k - 8) * (k - 8)));
        return r < 6.0 ? 1.0 : (i + j + k) / 300.0;  // 0 .. 0.47 outside the ball
    });
    TransferFunction ball;
    ball.opacityPoints = {{0.0, 0.0}, {0.8, 0.0}, {1.0, 0.5}};
    ball.colorPoints = {{0.0, {1.0, 1.0, 1.0}}, {1.0, {1.0, 1.0, 1.0}}};
    Scene scene(volume, ball);
    const Camera camera = orbitCamera(g, 30, 30);
    RenderSettings settings;
    settings.width = settings.height = 48;
    RaymarchOptions options;
    auto one = makeRaymarchRenderer(GetParam(), options);
    options.bricking = forced();
    auto bricked = makeRaymarchRenderer(GetParam(), options);
    RenderStats s, s1;
    Image b = bricked->render(scene, camera, settings, s);
    Image a = one->render(scene, camera, settings, s1);
    EXPECT_EQ(s.extra["bricks_resident"], 1.0);  // the ball's brick; the 26 others hold no value above 0.47
    EXPECT_EQ(s.extra["bricks_uploaded"], 1.0);
    EXPECT_LE(compareImages(a, b).rmse, kRmse);
    b = bricked->render(scene, camera, settings, s);
    EXPECT_EQ(s.extra["bricks_uploaded"], 0.0);
    // Values above 0.3 become visible: the ramp's far bricks (i + j + k > 90) join, the ball's stays.
    TransferFunction more = ball;
    more.opacityPoints = {{0.0, 0.0}, {0.3, 0.0}, {0.47, 0.05}, {1.0, 0.5}};
    scene.setTransferFunction(more);
    b = bricked->render(scene, camera, settings, s);
    a = one->render(scene, camera, settings, s1);
    const double resident = s.extra["bricks_resident"];
    EXPECT_GT(resident, 1.0);
    EXPECT_LT(resident, 27.0);
    EXPECT_EQ(s.extra["bricks_uploaded"], resident - 1.0);
    EXPECT_LE(compareImages(a, b).rmse, kRmse);
    // MIP needs every brick: the rest come now.
    settings.mode = CompositeMode::Mip;
    b = bricked->render(scene, camera, settings, s);
    a = one->render(scene, camera, settings, s1);
    EXPECT_EQ(s.extra["bricks_resident"], 27.0);
    EXPECT_EQ(s.extra["bricks_uploaded"], 27.0 - resident);
    EXPECT_LE(compareImages(a, b).rmse, kRmse);
}

TEST_P(BrickingTest, BudgetBelowOneBrickIsAUsageErrorAndThePoolRefusesOverflow) {
    auto volume = makeMarschnerLobbVolume(41);
    const Scene scene(volume, mlCompositeTf());
    const Camera camera = orbitCamera(volume->geometry(), 20, 40);
    RenderSettings settings;
    settings.width = settings.height = 16;
    RaymarchOptions options;
    options.bricking = forced(gl::kDefaultBrickSize);
    options.bricking.gpuMemoryMib = 1;  // less than one 131^3 R32F slot (8.6 MiB): a usage error
    auto renderer = makeRaymarchRenderer(GetParam(), options);
    RenderStats stats;
    try {
        renderer->render(scene, camera, settings, stats);
        ADD_FAILURE() << "rendered with a budget below one brick";
    } catch (const UsageError& e) {
        EXPECT_NE(std::string(e.what()).find("--gpu-memory"), std::string::npos) << e.what();
    }
    // The pool itself refuses more bricks than its slots, naming both, before uploading any (exit 3).
    renderer.reset();
    auto current = makeRaymarchRenderer(GetParam());  // its context is current
    const gl::BrickLayout layout = gl::planBrickLayout(volume->dims(), 4, 16, 2048, 19 * 19 * 19 * 4, 16);
    ASSERT_EQ(layout.capacity(), 1);
    gl::BrickPool pool;
    pool.create(*volume, gl::volumeTextureFormat(*volume), layout);
    std::vector<std::uint8_t> needed(layout.bricks(), std::uint8_t{0});
    needed[0] = needed[5] = 1;
    try {
        pool.makeResident(needed);
        ADD_FAILURE() << "made more bricks resident than the pool has slots";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::BadInput) << e.what();
        EXPECT_NE(std::string(e.what()).find("2 visible bricks"), std::string::npos) << e.what();
    }
    EXPECT_EQ(pool.uploadedBricks(), 0u);
}

// The whole-volume fallback (the test hook mixed levels replaced): a budget below the visible bricks draws the frame
// from the first pyramid level that fits, says so in its stats, equals a render of that level itself, and stays
// close to the full-resolution picture.
TEST_P(BrickingTest, TinyBudgetWholeVolumeLevelFallsBackToACoarserLevelAndSaysSo) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    const Camera camera = orbitCamera(volume->geometry(), 35, 25);
    RenderSettings settings;
    settings.width = settings.height = 48;
    settings.mode = CompositeMode::Mip;  // every brick needed
    RaymarchOptions options;
    auto full = makeRaymarchRenderer(GetParam(), options);
    // Bricks of 8 (11^3 R32F slots, 5.2 KiB): 1 MiB holds 197 of the 216 at full resolution; level 1 (21^3 voxels,
    // 27 bricks) fits.
    options.bricking = forced(8);
    options.bricking.gpuMemoryMib = 1;
    options.bricking.wholeVolumeLevel = true;
    auto tiny = makeRaymarchRenderer(GetParam(), options);
    RenderStats sFull, sTiny, sLevel;
    const Image a = full->render(scene, camera, settings, sFull);
    const Image b = tiny->render(scene, camera, settings, sTiny);
    EXPECT_EQ(sFull.extra["reduced_resolution"], 0.0);
    EXPECT_EQ(sTiny.extra["reduced_resolution"], 1.0);
    // The stand-in is the level itself: the same scene with the halved volume, on one texture.
    auto half = std::make_shared<const Volume>(halveVolume(*volume));
    ASSERT_EQ(half->dims(), glm::ivec3(21));
    const Scene levelScene = scene.withVolume(half, half->geometry().indexFromWorld() * volume->geometry().worldFromIndex());
    const Image c = full->render(levelScene, camera, settings, sLevel);
    const ImageDifference toLevel = compareImages(b, c), toFull = compareImages(a, b);
    std::printf("[ reduced  ] level 1 against its own render: %.3g RMSE; against full resolution: %.3g RMSE\n",
                toLevel.rmse, toFull.rmse);
    EXPECT_LE(toLevel.rmse, kRmse);
    EXPECT_LE(toLevel.maxAbs, kMaxAbs);
    // Half the resolution of a signal near its Nyquist rate: close, not equal.
    EXPECT_LT(toFull.rmse, 0.06);
    EXPECT_GT(toFull.rmse, kRmse) << "was the full-resolution image drawn after all?";
    // The slicer falls back the same way (pre-integrated: every brick needed).
    SlicingOptions slicingOptions;
    slicingOptions.bricking = options.bricking;
    slicingOptions.preintegration = true;
    auto slicer = makeSlicingRenderer(GetParam(), slicingOptions);
    RenderStats sSlice;
    settings.mode = CompositeMode::Composite;
    (void)slicer->render(scene, camera, settings, sSlice);
    EXPECT_GE(sSlice.extra["reduced_resolution"], 1.0);
}

// The slicer or the ray-marcher with these bricking options.
std::unique_ptr<Renderer> makeGlRenderer(GlBackend backend, bool slicer, const gl::BrickingOptions& bricking,
                                         bool preintegration) {
    if (slicer) {
        SlicingOptions o;
        o.bricking = bricking;
        o.preintegration = preintegration;
        return makeSlicingRenderer(backend, o);
    }
    RaymarchOptions o;
    o.bricking = bricking;
    o.preintegration = preintegration;
    return makeRaymarchRenderer(backend, o);
}

// Mixed levels (brick_pool.h): a 64^3 Marschner-Lobb in bricks of 16 (64 of 19^3 R32F slots, 27 KiB) under 1 MiB
// (38 slots): the near bricks full resolution, the rest at level 1. Against the full-resolution image the error
// must be within kMixedRmse, which the whole-volume fallback at the same budget exceeds, and not zero (some bricks
// are coarse); every renderer and mode, and the stats say how many bricks each level has.
constexpr double kMixedRmse = 0.018;
TEST_P(BrickingTest, MixedLevelsAreCloserThanTheWholeVolumeLevelAndSaySo) {
    auto volume = makeMarschnerLobbVolume(64);
    Scene scene(volume, mlCompositeTf());
    const Camera camera = orbitCamera(volume->geometry(), 30, 20, Projection::Perspective);
    RenderSettings settings;
    settings.width = settings.height = 48;
    gl::BrickingOptions tiny = forced(16);
    tiny.gpuMemoryMib = 1;
    gl::BrickingOptions whole = tiny;
    whole.wholeVolumeLevel = true;
    // The slicer draws composite only; pre-integrated, it needs every brick as MIP does.
    struct Mode {
        bool slicer;
        CompositeMode mode;
        bool preintegration;
    };
    for (const Mode m : {Mode{false, CompositeMode::Composite, false}, Mode{false, CompositeMode::Mip, false},
                         Mode{true, CompositeMode::Composite, false}, Mode{true, CompositeMode::Composite, true}}) {
        settings.mode = m.mode;
        {
            auto make = [&](const gl::BrickingOptions& bricking) {
                return makeGlRenderer(GetParam(), m.slicer, bricking, m.preintegration);
            };
            RenderStats sFull, sMixed, sWhole;
            const Image full = make({})->render(scene, camera, settings, sFull);
            const Image mixed = make(tiny)->render(scene, camera, settings, sMixed);
            const Image coarse = make(whole)->render(scene, camera, settings, sWhole);
            const ImageDifference dMixed = compareImages(full, mixed), dWhole = compareImages(full, coarse);
            const std::string label = std::string(m.slicer ? "slice " : "raymarch ") +
                                      (m.mode == CompositeMode::Mip ? "MIP" : m.preintegration ? "preintegrated" : "composite");
            std::printf("[ mixed    ] %-18s mixed RMSE %.3g max %.3g (levels 0/1/2: %g/%g/%g); whole level %g: RMSE %.3g\n",
                        label.c_str(), dMixed.rmse, dMixed.maxAbs, sMixed.extra["bricks_level_0"],
                        sMixed.extra["bricks_level_1"], sMixed.extra["bricks_level_2"],
                        sWhole.extra["reduced_resolution"], dWhole.rmse);
            EXPECT_EQ(sFull.extra["reduced_resolution"], 0.0) << label;
            EXPECT_EQ(sMixed.extra["reduced_resolution"], 1.0) << label;
            EXPECT_EQ(sWhole.extra["reduced_resolution"], 1.0) << label;
            EXPECT_GT(sMixed.extra["bricks_level_0"], 0.0) << label;
            EXPECT_GT(sMixed.extra["bricks_level_1"], 0.0) << label;
            EXPECT_LE(sMixed.extra["bricks_level_0"] + sMixed.extra["bricks_level_1"], 38.0) << label;
            EXPECT_GT(dMixed.rmse, kRmse) << label << ": were all bricks drawn at full resolution after all?";
            // Measured (llvmpipe): mixed 0.0135 composite, 0.0145 MIP; the whole volume at level 1 0.020-0.028.
            EXPECT_LT(dMixed.rmse, kMixedRmse) << label;
            EXPECT_GT(dWhole.rmse, kMixedRmse) << label << ": the tolerance must be tighter than the fallback's error";
        }
    }
}

// A field constant on planes (linear in x and z, constant along y) seen along y, its level-0 bricks nearest the
// camera and level 1 behind: the box filter and the trilinear reconstruction reproduce a linear field exactly, and
// the gradient's level-0 step sees the same slope on both levels, so the mixed image equals the full-resolution one
// to float rounding where the rays stay off the volume's outer voxel (which the coarse level clamps half a fine voxel
// further in). A gap or an offset at a level seam would show as a dark or shifted band.
TEST_P(BrickingTest, LinearFieldShowsNoSeamWhereLevelsMeet) {
    VolumeGeometry g;
    g.dims = {64, 64, 64};
    auto volume = makeFloatVolume(g, [](int i, int, int k) { return (i + 0.5 * k) / 96.0; });
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {1.0, 0.05}};
    tf.colorPoints = {{0.0, {0.1, 0.2, 0.9}}, {1.0, {1.0, 0.8, 0.3}}};
    Scene scene(volume, tf);
    scene.material.shade = true;
    const Camera camera = orbitCamera(g, 0, 0);  // the eye on -y, rays along +y
    RenderSettings settings;
    settings.width = settings.height = 48;
    for (const bool slicer : {false, true}) {
        auto make = [&](int gpuMemoryMib) {
            gl::BrickingOptions b = forced(16);
            b.gpuMemoryMib = gpuMemoryMib;
            return makeGlRenderer(GetParam(), slicer, b, false);
        };
        RenderStats sFull, sMixed;
        const Image full = make(0)->render(scene, camera, settings, sFull);
        const Image mixed = make(1)->render(scene, camera, settings, sMixed);
        ASSERT_EQ(sMixed.extra["reduced_resolution"], 1.0);
        ASSERT_GT(sMixed.extra["bricks_level_0"], 0.0);
        // The middle half of the image: the volume's projection spans more than it, off the outer voxels.
        double worst = 0.0, signal = 0.0;
        for (int y = 12; y < 36; ++y)
            for (int x = 12; x < 36; ++x)
                for (int c = 0; c < 3; ++c) {
                    worst = std::max(worst, std::abs(double(full.at(x, y)[c]) - double(mixed.at(x, y)[c])));
                    signal = std::max(signal, double(full.at(x, y)[c]));
                }
        std::printf("[ seam     ] %-8s largest difference %.3g of a largest value %.3g\n", slicer ? "slice" : "raymarch",
                    worst, signal);
        EXPECT_GT(signal, 0.05);
        EXPECT_LT(worst, 1e-4) << (slicer ? "slicer" : "ray-marcher");
    }
}

// The choice follows the camera in steps (which bricks it keeps fine is BrickLevels' test): a turn below
// kLevelChoiceTurnDegrees keeps it (nothing uploaded), a half turn remakes it (the far side's bricks come fine).
TEST_P(BrickingTest, FineBricksFollowTheCameraInSteps) {
    auto volume = makeMarschnerLobbVolume(64);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 16;
    settings.mode = CompositeMode::Mip;
    RaymarchOptions o;
    o.bricking = forced(16);
    o.bricking.gpuMemoryMib = 1;
    auto renderer = makeRaymarchRenderer(GetParam(), o);
    RenderStats s;
    (void)renderer->render(scene, orbitCamera(volume->geometry(), 0, 0), settings, s);
    EXPECT_GT(s.extra["bricks_uploaded"], 0.0);
    (void)renderer->render(scene, orbitCamera(volume->geometry(), 10, 0), settings, s);
    EXPECT_EQ(s.extra["bricks_uploaded"], 0.0) << "a 10 degree turn remade the choice";
    (void)renderer->render(scene, orbitCamera(volume->geometry(), 180, 0), settings, s);
    EXPECT_GT(s.extra["bricks_uploaded"], 0.0) << "a half turn kept the choice";
}

INSTANTIATE_TEST_SUITE_P(Egl, BrickingTest, testing::Values(GlBackend::Egl), backendName);
INSTANTIATE_TEST_SUITE_P(OsMesa, BrickingTest, testing::Values(GlBackend::OsMesa), backendName);

}  // namespace
}  // namespace volscope
