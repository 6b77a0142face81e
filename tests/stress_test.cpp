// The numerical stress suite (issue 7): every renderer, on scenes chosen to break numerics (extreme steps, opacities
// of exactly 0 and 1, a transfer-function spike one HU wide, zero gradients, degenerate and odd grids, extreme
// spacings, views exactly along axes and diagonals and a hair off them, an eye inside the volume, float32 values
// of 1e30 and denormals, thousands of thin samples), must give finite pixels in [0, 1], not crash, and stay within
// its stated error of the double-precision reference; the same inputs twice, and any thread count, give the same
// image bit for bit.
//
// Renderers come by name from makeRenderer(); kCpuRenderers and kGlRenderers below list them with their tolerances.
// The Fourier renderer draws line integrals only: FourierStress holds it to the cases that mean something in
// average mode (grids, spacings, views, values).
// Adding a renderer is one line in one of those tables. Images are tiny (16-32 px) and volumes small (<= 17^3): the
// suite runs in CI on two cores, and again under AddressSanitizer.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/camera.h"
#include "core/error.h"
#include "core/image.h"
#include "core/scene.h"
#include "core/volume.h"
#include "io/image_io.h"
#include "io/nrrd_writer.h"
#include "io/volume_reader.h"
#include "render/quality_levels.h"
#include "render/render_options.h"
#include "render/renderers.h"
#include "test_scenes.h"
#include "test_support.h"

namespace volscope {
namespace {

using namespace test;

// --- What each renderer is held to ---------------------------------------------------------------------------------

// Largest difference from the reference a renderer may show, over RGB (compareImages' RMSE and maximum), and from
// an analytic answer (a constant colour, Beer-Lambert) at pixels away from the silhouette.
struct Tolerance {
    double rmse;
    double maxAbs;
    double analytic;
};

struct RendererUnderTest {
    const char* name;  // as makeRenderer() takes it
    // Against the reference at the same settings, on the suite's scenes (smooth fields, small grids, tiny images).
    Tolerance tolerance;
    // Composites into an 8-bit target (the slice renderer's framebuffer): ThinSamplesAccumulate then expects the loss
    // an 8-bit target shows, instead of the reference's integral.
    bool eightBitTarget = false;
    // Cases this renderer is known to fail, with the bug: the case is skipped with that message (a bug in code this
    // suite may not change, listed so that it is fixed and the entry removed).
    std::map<std::string, std::string> knownBugs = {};
    // Cases where the method itself departs further from the reference than `tolerance`, with the error it is held
    // to instead (measured, and the reason beside it).
    std::map<std::string, Tolerance> methodTolerances = {};
    // The quality level (quality_levels.h) whose renderer options it is made with, then `knobs` over it (render
    // options by name), and the suffix of its test names.
    QualityLevel quality = QualityLevel::Normal;
    std::vector<QualityKnob> knobs = {};
    const char* label = nullptr;
};

// The renderer's options at its level and knobs.
RendererOptions optionsFor(const RendererUnderTest& r) {
    RenderConfig config;
    applyQualityLevel(config, r.quality);
    for (const QualityKnob& k : r.knobs) setOption(config, *findRenderOption(k.option), k.value);
    return config.options;
}

// The ray-marcher computes what the reference computes, in float: sample positions to ~1e-6 voxel, composited
// samples at 6e-8 relative each, float TF entries. gl_test measures 5e-7 RMSE / 2e-5 max on Marschner-Lobb; here
// the worst is the step of 1e-3 voxel, ~1.2e4 samples a ray whose float rounding adds up to 2.05e-5 RMSE (measured),
// hence 5e-5 / 5e-4. Against analytic answers: 1e-4 (1600 float compositing steps, measured 6.2e-5).
constexpr Tolerance kRaymarchTolerance{5e-5, 5e-4, 1e-4};

// Shear-warp is another method (pre-classified voxels, one sample per slice, a bilinear warp from an intermediate
// image): shearwarp_test measures 0.03-0.045 RMSE on Marschner-Lobb near its Nyquist rate. On the suite's scenes, a
// handful of voxels magnified to 16-32 pixels, the warp resamples silhouettes, and an opaque volume's silhouette
// pixel can swing the whole way between the TF colour and the background (0.775 in the constant-volume case): RMSE
// 0.08, max 0.8 (measured at most 0.072 and 0.73). Analytic answers away from the silhouette: 1e-4 (its classified
// colours are 16-bit, 1.5e-5 a step; measured 5.4e-5 on 16 thin slices).
constexpr Tolerance kShearWarpTolerance{0.08, 0.8, 1e-4};

// Splatting reconstructs with a Gaussian (radius 1.3, sigma 0.5 voxel), not trilinearly, and samples slabs of half
// a voxel: a blur of the reference. Worst measured here: RMSE 0.0665 (eye inside the volume, whose near slabs are
// cut by the near plane), max 0.38 (a 50:1 grid's silhouette): 0.085 and 0.5. Analytic: its slabs composite in
// double (Beer-Lambert to 5.3e-9 over 1600 samples), so the ray-marcher's 1e-4.
constexpr Tolerance kSplatTolerance{0.085, 0.5, 1e-4};

// Slicing samples where each pixel's ray meets a view-aligned plane, not at the reference's ray samples: equal in the
// limit, apart at coarse steps (RMSE 0.081 at 4 voxels, measured) and at an opaque volume's silhouette pixels (max
// 0.775, as for shear-warp): 0.1 and 0.8. Analytic: 1600 planes blended in RGBA32F, 1.28e-4 off Beer-Lambert: 2e-4.
constexpr Tolerance kSliceTolerance{0.1, 0.8, 2e-4};

// Fourier volume rendering: line integrals from a resampled spectrum (FourierStress below), on grids of a few voxels
// whose spectra are a handful of samples: measured RMSE 0.0456 (2x2x2), max 0.148 (5x7x11 and 1:50); the same
// figures at spacings of 1e-3 and 1e3 mm and at values of 1e30 and 1e-42. 1x1x1 and a constant volume are exact
// (4e-17). Hence 0.06 and 0.2; it draws no analytic cases here.
constexpr Tolerance kFourierTolerance{0.06, 0.2, 0.0};

// CPU renderers (test label cpu). Add a renderer here, or in kGlRenderers, with its tolerance.
const RendererUnderTest kCpuRenderers[] = {
    // Itself: 0. Analytic answers: 1e-7, its TF table's float entries (0.02 is 0.0199999996).
    {"reference", {0.0, 0.0, 1e-7}},
    {"splat", kSplatTolerance},
    // Pre-classification: voxels are classified before interpolation, so a TF spike narrower than the value step
    // between neighbouring voxels (10 HU here) is seen at voxels, not where the field crosses it: measured RMSE
    // 0.117, max 0.443, looking along the ramp; inherent to the method (Lacroute & Levoy 1994 classify voxels).
    {"shearwarp", kShearWarpTolerance, false, {}, {{"spike", {0.15, 0.6, 1e-4}}}},
    // Post-classified (shearwarp/post_classified.h, the level high's, with 16 samples a voxel slice): samples are
    // classified where the field crosses the spike, as the reference does, so the spike needs no allowance. (At
    // 2 a slice, samples half a voxel apart step over a spike 0.1 voxel thick along the ray: RMSE 0.082 looking
    // along the ramp, measured; pre-integration, not classification, is what would catch it.)
    {"shearwarp", kShearWarpTolerance, false, {}, {}, QualityLevel::High, {{"intermediate-slices", "16"}},
     "post_classified"},
};

// Renderers that need an OpenGL context (test label gl); skipped with a message where none can be made.
const RendererUnderTest kGlRenderers[] = {
    {"slice", kSliceTolerance, false, {}},
    {"raymarch", kRaymarchTolerance, false, {}},
};

void PrintTo(const RendererUnderTest& r, std::ostream* out) { *out << r.name; }

std::string describe(const ImageDifference& d) {
    char s[128];
    std::snprintf(s, sizeof s, "RMSE %.3g, max %.3g, SSIM %.5f", d.rmse, d.maxAbs, d.ssim);
    return s;
}

// --- Scenes --------------------------------------------------------------------------------------------------------

VolumeGeometry grid(glm::ivec3 dims, glm::dvec3 spacing = glm::dvec3(1.0)) {
    VolumeGeometry g;
    g.dims = dims;
    g.spacing = spacing;
    return g;
}

// A smooth field over [0, 100] on any grid: a blob off the centre plus a ramp, so that gradients point every way and
// no voxel is special. Index coordinates are normalised to [-1, 1] per axis (0 on an axis of one voxel).
double smoothField(const VolumeGeometry& g, int i, int j, int k) {
    const glm::dvec3 n = glm::dvec3(g.dims - 1);
    auto unit = [&](int v, int a) { return n[a] > 0 ? 2.0 * v / n[a] - 1.0 : 0.0; };
    const glm::dvec3 p(unit(i, 0), unit(j, 1), unit(k, 2));
    const glm::dvec3 c(0.2, -0.1, 0.15);
    return 70.0 * std::exp(-2.0 * glm::dot(p - c, p - c)) + 15.0 * (p.x + 1.0);
}

std::shared_ptr<const Volume> smoothVolume(const VolumeGeometry& g, double scale = 1.0) {
    return makeVolume<float>(g, [&](int i, int j, int k) { return scale * smoothField(g, i, j, k); });
}

// Semi-transparent over the smooth field's range: invisible below 20, colour and opacity rising to 100. `scale`
// stretches the value axis (for volumes of 1e30 or denormal values).
TransferFunction smoothTf(double scale = 1.0) {
    TransferFunction tf;
    tf.opacityPoints = {{20.0 * scale, 0.0}, {60.0 * scale, 0.2}, {100.0 * scale, 0.6}};
    tf.colorPoints = {{0.0, {0.2, 0.3, 0.9}}, {50.0 * scale, {0.9, 0.5, 0.2}}, {100.0 * scale, {1.0, 0.95, 0.9}}};
    return tf;
}

// A background every renderer holds exactly: the GL renderers pass it as float uniforms.
const glm::dvec3 kBackground(0.25, 0.5, 0.125);

Scene smoothScene(std::shared_ptr<const Volume> volume, double scale = 1.0) {
    Scene scene(std::move(volume), smoothTf(scale));
    scene.background = kBackground;
    return scene;
}

RenderSettings tinySettings(int size = 24) {
    RenderSettings s;
    s.width = s.height = size;
    s.stepVoxels = 0.25;
    return s;
}

Camera orbit(const VolumeGeometry& g, double azimuth, double elevation, Projection projection = Projection::Orthographic) {
    return cameraFor(g, {projection, azimuth, elevation, 0.0});
}

// The chord of pixel (x, y)'s ray through the volume box when the chords of every pixel within 3 of it are at
// least `minChord` mm long: a pixel away from the silhouette by more than a voxel's footprint on the suite's images
// (about 3 pixels), which a renderer that resamples an intermediate image (the shear-warp) does not blend with the
// background or with the partial slices at the volume's edge. nullopt otherwise.
std::optional<Chord> interiorChord(const VolumeGeometry& g, const Camera& camera, int x, int y, int width, int height,
                                   double minChord) {
    constexpr int kMargin = 3;
    const OrientedBox box = volumeBox(g);
    std::optional<Chord> centre;
    for (int dy = -kMargin; dy <= kMargin; ++dy)
        for (int dx = -kMargin; dx <= kMargin; ++dx) {
            const auto c = chordThrough(box, camera.rayThroughPixel(x + dx, y + dy, width, height), tMinFor(camera));
            if (!c || c->length() < minChord) return std::nullopt;
            if (dx == 0 && dy == 0) centre = c;
        }
    return centre;
}

// A constant box of opacity `alpha` per unit distance, white, unshaded, over black: each pixel at least 15.9 voxels
// inside it against Beer-Lambert's 1 - (1 - alpha)^chord. The worst pixel; `hits` counts the pixels held.
struct BeerLambertError {
    double error = 0.0, expected = 0.0, got = 0.0;
};
BeerLambertError worstBeerLambertError(const Image& image, const VolumeGeometry& g, const Camera& camera, double alpha,
                                       int& hits) {
    BeerLambertError worst;
    hits = 0;
    for (int y = 0; y < image.height; ++y)
        for (int x = 0; x < image.width; ++x) {
            const auto chord = interiorChord(g, camera, x, y, image.width, image.height, 15.9);
            if (!chord) continue;
            ++hits;
            const double expected = 1.0 - std::pow(1.0 - alpha, chord->length());
            if (std::abs(image.at(x, y).r - expected) > worst.error)
                worst = {std::abs(image.at(x, y).r - expected), expected, image.at(x, y).r};
        }
    return worst;
}

// --- The fixture -----------------------------------------------------------------------------------------------------

class StressTest : public testing::TestWithParam<RendererUnderTest> {
protected:
    void SetUp() override {
        try {
            renderer_ = makeRenderer(GetParam().name, optionsFor(GetParam()));
        } catch (const GlUnavailable& e) {
            GTEST_SKIP() << GetParam().name << " needs OpenGL, and no context can be made here: " << e.what();
        }
    }

    const char* knownBug(const std::string& caseName) const {
        const auto& bugs = GetParam().knownBugs;
        const auto it = bugs.find(caseName);
        return it == bugs.end() ? nullptr : it->second.c_str();
    }

    Image render(const Scene& scene, const Camera& camera, const RenderSettings& settings) {
        RenderStats stats;
        return renderer_->render(scene, camera, settings, stats);
    }

    static Image reference(const Scene& scene, const Camera& camera, const RenderSettings& settings) {
        static const std::unique_ptr<Renderer> ref = makeRenderer("reference");
        RenderStats stats;
        return ref->render(scene, camera, settings, stats);
    }

    // Renders, checks every pixel finite and in [0, 1], and holds the image to the reference within `tolerance`
    // (the renderer's own by default). Returns the image.
    Image check(const std::string& label, const Scene& scene, const Camera& camera, const RenderSettings& settings,
                std::optional<Tolerance> tolerance = std::nullopt) {
        const Tolerance tol = tolerance.value_or(GetParam().tolerance);
        const Image image = render(scene, camera, settings);
        EXPECT_EQ(image.width, settings.width);
        EXPECT_EQ(image.height, settings.height);
        EXPECT_TRUE(allFiniteInUnitRange(image)) << label << ": a pixel is NaN, infinite or outside [0, 1]";
        const Image ref = reference(scene, camera, settings);
        const ImageDifference d = compareImages(image, ref);
        std::printf("[ %-9s ] %-44s %s\n", GetParam().name, label.c_str(), describe(d).c_str());
        EXPECT_LE(d.rmse, tol.rmse) << label << ": " << describe(d);
        EXPECT_LE(d.maxAbs, tol.maxAbs) << label << ": " << describe(d);
        if (d.rmse > tol.rmse || d.maxAbs > tol.maxAbs) writeFailure(label, image, ref);
        return image;
    }

    void checkScaledValues(const std::string& name, double scale);

    // A failed comparison leaves both images, 8x magnified, in the test's temporary folder, to be looked at.
    void writeFailure(const std::string& label, const Image& image, const Image& ref) const {
        const std::filesystem::path dir = std::filesystem::path(testing::TempDir()) / "volscope-stress";
        std::filesystem::create_directories(dir);
        std::string stem = std::string(GetParam().name) + "-" + label;
        for (char& c : stem)
            if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-') c = '_';
        auto magnified = [](const Image& small) {
            constexpr int kScale = 8;
            Image big(small.width * kScale, small.height * kScale);
            for (int y = 0; y < big.height; ++y)
                for (int x = 0; x < big.width; ++x) big.at(x, y) = small.at(x / kScale, y / kScale);
            return big;
        };
        writeImage(magnified(image), dir / (stem + ".png"));
        writeImage(magnified(ref), dir / (stem + "-reference.png"));
        std::printf("[ %-9s ] wrote %s{,-reference}.png\n", GetParam().name, (dir / stem).c_str());
    }

    std::unique_ptr<Renderer> renderer_;
};

#define SKIP_IF_KNOWN_BUG(caseName)                                                                    \
    if (const char* bug = knownBug(caseName))                                                          \
    GTEST_SKIP() << GetParam().name << " fails '" << (caseName) << "', a known bug: " << bug

std::string rendererName(const testing::TestParamInfo<RendererUnderTest>& info) {
    const std::string name = info.param.name;
    return info.param.label ? name + "_" + info.param.label : name;
}

// --- Sampling step ---------------------------------------------------------------------------------------------------

// From 1e-3 voxel (thousands of samples a ray: on an 8x8 image, so that it stays fast) to 4 voxels (fewer samples
// than voxels), each held to the reference at the same step. Renderers that place samples themselves (shear-warp:
// one a slice) are compared all the same: their tolerance states how far from the reference they may be.
TEST_P(StressTest, StepFromAThousandthOfAVoxelToFourVoxels) {
    SKIP_IF_KNOWN_BUG("step");
    const VolumeGeometry g = grid({9, 9, 9});
    const Scene scene = smoothScene(smoothVolume(g));
    const Camera camera = orbit(g, 30, 20);
    for (double step : {1e-3, 1e-2, 0.1, 0.5, 1.0, 2.0, 4.0}) {
        RenderSettings settings = tinySettings(step < 1e-2 ? 8 : 24);
        settings.stepVoxels = step;
        check("step " + std::to_string(step) + " voxel", scene, camera, settings);
    }
}

// --- Opacity 0 and 1 -------------------------------------------------------------------------------------------------

TEST_P(StressTest, OpacityZeroEverywhereIsExactlyTheBackground) {
    SKIP_IF_KNOWN_BUG("opacity 0");
    const VolumeGeometry g = grid({7, 6, 5});
    Scene scene(smoothVolume(g), constantTf(0.0, glm::dvec3(1.0, 0.0, 0.0)));
    scene.background = kBackground;
    for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
        const Image image = render(scene, orbit(g, 30, 20, projection), tinySettings());
        for (const glm::dvec4& p : image.pixels) {
            ASSERT_EQ(glm::dvec3(p), kBackground) << "a transparent volume changed the background";
            ASSERT_EQ(p.a, 0.0);
        }
    }
}

// Opaque everywhere, unshaded: every ray that meets the box shows the TF colour exactly (its first sample has
// alpha' = 1 whatever its length), every other ray the background.
TEST_P(StressTest, OpacityOneEverywhereShowsTheFirstSample) {
    SKIP_IF_KNOWN_BUG("opacity 1");
    const VolumeGeometry g = grid({7, 6, 5});
    const glm::dvec3 colour(0.75, 0.5, 0.25);
    Scene scene(smoothVolume(g), constantTf(1.0, colour));
    scene.background = kBackground;
    scene.material.shade = false;
    const Camera camera = orbit(g, 30, 20);
    const Image image = check("opaque, unshaded", scene, camera, tinySettings(32));
    // Pixels away from the silhouette are the colour itself, to the renderer's precision of stored colours.
    int inside = 0;
    for (int y = 0; y < image.height; ++y)
        for (int x = 0; x < image.width; ++x) {
            if (!interiorChord(g, camera, x, y, image.width, image.height, 2.0)) continue;
            ++inside;
            for (int c = 0; c < 3; ++c)
                EXPECT_NEAR(image.at(x, y)[c], colour[c], GetParam().tolerance.analytic) << x << "," << y;
        }
    EXPECT_GT(inside, 20);
    scene.material.shade = true;
    check("opaque, shaded", scene, camera, tinySettings());
}

// --- Transfer functions with sharp features --------------------------------------------------------------------------

// A ramp volume (0..100 HU along x, int16) and a TF that is 0 except a spike one HU wide at 50 HU. Over this
// volume's 102 HU the 4096-entry table gives the spike ~40 entries, so every renderer that reads the table sees it.
TEST_P(StressTest, TransferFunctionSpikeOneHuWide) {
    const VolumeGeometry g = grid({11, 7, 7});
    auto volume = makeVolume<std::int16_t>(g, [](int i, int j, int k) { return 10 * i + (j + k) % 3; });
    TransferFunction tf;
    tf.opacityPoints = {{49.5, 0.0}, {50.0, 0.9}, {50.5, 0.0}};
    tf.colorPoints = {{0.0, {0.9, 0.9, 0.2}}, {100.0, {0.2, 0.9, 0.9}}};
    Scene scene(volume, tf);
    scene.background = kBackground;
    // Along the ramp the spike is 0.1 voxel thick: a step of 1/50 voxel puts 5 samples in it, so that the reference
    // has converged.
    RenderSettings settings = tinySettings();
    settings.stepVoxels = 0.02;
    const auto& method = GetParam().methodTolerances;
    const std::optional<Tolerance> tolerance =
        method.count("spike") ? std::optional<Tolerance>(method.at("spike")) : std::nullopt;
    check("spike 1 HU wide", scene, orbit(g, 30, 20), settings, tolerance);
    check("spike 1 HU wide, along x", scene, orbit(g, 90, 0), settings, tolerance);
}

// Opacity reaches exactly 1 at one value (and only there): opacity correction's alpha >= 1 branch, where
// log1p(-alpha) is -inf, must give 1 and never a NaN on either side of it.
TEST_P(StressTest, AlphaExactlyOneAtOneValue) {
    SKIP_IF_KNOWN_BUG("alpha 1");
    const VolumeGeometry g = grid({9, 9, 9});
    TransferFunction tf;
    tf.opacityPoints = {{30.0, 0.0}, {50.0, 1.0}, {70.0, 0.0}};
    tf.colorPoints = {{0.0, {0.2, 0.3, 0.9}}, {100.0, {0.9, 0.6, 0.3}}};
    Scene scene(smoothVolume(g), tf);
    scene.background = kBackground;
    check("alpha exactly 1 at 50", scene, orbit(g, 30, 20), tinySettings());
    scene.material.shade = false;
    check("alpha exactly 1 at 50, unshaded", scene, orbit(g, -60, 40, Projection::Perspective), tinySettings());
}

// --- Degenerate and odd grids ----------------------------------------------------------------------------------------

// A constant volume: the gradient is zero everywhere, so shading takes its no-normal branch (colour times ambient +
// diffuse), never a NaN normal.
TEST_P(StressTest, ConstantVolumeHasNoGradient) {
    SKIP_IF_KNOWN_BUG("constant");
    const VolumeGeometry g = grid({6, 7, 5}, {1.0, 0.8, 1.3});
    auto volume = makeVolume<std::uint8_t>(g, [](int, int, int) { return 100; });
    for (double alpha : {0.3, 1.0}) {
        Scene scene(volume, constantTf(alpha, glm::dvec3(0.3, 0.6, 0.9)));
        scene.background = kBackground;
        for (Projection projection : {Projection::Orthographic, Projection::Perspective})
            check("constant, alpha " + std::to_string(alpha).substr(0, 3) +
                      (projection == Projection::Perspective ? ", perspective" : ""),
                  scene, orbit(g, 30, 20, projection), tinySettings());
    }
}

TEST_P(StressTest, TinyAndOddGrids) {
    SKIP_IF_KNOWN_BUG("grids");
    const glm::ivec3 sizes[] = {{1, 1, 1}, {1, 6, 6}, {6, 1, 6}, {6, 6, 1}, {2, 2, 2}, {3, 5, 7}, {13, 11, 9}};
    for (const glm::ivec3& dims : sizes) {
        const VolumeGeometry g = grid(dims);
        // A one-voxel volume is constant: give it a value the TF shows.
        const Scene scene = smoothScene(g.voxelCount() == 1 ? makeVolume<float>(g, [](int, int, int) { return 80.0; })
                                                            : smoothVolume(g));
        const std::string name = std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" + std::to_string(dims.z);
        check(name, scene, orbit(g, 30, 20), tinySettings());
        check(name + ", perspective", scene, orbit(g, -50, -30, Projection::Perspective), tinySettings());
    }
}

// --- Spacing -----------------------------------------------------------------------------------------------------

TEST_P(StressTest, AnisotropyOneToFifty) {
    SKIP_IF_KNOWN_BUG("anisotropy");
    for (const glm::dvec3& spacing : {glm::dvec3(1.0, 1.0, 50.0), glm::dvec3(50.0, 1.0, 1.0)}) {
        const VolumeGeometry g = grid({9, 8, 7}, spacing);
        const Scene scene = smoothScene(smoothVolume(g));
        const std::string name = "spacing " + std::to_string(int(spacing.x)) + ":" + std::to_string(int(spacing.z));
        check(name, scene, orbit(g, 30, 20), tinySettings());
        check(name + ", perspective", scene, orbit(g, 60, -25, Projection::Perspective), tinySettings());
    }
}

// 1e-3 mm and 1e3 mm voxels: the TF states a unit distance scaled with the spacing (1e-3 mm, 1e3 mm: the 1 mm default
// of the unit grid, scaled) and the camera frames the volume, so the picture is the one of the unit grid; every
// renderer must stay within its tolerance of the reference, and the reference of itself on the unit grid.
TEST_P(StressTest, TinyAndHugeAbsoluteSpacing) {
    SKIP_IF_KNOWN_BUG("absolute spacing");
    const VolumeGeometry unit = grid({9, 8, 7}, {1.0, 1.2, 0.9});
    const Scene unitScene = smoothScene(smoothVolume(unit));
    for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
        const Image unitReference = reference(unitScene, orbit(unit, 30, 20, projection), tinySettings());
        for (double mm : {1e-3, 1e3}) {
            const VolumeGeometry g = grid(unit.dims, unit.spacing * mm);
            Scene scene = smoothScene(smoothVolume(g));
            TransferFunction tf = scene.transferFunction();
            tf.unitDistance = 1.0 * mm;
            scene.setTransferFunction(tf);
            const Camera camera = orbit(g, 30, 20, projection);
            const std::string name = std::string(mm < 1 ? "1e-3" : "1e3") + " mm" +
                                     (projection == Projection::Perspective ? ", perspective" : "");
            check(name, scene, camera, tinySettings());
            // The same picture in double precision: only rounding of the scaled geometry differs.
            EXPECT_LT(compareImages(reference(scene, camera, tinySettings()), unitReference).maxAbs, 1e-9) << name;
        }
    }
}

// --- Views -----------------------------------------------------------------------------------------------------------

// Exactly along each axis (both directions), at 45 degrees in every octant, and 1e-6 degree off each of them: rays
// parallel to box faces and to voxel planes, and a principal-axis choice (shear-warp) on a tie.
TEST_P(StressTest, ViewsAlongAxesAndDiagonalsAndAHairOff) {
    SKIP_IF_KNOWN_BUG("views");
    const VolumeGeometry g = grid({9, 8, 7});
    const Scene scene = smoothScene(smoothVolume(g));
    struct View {
        double azimuth, elevation;
    };
    std::vector<View> views = {{0, 0}, {90, 0}, {180, 0}, {270, 0}, {0, 90}, {0, -90}};
    for (double az : {45.0, 135.0, 225.0, 315.0})
        for (double el : {45.0, -45.0}) views.push_back({az, el});
    const RenderSettings settings = tinySettings(16);
    for (const View& v : views)
        for (double off : {0.0, 1e-6, -1e-6}) {
            char name[64];
            std::snprintf(name, sizeof name, "az %.0f%+.0e el %.0f%+.0e", v.azimuth, off, v.elevation, -off);
            check(name, scene, orbit(g, v.azimuth + off, v.elevation - off), settings);
        }
}

// A perspective eye inside the volume: rays start at the eye, not at the box.
TEST_P(StressTest, CameraInsideTheVolume) {
    SKIP_IF_KNOWN_BUG("inside");
    const VolumeGeometry g = grid({11, 10, 9});
    const Scene scene = smoothScene(smoothVolume(g));
    for (double az : {0.0, 37.0, 90.0}) {
        Camera camera = cameraFor(g, {Projection::Perspective, az, 15.0, 0.0, 0.02});
        ASSERT_TRUE(glm::all(glm::lessThan(glm::abs(camera.eye() - g.centerWorld()), glm::dvec3(g.dims) * 0.4)));
        check("eye inside, az " + std::to_string(int(az)), scene, camera, tinySettings());
    }
}

// --- Values --------------------------------------------------------------------------------------------------------

// float32 voxels up to 1e30 (their gradients' squares overflow float) and down in the denormals (below 1.2e-38,
// which a GPU may flush to zero): the same picture as values of 0..100, with the TF stretched alike.
void StressTest::checkScaledValues(const std::string& name, double scale) {
    const VolumeGeometry g = grid({9, 8, 7});
    const Camera camera = orbit(g, 30, 20);
    const Scene scene = smoothScene(smoothVolume(g, scale), scale);
    const Image image = check(name, scene, camera, tinySettings());
    // The reference sees the picture of 0..100 (float rounding of the scaled voxels; denormals keep fewer bits), and so
    // does the renderer: a renderer whose values underflow or overflow draws another picture, even where its own
    // tolerance against the reference is too coarse to tell.
    const Scene plainScene = smoothScene(smoothVolume(g));
    const Image plain = reference(plainScene, camera, tinySettings());
    EXPECT_LT(compareImages(reference(scene, camera, tinySettings()), plain).rmse, 1e-3) << name;
    const ImageDifference own = compareImages(image, render(plainScene, camera, tinySettings()));
    std::printf("[ %-9s ] %-44s %s\n", GetParam().name, (name + " vs 0..100").c_str(), describe(own).c_str());
    EXPECT_LT(own.rmse, 1e-3) << name << ": " << describe(own);
}

TEST_P(StressTest, HugeFloatValues) {
    SKIP_IF_KNOWN_BUG("values to 1e30");
    checkScaledValues("values to 1e30", 1e28);
}

TEST_P(StressTest, DenormalFloatValues) {
    SKIP_IF_KNOWN_BUG("denormal values");
    checkScaledValues("denormal values", 1e-42);
}

// --- Many thin samples ---------------------------------------------------------------------------------------------

// Opacity 1e-4 per voxel at a step of 1/100 voxel: ~1600 samples of alpha' ~ 1e-6 along each ray, each far below an
// 8-bit level. A float target keeps them: the image is Beer-Lambert's 1 - (1 - a)^(chord / unit). An 8-bit target
// (eightBitTarget) rounds each to nothing and must show the loss.
TEST_P(StressTest, ThinSamplesAccumulate) {
    SKIP_IF_KNOWN_BUG("thin samples");
    constexpr double kAlpha = 0.02;  // per voxel: ~0.3 over a 16-voxel chord, alpha' ~ 2e-4 per sample
    const glm::dvec3 colour(1.0, 1.0, 1.0);
    const VolumeGeometry g = grid({16, 16, 16});
    Scene scene(makeVolume<std::uint8_t>(g, [](int, int, int) { return 1; }), constantTf(kAlpha, colour));
    scene.material.shade = false;
    scene.background = glm::dvec3(0.0);
    RenderSettings settings = tinySettings(16);
    settings.stepVoxels = 0.01;
    const Camera camera = orbit(g, 0, 0);
    const Image image = render(scene, camera, settings);
    EXPECT_TRUE(allFiniteInUnitRange(image));
    int hits = 0;
    const BeerLambertError e = worstBeerLambertError(image, g, camera, kAlpha, hits);
    const double worst = e.error, worstExpected = e.expected, worstGot = e.got;
    ASSERT_GT(hits, 10);
    std::printf("[ %-9s ] %d thin samples a ray: largest error against Beer-Lambert %.3g (%.6f for %.6f)\n",
                GetParam().name, int(16 / settings.stepVoxels), worst, worstGot, worstExpected);
    if (GetParam().eightBitTarget) {
        // Each sample adds ~2e-4 < 1/510, half an 8-bit level: rounding to 8 bits loses most of the integral.
        EXPECT_GT(worst, 0.1) << "an 8-bit target should lose thin samples";
    } else {
        EXPECT_LT(worst, GetParam().tolerance.analytic);
    }
}

// Every quality level of the renderer (its knobs from quality_levels.h, settings and options) renders a constant box
// as Beer-Lambert's 1 - (1 - a)^(chord / unit), within the renderer's analytic tolerance, away from the silhouette.
TEST_P(StressTest, EveryQualityLevelRendersTheAnalyticBox) {
    if (GetParam().label) GTEST_SKIP() << "the levels are run from the renderer's own entry";
    constexpr double kAlpha = 0.02;
    const VolumeGeometry g = grid({16, 16, 16});
    Scene scene(makeVolume<std::uint8_t>(g, [](int, int, int) { return 1; }), constantTf(kAlpha, glm::dvec3(1.0)));
    scene.material.shade = false;
    scene.background = glm::dvec3(0.0);
    const Camera camera = orbit(g, 0, 0);
    for (QualityLevel level : kQualityLevels) {
        RenderConfig config;
        config.settings = tinySettings(16);
        applyQualityLevel(config, level);
        std::unique_ptr<Renderer> renderer = makeRenderer(GetParam().name, config.options);
        RenderStats stats;
        const Image image = renderer->render(scene, camera, config.settings, stats);
        ASSERT_TRUE(allFiniteInUnitRange(image));
        int hits = 0;
        const double worst = worstBeerLambertError(image, g, camera, kAlpha, hits).error;
        ASSERT_GT(hits, 10);
        std::printf("[ %-9s ] quality %-6s constant box: largest error against Beer-Lambert %.3g\n", GetParam().name,
                    std::string(qualityLevelName(level)).c_str(), worst);
        EXPECT_LT(worst, GetParam().tolerance.analytic) << "quality " << qualityLevelName(level);
    }
}

// --- Determinism ---------------------------------------------------------------------------------------------------

// The same inputs twice, from the same renderer and from a fresh one, give the same image bit for bit; and so does
// every thread count (renderers that take RenderSettings::threads split work that does not change the result).
TEST_P(StressTest, BitIdenticalTwiceAndForAnyThreadCount) {
    SKIP_IF_KNOWN_BUG("determinism");
    const VolumeGeometry g = grid({13, 11, 9});
    const Scene scene = smoothScene(smoothVolume(g));
    const Camera camera = orbit(g, 30, 20, Projection::Perspective);
    RenderSettings settings = tinySettings(40);  // several 16x16 tiles and intermediate-image bands
    settings.threads = 1;
    const Image first = render(scene, camera, settings);
    EXPECT_TRUE(identical(first, render(scene, camera, settings))) << "the same inputs twice";
    std::unique_ptr<Renderer> fresh = makeRenderer(GetParam().name, optionsFor(GetParam()));
    RenderStats stats;
    EXPECT_TRUE(identical(first, fresh->render(scene, camera, settings, stats))) << "a fresh renderer";
    for (int threads : {2, 3, 7, 0}) {
        settings.threads = threads;
        EXPECT_TRUE(identical(first, render(scene, camera, settings))) << threads << " threads";
    }
}

// A renderer that keeps what it uploaded (the GL ray-marcher keys its TF texture on the scene's address, its TF
// revision and the table's storage) must see a new scene as new even when it is built where the last one was, with
// its table allocated where the last one's was: revisions are unique in the process. Regression: the ray-marcher
// drew scenes with the previous scene's TF (ConstantVolumeHasNoGradient drew alpha 1 with alpha 0.3's table, and
// TinyAndOddGrids every grid after the first with the first one's), because every scene's first revision was 1.
// Gradients beyond float's range (the per-voxel magnitudes are kept as float) land in the top histogram bin.
// Regression: converting the inf bin position to int was undefined behaviour (fuzz_nifti, a large scl_slope).
TEST(StressScene, HistogramsOfGradientsBeyondFloat) {
    const VolumeGeometry g = grid({3, 2, 2});
    const Volume volume(g, VoxelStorage(std::vector<float>{0, 3e38f, 0, 3e38f, 0, 3e38f, 0, 3e38f, 0, 3e38f, 0, 3e38f}),
                        ValueMapping{1e10, 0.0});
    const VolumeStats& stats = volume.stats();
    EXPECT_GT(stats.maxGradientMagnitude, 1e47);
    std::uint64_t total = 0;
    for (std::uint64_t n : stats.jointHistogram) total += n;
    EXPECT_EQ(total, 12u);
}

TEST(StressScene, TransferFunctionRevisionsAreUniqueAcrossScenes) {
    auto volume = smoothVolume(grid({3, 3, 3}));
    Scene a(volume, smoothTf()), b(volume, smoothTf());
    EXPECT_NE(a.transferFunctionRevision(), b.transferFunctionRevision());
    const std::uint64_t before = a.transferFunctionRevision();
    a.setTransferFunction(smoothTf());
    EXPECT_NE(a.transferFunctionRevision(), before);
    EXPECT_NE(a.transferFunctionRevision(), b.transferFunctionRevision());
}

INSTANTIATE_TEST_SUITE_P(Cpu, StressTest, testing::ValuesIn(kCpuRenderers), rendererName);
INSTANTIATE_TEST_SUITE_P(Gl, StressTest, testing::ValuesIn(kGlRenderers), rendererName);

// --- Non-finite voxels at load -------------------------------------------------------------------------------------

// NaN and infinite voxels are refused by every reader with a message naming the file and saying how to load them
// (--replace-nonfinite); with the replacement the volume loads, holds no non-finite voxel, and renders finite.
TEST(StressLoad, NonFiniteVoxelsAreRefusedUnlessReplaced) {
    const std::filesystem::path dir = std::filesystem::path(testing::TempDir()) / "volscope_stress_nonfinite";
    std::filesystem::create_directories(dir);
    const VolumeGeometry g = grid({4, 3, 2});
    for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                      -std::numeric_limits<float>::infinity()}) {
        std::vector<float> voxels(std::size_t(g.voxelCount()), 40.0f);
        voxels[5] = bad;
        // The NRRD writer writes what a Volume holds; the MetaImage is written by hand.
        const Volume withBad(g, VoxelStorage(voxels));
        const std::filesystem::path nrrd = dir / "bad.nrrd", mha = dir / "bad.mha";
        writeNrrd(withBad, nrrd);
        {
            std::ofstream out(mha, std::ios::binary);
            out << "ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementType = MET_FLOAT\n"
                   "BinaryDataByteOrderMSB = False\nElementDataFile = LOCAL\n";
            out.write(reinterpret_cast<const char*>(voxels.data()), std::streamsize(voxels.size() * sizeof(float)));
        }
        for (const std::filesystem::path& file : {nrrd, mha}) {
            const std::string message = thrown<DamagedFile>([&] { readVolume(file); });
            EXPECT_NE(message.find(file.string()), std::string::npos) << message;
            EXPECT_NE(message.find("1 voxel is NaN or infinite"), std::string::npos) << message;
            EXPECT_NE(message.find("--replace-nonfinite"), std::string::npos) << message;
            EXPECT_EQ(message.find('\n'), std::string::npos) << message;
            auto replaced = std::make_shared<const Volume>(readVolume(file, {.replaceNonFinite = 0.0f}));
            EXPECT_EQ(countNonFinite(replaced->voxels()), 0u);
            EXPECT_EQ(std::get<std::vector<float>>(replaced->voxels())[5], 0.0f);
            const Scene scene = smoothScene(replaced);
            RenderStats stats;
            EXPECT_TRUE(allFiniteInUnitRange(makeRenderer("reference")->render(
                scene, orbit(g, 30, 20), tinySettings(8), stats)));
        }
    }
    std::filesystem::remove_all(dir);
}

// --- Fourier volume rendering: the line-integral (average) mode, the only one the method draws ---------------------

// The geometric and value cases of the suite for the Fourier renderer, against the reference's average mode under an
// opaque grey ramp (the picture is the ray's mean value): finite pixels in [0, 1] and within kFourierTolerance. Its
// error is the spectrum's resampling and the periodic replicas of the padded volume; fourier_test measures it on
// real volumes (CT head 0.0091 at 512^2 in the bench).
TEST(FourierStress, LineIntegralsStayFiniteAndNearTheReferenceAverage) {
    struct Case {
        std::string name;
        VolumeGeometry g;
        double scale = 1.0;
        bool constant = false;
    };
    const std::vector<Case> cases = {
        {"9x8x7", grid({9, 8, 7})},
        {"odd 5x7x11", grid({5, 7, 11})},
        {"1x1x1", grid({1, 1, 1})},
        {"1x9x9", grid({1, 9, 9})},
        {"2x2x2", grid({2, 2, 2})},
        {"anisotropy 1:50", grid({9, 9, 4}, {1.0, 1.0, 50.0})},
        {"spacing 1e-3 mm", grid({9, 8, 7}, glm::dvec3(1e-3))},
        {"spacing 1e3 mm", grid({9, 8, 7}, glm::dvec3(1e3))},
        {"constant", grid({9, 8, 7}), 1.0, true},
        {"values to 1e30", grid({9, 8, 7}), 1e28},
        {"denormal values", grid({9, 8, 7}), 1e-42},
    };
    const std::vector<std::pair<double, double>> views = {{0, 0}, {90, 0}, {0, 90}, {45, 35.26}, {135, -35.26},
                                                         {1e-6, 1e-6}, {45 + 1e-6, 0}, {30, 20}};
    const std::unique_ptr<Renderer> fourier = makeRenderer("fourier");
    const std::unique_ptr<Renderer> reference = makeRenderer("reference");
    RenderSettings settings = tinySettings();
    settings.mode = CompositeMode::Average;
    double worst = 0.0;
    for (const Case& c : cases) {
        ImageDifference caseWorst{};
        const auto volume = c.constant ? makeVolume<float>(c.g, [](int, int, int) { return 40.0; })
                                       : smoothVolume(c.g, c.scale);
        Scene scene(volume, greyRampTf(0.0, 100.0 * c.scale));
        scene.background = kBackground;
        for (const auto& [azimuth, elevation] : views) {
            const Camera camera = orbit(c.g, azimuth, elevation);
            RenderStats stats;
            const Image image = fourier->render(scene, camera, settings, stats);
            const std::string label = c.name + ", az " + std::to_string(azimuth) + " el " + std::to_string(elevation);
            EXPECT_TRUE(allFiniteInUnitRange(image)) << label << ": a pixel is NaN, infinite or outside [0, 1]";
            const ImageDifference d = compareImages(image, reference->render(scene, camera, settings, stats));
            worst = std::max(worst, d.rmse);
            if (d.rmse > caseWorst.rmse) caseWorst = d;
            caseWorst.maxAbs = std::max(caseWorst.maxAbs, d.maxAbs);
            EXPECT_LE(d.rmse, kFourierTolerance.rmse) << label << ": " << describe(d);
            EXPECT_LE(d.maxAbs, kFourierTolerance.maxAbs) << label << ": " << describe(d);
        }
        std::printf("[ fourier   ] %-44s worst view: %s\n", c.name.c_str(), describe(caseWorst).c_str());
    }
    std::printf("[ fourier   ] worst RMSE against the reference's average mode over %zu cases x %zu views: %.3g\n",
                cases.size(), views.size(), worst);
}

// --- Clipping planes ------------------------------------------------------------------------------------------------

// An oblique plane through the centre and an axis-aligned one through a corner, parallel and perspective: every
// renderer that clips is held to the reference's clipped image within its tolerance (shear-warp and splat cut per
// sample, the GL renderers per ray as the reference).
TEST_P(StressTest, ClipPlanesCutAsTheReferenceDoes) {
    const VolumeGeometry g = grid({9, 9, 9});
    Scene scene = smoothScene(smoothVolume(g));
    const glm::dvec3 centre(g.worldFromIndex() * glm::dvec4(4.0, 4.0, 4.0, 1.0));
    const glm::dvec3 corner(g.worldFromIndex() * glm::dvec4(6.0, 6.0, 6.0, 1.0));
    scene.clipPlanes = {{centre, {-1.0, 0.5, -0.3}}, {corner, {0.0, 0.0, -1.0}}};  // the first cuts the blob away
    const Image cut = check("two clip planes, az 30 el 20", scene, orbit(g, 30, 20), tinySettings());
    check("two clip planes, perspective", scene, orbit(g, -50, 35, Projection::Perspective), tinySettings());
    // The planes take something away: the image is far nearer the clipped reference than the unclipped one (a
    // renderer that ignored them would be within its tolerance of the unclipped one).
    const Scene whole = smoothScene(smoothVolume(g));
    const double toWhole = compareImages(cut, reference(whole, orbit(g, 30, 20), tinySettings())).rmse;
    const double toCut = compareImages(cut, reference(scene, orbit(g, 30, 20), tinySettings())).rmse;
    std::printf("[ %-9s ] clipped image: RMSE %.3g to the clipped reference, %.3g to the unclipped\n", GetParam().name,
                toCut, toWhole);
    EXPECT_LT(toCut, 0.5 * toWhole);
}

}  // namespace
}  // namespace volscope
