// The OpenGL layer and the GLSL ray-marcher, through OSMesa and EGL (llvmpipe here): contexts and their failure,
// the exactness of the volume texture's value mapping, Beer-Lambert through a uniform box, the ray-marcher against
// the double-precision reference on Marschner-Lobb and the CT head, skipping on vs off, re-uploads, and the errors
// for volumes GL cannot hold. Each test runs once per backend (Egl/..., OsMesa/...); a backend this machine lacks
// skips with a message. Images are small (<= 128x128): llvmpipe on two cores is slow.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <numbers>
#include <ostream>
#include <optional>
#include <string>
#include <vector>

#include <glad/gl.h>
#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include "core/camera.h"
#include "core/error.h"
#include "core/image.h"
#include "core/light_volume.h"
#include "core/scene.h"
#include "core/volume.h"
#include "render/gl/gl_context.h"
#include "render/gl/gl_objects.h"
#include "render/gl/gl_textures.h"
#include "render/gl/filtering_probe.h"
#include "render/gl/program_cache.h"
#include "render/gl/raymarch_renderer.h"
#include "render/gl/render_target.h"
#include "render/gl/shader_library.h"
#include "render/gl/slicing_renderer.h"
#include "render/gl/volume_resources.h"
#include "test_scenes.h"
#ifdef VOLSCOPE_HAVE_REFERENCE
#include "render/reference/reference_renderer.h"
#endif
#ifdef VOLSCOPE_HAVE_IO
#include "io/preset_io.h"
#include "io/volume_reader.h"
#endif

namespace volscope {
namespace {

using gl::GlBackend;
using namespace test;

// --- Helpers (the shared volumes and TFs are in test_scenes.h) -----------------------------------------------------

std::string describe(const ImageDifference& d) {
    char s[128];
    std::snprintf(s, sizeof s, "RMSE %.3g, max %.3g, PSNR %.1f dB, SSIM %.5f", d.rmse, d.maxAbs, d.psnr, d.ssim);
    return s;
}

void expectFinite(const Image& image) {
    for (const glm::dvec4& p : image.pixels)
        for (int c = 0; c < 4; ++c) ASSERT_TRUE(std::isfinite(p[c])) << "a NaN or infinite pixel";
}

std::filesystem::path ctHeadPath() {
    for (std::filesystem::path p : {std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "data/Cranium.inv3",
                                    std::filesystem::path("/usr/share/doc/invesalius-examples/examples/Cranium.inv3")})
        if (std::filesystem::exists(p)) return p;
    return {};
}

// --- The fixture: one context per test, per backend --------------------------------------------------------------

class GlTest : public testing::TestWithParam<GlBackend> {
protected:
    void SetUp() override {
        try {
            renderer_ = makeRaymarchRenderer(GetParam());
        } catch (const GlUnavailable& e) {
            GTEST_SKIP() << "no " << gl::glBackendName(GetParam()) << " context on this machine: " << e.what();
        }
    }
    RaymarchRenderer& renderer() { return *renderer_; }
    Image render(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats* out = nullptr) {
        RenderStats stats;
        Image image = renderer_->render(scene, camera, settings, stats);
        if (out) *out = stats;
        return image;
    }
    std::unique_ptr<RaymarchRenderer> renderer_;
};

std::string backendName(const testing::TestParamInfo<GlBackend>& info) {
    return info.param == GlBackend::Egl ? "Egl" : "OsMesa";
}

// --- Contexts ----------------------------------------------------------------------------------------------------

TEST_P(GlTest, ContextReportsWhatItIs) {
    const gl::GlContextInfo& info = renderer().contextInfo();
    EXPECT_EQ(info.backend, GetParam());
    EXPECT_FALSE(info.renderer.empty());
    EXPECT_FALSE(info.version.empty());
    EXPECT_GE(info.majorVersion * 10 + info.minorVersion, 33);
    EXPECT_GE(info.max3DTextureSize, 256);
    const std::string line = renderer().contextDescription();
    EXPECT_EQ(line.find('\n'), std::string::npos);
    std::printf("[ context  ] %s\n", line.c_str());
}

// Two renderers (two contexts on one EGL display, or two OSMesa contexts) at once; the first one going away must not
// take the second one's context with it, and each must switch glad's function pointers to itself.
TEST_P(GlTest, TwoRenderersAtOnce) {
    auto volume = makeMarschnerLobbVolume(9);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 16;
    const Camera camera = frameVolume(volume->geometry());
    const Image first = render(scene, camera, settings);
    auto second = makeRaymarchRenderer(GetParam());
    RenderStats stats;
    const Image fromSecond = second->render(scene, camera, settings, stats);
    const Image again = render(scene, camera, settings);  // switches back to the first context
    EXPECT_EQ(compareImages(first, again).maxAbs, 0.0);
    EXPECT_LT(compareImages(first, fromSecond).maxAbs, 1e-6);
    renderer_.reset();
    const Image afterFirstIsGone = second->render(scene, camera, settings, stats);
    EXPECT_EQ(compareImages(fromSecond, afterFirstIsGone).maxAbs, 0.0);
}

TEST(GlContext, NoGlThrowsGlUnavailableWithBothReasons) {
    gl::GlContextOptions options;
    options.eglLibrary = "libEGL-volscope-missing.so.1";
    options.osmesaLibrary = "libOSMesa-volscope-missing.so.8";
    for (GlBackend backend : {GlBackend::Auto, GlBackend::Egl, GlBackend::OsMesa}) {
        try {
            makeRaymarchRenderer(backend, {}, options);
            ADD_FAILURE() << "made a context from missing libraries";
        } catch (const GlUnavailable& e) {
            const std::string message = e.what();
            EXPECT_EQ(message.find('\n'), std::string::npos) << message;
            EXPECT_EQ(e.code(), ExitCode::NoGl);
            if (backend != GlBackend::OsMesa) {
                EXPECT_NE(message.find("EGL"), std::string::npos) << message;
            }
            if (backend != GlBackend::Egl) {
                EXPECT_NE(message.find("OSMesa"), std::string::npos) << message;
            }
        }
    }
}

TEST(GlContext, EnvironmentCanNameMissingLibraries) {
    setenv("VOLSCOPE_EGL_LIBRARY", "libEGL-volscope-missing.so.1", 1);
    setenv("VOLSCOPE_OSMESA_LIBRARY", "libOSMesa-volscope-missing.so.8", 1);
    EXPECT_THROW(makeRaymarchRenderer(GlBackend::Auto), GlUnavailable);
    unsetenv("VOLSCOPE_EGL_LIBRARY");
    unsetenv("VOLSCOPE_OSMESA_LIBRARY");
    EXPECT_EQ(gl::GlContextOptions{}.eglLibrary, "libEGL.so.1");
}

TEST(GlContext, BackendNamesRoundTrip) {
    for (GlBackend b : {GlBackend::Auto, GlBackend::Egl, GlBackend::OsMesa})
        EXPECT_EQ(gl::parseGlBackend(gl::glBackendName(b)), b);
    EXPECT_FALSE(gl::parseGlBackend("vulkan"));
}

// A 3.3 core context (what volscope falls back to) must compile every variant: the shaders are written for GLSL 330.
TEST_P(GlTest, ShadersCompileAsGlsl330InEveryVariant) {
    const std::vector<std::vector<std::string>> variants = {
        {"VS_MODE 0", "VS_MAX_LIGHTS 1"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 3", "VS_SHADE", "VS_TF_USES_GRADIENT", "VS_EMPTY_SPACE_SKIP", "VS_EARLY_TERMINATION",
         "VS_JITTER", "VS_HARDWARE_FILTERING", "VS_GRADIENT_TEXTURE"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 1", "VS_SHADE", "VS_TF_USES_GRADIENT", "VS_GRADIENT_TEXTURE"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 1", "VS_TF_USES_GRADIENT", "VS_TF_USES_SECOND_DERIVATIVE", "VS_HARDWARE_FILTERING"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 1", "VS_SHADE"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 1", "VS_SHADE", "VS_SHADOWS", "VS_TF_USES_GRADIENT", "VS_EMPTY_SPACE_SKIP"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 1", "VS_SHADE", "VS_SHADOWS", "VS_HARDWARE_FILTERING", "VS_GRADIENT_TEXTURE"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 1", "VS_SHADE", "VS_SHADOWS", "VS_GRADIENT_TEXTURE", "VS_LIGHT_IN_GRADIENT"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 1", "VS_SHADE", "VS_SHADOWS", "VS_HARDWARE_FILTERING", "VS_GRADIENT_TEXTURE",
         "VS_LIGHT_IN_GRADIENT"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 1", "VS_SHADE", "VS_SHADOWS", "VS_GRADIENT_TEXTURE", "VS_LIGHT_IN_GRADIENT",
         "VS_TRANSLUCENCY"},
        {"VS_MODE 0", "VS_MAX_LIGHTS 1", "VS_SHADE", "VS_SHADOWS", "VS_TF_USES_GRADIENT", "VS_TRANSLUCENCY"},
        {"VS_MODE 1", "VS_MAX_LIGHTS 1"},
        {"VS_MODE 2", "VS_MAX_LIGHTS 1", "VS_JITTER"},
        {"VS_MODE 3", "VS_MAX_LIGHTS 1", "VS_HARDWARE_FILTERING"},
    };
    const gl::Shader vs = gl::compileShader(GL_VERTEX_SHADER, gl::composeShader("fullscreen.vert", {}, 330), "vs");
    for (const auto& defines : variants) {
        std::string name;
        for (const std::string& d : defines) name += d + " ";
        try {
            const gl::Shader fs =
                gl::compileShader(GL_FRAGMENT_SHADER, gl::composeShader("raymarch.frag", defines, 330), name);
            gl::linkProgram(vs, fs, name);
        } catch (const Error& e) {
            ADD_FAILURE() << e.what();
        }
    }
}

// --- The volume texture's value mapping ---------------------------------------------------------------------------

// Reads every voxel of the uploaded texture back through texelFetch, maps it to data units in double as
// VolumeTextureFormat defines it (the shaders compare values in its shader units instead, and get every uniform
// mapped the other way), and returns the largest difference from Volume::value.
double valueMappingError(const Volume& volume) {
    gl::StateGuard guard;
    const gl::VolumeTexture texture = gl::uploadVolume(volume, false);
    const glm::ivec3 n = volume.dims();
    const std::string fragment = R"(
        uniform sampler3D volumeTexture;
        uniform int slice;
        out vec4 color;
        void main() {
            color = vec4(texelFetch(volumeTexture, ivec3(ivec2(gl_FragCoord.xy), slice), 0).r, 0.0, 0.0, 1.0);
        })";
    const gl::Shader vs = gl::compileShader(GL_VERTEX_SHADER, gl::composeShader("fullscreen.vert", {}, 330), "vs");
    const gl::Shader fs = gl::compileShader(GL_FRAGMENT_SHADER, "#version 330 core\n" + fragment, "fs");
    const gl::Program program = gl::linkProgram(vs, fs, "value mapping");
    gl::Texture target = gl::makeTexture();
    glBindTexture(GL_TEXTURE_2D, target.id());
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, n.x, n.y, 0, GL_RGBA, GL_FLOAT, nullptr);
    gl::Framebuffer fb = gl::makeFramebuffer();
    glBindFramebuffer(GL_FRAMEBUFFER, fb.id());
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, target.id(), 0);
    glDrawBuffer(GL_COLOR_ATTACHMENT0);
    gl::VertexArray vao = gl::makeVertexArray();
    glBindVertexArray(vao.id());
    glUseProgram(program.id());
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_3D, texture.texture.id());
    glViewport(0, 0, n.x, n.y);
    double worst = 0.0;
    for (int k = 0; k < n.z; ++k) {
        glUniform1i(glGetUniformLocation(program.id(), "slice"), k);
        glDrawArrays(GL_TRIANGLES, 0, 3);
        glBindFramebuffer(GL_READ_FRAMEBUFFER, fb.id());
        const Image image = gl::readImage(n.x, n.y, GL_COLOR_ATTACHMENT0);
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i)
                worst = std::max(worst, std::abs(texture.format.dataScale * image.at(i, n.y - 1 - j).r +
                                                 texture.format.dataOffset - volume.value(i, j, k)));
    }
    gl::checkGlError("value-mapping readback");
    return worst;
}

TEST_P(GlTest, VolumeTextureKeepsEveryStoredValue) {
    // Every int16 but -32768 (R16_SNORM), -32768 too (then R32F), every uint16, every uint8, with a CT mapping.
    VolumeGeometry g16;
    g16.dims = {256, 256, 1};
    const ValueMapping ct{1.0, -1024.0};
    struct Case {
        std::shared_ptr<const Volume> volume;
        const char* format;
        double tolerance;
    };
    // Tolerances: 1 ulp of float at the largest |value| of each case (2^-9 below 32768, 2^-8 below 65536): the
    // SNORM/UNORM texel is the float nearest s / (2^b - 1).
    const Case cases[] = {
        {makeVolume<std::int16_t>(g16, [](int i, int j, int) { return std::max(-32767, i + 256 * j - 32768); }, ct),
         "R16_SNORM", 0x1p-9},
        {makeVolume<std::int16_t>(g16, [](int i, int j, int) { return i + 256 * j - 32768; }, ct), "R32F", 0x1p-9},
        {makeVolume<std::uint16_t>(g16, [](int i, int j, int) { return i + 256 * j; }, ct), "R16", 0x1p-8},
        {makeVolume<std::uint8_t>(VolumeGeometry{{256, 1, 1}}, [](int i, int, int) { return i; }, {2.0, 1.0}), "R8",
         1e-4},
    };
    for (const Case& c : cases) {
        const gl::VolumeTextureFormat f = gl::volumeTextureFormat(*c.volume);
        EXPECT_EQ(std::string(f.name).substr(0, std::string(c.format).size()), c.format);
        const double error = valueMappingError(*c.volume);
        std::printf("[ mapping  ] %-28s largest error %.3g data units\n", f.name, error);
        EXPECT_LE(error, c.tolerance) << f.name;
    }
    // The CT range itself (-1024..3071 HU as R16_SNORM): within 1 ulp of float at 4096 (2^-12 = 0.00024 HU), four
    // thousand times finer than the TF table's 1 HU entries.
    VolumeGeometry gct;
    gct.dims = {64, 64, 1};
    const auto ctVolume = makeVolume<std::int16_t>(gct, [](int i, int j, int) { return i + 64 * j - 1024; });
    const double ctError = valueMappingError(*ctVolume);
    std::printf("[ mapping  ] R16_SNORM, -1024..3071 HU      largest error %.3g HU\n", ctError);
    EXPECT_LE(ctError, 0x1p-12);
    // float32 far from 1 (denormals, which a GPU flushes to zero, and 1e30) goes up scaled by a power of two, exactly;
    // float32 of ordinary size goes up as it is.
    for (const double scale : {1e-42, 1e-20, 1.0, 1e30}) {
        const auto floats = makeVolume<float>(VolumeGeometry{{64, 4, 1}}, [scale](int i, int j, int) {
            return scale * (i - 20 + 0.25 * j);
        });
        const gl::VolumeTextureFormat f = gl::volumeTextureFormat(*floats);
        const bool scaled = scale < 1e-9 || scale > 1e9;
        EXPECT_EQ(std::string(f.name), scaled ? "R32F (scaled by a power of two)" : "R32F") << scale;
        int exponent = 0;
        EXPECT_EQ(std::frexp(f.normaliser, &exponent), 0.5) << "a power of two: " << f.normaliser;
        const double error = valueMappingError(*floats);
        std::printf("[ mapping  ] %-28s values of %g: largest error %.3g\n", f.name, scale, error);
        EXPECT_EQ(error, 0.0) << scale;
    }
}

// An axis past GL_MAX_3D_TEXTURE_SIZE is no longer refused: the volume goes into bricks (brick_pool.h, issue 26) and
// draws what the reference draws.
TEST_P(GlTest, VolumeLargerThanMax3DTextureRendersInBricks) {
    const int maxSize = renderer().contextInfo().max3DTextureSize;
    VolumeGeometry g;
    g.dims = {maxSize + 1, 4, 4};
    auto volume = makeVolume<std::uint8_t>(g, [](int i, int j, int k) { return (i + j + k) % 7; });
    TransferFunction tf = greyRampTf(0.0, 6.0);
    tf.opacityPoints = {{0.0, 0.02}, {6.0, 0.05}};
    Scene scene(volume, tf);
    RenderSettings settings;
    settings.width = settings.height = 8;
    RenderStats stats;
    // Along the long axis (azimuth 90: from the left), zoomed onto its 4x4 voxel cross-section: every ray crosses
    // every brick.
    Camera camera = orbitCamera(g, 90, 0);
    camera.zoom = double(maxSize) / 3.0;
    const Image image = render(scene, camera, settings, &stats);
    EXPECT_EQ(stats.extra["bricked"], 1.0);
    expectFinite(image);
    EXPECT_GT(compareImages(image, Image(8, 8)).rmse, 0.01) << "no ray met the volume";
#ifdef VOLSCOPE_HAVE_REFERENCE
    ReferenceRenderer reference;
    RenderStats referenceStats;
    const ImageDifference d = compareImages(image, reference.render(scene, camera, settings, referenceStats));
    EXPECT_LT(d.rmse, 5e-5) << describe(d);  // the stress suite's ray-marcher tolerance
    EXPECT_LT(d.maxAbs, 5e-4) << describe(d);
#endif
}

// --- Linear filtering: measured, and used only where it is exact -----------------------------------------------

TEST_P(GlTest, LinearFilteringIsMeasuredPerFormat) {
    struct Format {
        GLenum internalFormat;
        bool is3D;
        const char* name;
    };
    const Format formats[] = {{GL_R8, true, "R8 3D"},           {GL_R16, true, "R16 3D"},
                              {GL_R16_SNORM, true, "R16_SNORM 3D"}, {GL_R32F, true, "R32F 3D"},
                              {GL_RGB32F, true, "RGB32F 3D"},     {GL_RGBA32F, false, "RGBA32F 2D"}};
    gl::FilteringProbe probe;
    for (const Format& f : formats) {
        const double error = probe.error(f.internalFormat, f.is3D);
        std::printf("[ filter   ] %-13s largest linear-filtering error %.3g of a texel step%s\n", f.name, error,
                    probe.isExact(f.internalFormat, f.is3D) ? " (exact)" : "");
        // Any implementation with at least 8 fractional weight bits (what GPUs have) stays within 1/256.
        EXPECT_LE(error, 1.0 / 256.0 + 1e-6) << f.name;
    }
    // Auto then matches Exact to float rounding on this context, whichever it picked.
    auto volume = makeMarschnerLobbVolume(25);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 48;
    const Camera camera = frameVolume(volume->geometry());
    renderer().options().filtering = RaymarchOptions::Filtering::Exact;
    const Image exact = render(scene, camera, settings);
    renderer().options().filtering = RaymarchOptions::Filtering::Auto;
    RenderStats stats;
    const Image automatic = render(scene, camera, settings, &stats);
    const bool hardware = stats.extra["hardware_filtering"] > 0;
    EXPECT_EQ(hardware, probe.isExact(GL_R32F, true) && probe.isExact(GL_RGBA32F, false) && probe.isExact(GL_RGB32F, true));
    const ImageDifference d = compareImages(automatic, exact);
    std::printf("[ filter   ] auto (%s) vs exact: %s\n", hardware ? "hardware" : "exact", describe(d).c_str());
    EXPECT_LT(d.maxAbs, 1e-5);  // float rounding of a differently ordered interpolation
}

// --- Beer-Lambert through a uniform box ---------------------------------------------------------------------------

TEST_P(GlTest, UniformBoxMatchesBeerLambert) {
    constexpr double kAlpha = 0.25;
    const glm::dvec3 kColor(0.5, 0.25, 0.75), kBackground(0.2, 0.4, 0.1);
    VolumeGeometry g;
    g.dims = {7, 5, 9};
    g.spacing = {1.0, 0.7, 1.3};
    g.origin = {-4.0, 6.0, 1.5};
    g.direction = glm::dmat3(glm::rotate(glm::dmat4(1.0), glm::radians(40.0), glm::normalize(glm::dvec3(1, 2, 3))));
    auto volume = makeVolume<float>(g, [](int, int, int) { return 7.0; });
    Scene scene(volume, constantTf(kAlpha, kColor));
    scene.material.shade = false;
    scene.background = kBackground;
    const CameraCase cases[] = {{Projection::Orthographic, 0, 0, 0, 1.0},
                                {Projection::Orthographic, 37, -23, 11, 1.0},
                                {Projection::Perspective, -71, 33, 17, 1.0},
                                {Projection::Perspective, 20, 10, 0, 0.02}};  // eye inside the box
    double worst = 0.0;
    for (const CameraCase& cc : cases) {
        const Camera camera = cameraFor(g, cc);
        RenderSettings settings;
        settings.width = 40;
        settings.height = 32;
        const Image image = render(scene, camera, settings);
        expectFinite(image);
        const double tMin = tMinFor(camera);
        const OrientedBox box = volumeBox(g);
        int hits = 0;
        for (int y = 0; y < settings.height; ++y)
            for (int x = 0; x < settings.width; ++x) {
                const std::optional<Chord> chord =
                    chordThrough(box, camera.rayThroughPixel(x, y, settings.width, settings.height), tMin);
                const double a = chord ? 1.0 - std::pow(1.0 - kAlpha, chord->length() / scene.unitDistance()) : 0.0;
                const glm::dvec3 expected = a * kColor + (1.0 - a) * kBackground;
                const glm::dvec4 p = image.at(x, y);
                hits += chord ? 1 : 0;
                for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(p[c] - expected[c]));
                worst = std::max(worst, std::abs(p.a - a));
                // 2e-5: float's 6e-8 relative rounding over ~100 composited samples, the chord's float endpoints
                // (~1e-6 mm on a 10 mm box) and the float opacity correction (~1e-7 relative per sample).
                ASSERT_NEAR(p.a, a, 2e-5) << "pixel " << x << "," << y << " camera az " << cc.azimuth;
                ASSERT_NEAR(p.r, expected.r, 2e-5) << "pixel " << x << "," << y;
                ASSERT_NEAR(p.g, expected.g, 2e-5) << "pixel " << x << "," << y;
                ASSERT_NEAR(p.b, expected.b, 2e-5) << "pixel " << x << "," << y;
            }
        EXPECT_GT(hits, settings.width * settings.height / 8);
    }
    std::printf("[ box      ] largest error against Beer-Lambert: %.3g\n", worst);
}

// --- Against the reference ----------------------------------------------------------------------------------------

#ifdef VOLSCOPE_HAVE_REFERENCE
Image referenceImage(const Scene& scene, const Camera& camera, const RenderSettings& settings) {
    ReferenceRenderer reference;
    RenderStats stats;
    return reference.render(scene, camera, settings, stats);
}
#endif

// Compares with the reference and prints the figures; returns the difference.
ImageDifference compareWithReference(GlTest& test, const Scene& scene, const Camera& camera,
                                     const RenderSettings& settings, const char* label, const Image& gl) {
#ifdef VOLSCOPE_HAVE_REFERENCE
    (void)test;
    const Image ref = referenceImage(scene, camera, settings);
    const ImageDifference d = compareImages(gl, ref);
    std::printf("[ vs ref   ] %-34s %s\n", label, describe(d).c_str());
    return d;
#else
    (void)test, (void)scene, (void)camera, (void)settings, (void)label, (void)gl;
    return {};
#endif
}

#ifdef VOLSCOPE_HAVE_REFERENCE
TEST_P(GlTest, MarschnerLobbMatchesTheReference) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    Camera camera = orbitCamera(volume->geometry(), 30, 20);
    RenderSettings settings;
    settings.width = settings.height = 96;
    // Composite, shaded, with gradients from the gradient texture and from 6 extra trilinear samples; and the
    // three reductions.
    // Filtering Auto is the texture unit on llvmpipe (measured exact for R32F); Exact is texelFetch by hand.
    using Filtering = RaymarchOptions::Filtering;
    struct Case {
        CompositeMode mode;
        bool gradientTexture;
        Filtering filtering;
        const char* label;
    };
    const Case cases[] = {{CompositeMode::Composite, true, Filtering::Auto, "ML composite, gradient texture"},
                          {CompositeMode::Composite, true, Filtering::Exact, "ML composite, gradient tex., exact"},
                          {CompositeMode::Composite, false, Filtering::Exact, "ML composite, 6 samples, exact"},
                          {CompositeMode::Mip, true, Filtering::Auto, "ML MIP"},
                          {CompositeMode::MinIp, true, Filtering::Auto, "ML MinIP"},
                          {CompositeMode::Average, true, Filtering::Exact, "ML average, exact"}};
    for (const Case& c : cases) {
        settings.mode = c.mode;
        renderer().options().filtering = c.filtering;
        renderer().options().gradientTextureMaxBytes = c.gradientTexture ? std::size_t(1) << 30 : 0;
        scene.setTransferFunction(c.mode == CompositeMode::Composite ? mlCompositeTf() : greyRampTf(0.0, 1.0));
        RenderStats stats;
        const Image image = render(scene, camera, settings, &stats);
        expectFinite(image);
        if (c.mode == CompositeMode::Composite) {
            EXPECT_EQ(stats.extra["gradient_texture"], c.gradientTexture ? 1 : 0);
        }
        const ImageDifference d = compareWithReference(*this, scene, camera, settings, c.label, image);
        // 5e-6 RMSE / 1e-4 max: only float rounding is left (sample positions to ~1e-6 voxel, a few hundred
        // composited samples at 6e-8 each, the TF table's float entries); the interpolation from texelFetch is the
        // reference's, so no filtering error. Measured 5e-7..7e-7 RMSE, 2e-5 max (a shaded highlight).
        EXPECT_LT(d.rmse, 5e-6) << c.label;
        EXPECT_LT(d.maxAbs, 1e-4) << c.label;
    }
}

// A crop box, two lights (a headlight and a coloured world-space one) and a perspective view.
TEST_P(GlTest, CropBoxAndLightsMatchTheReference) {
    auto volume = makeMarschnerLobbVolume(33);
    Scene scene(volume, mlCompositeTf());
    scene.crop = CropBox{{3.2, -0.5, 5.0}, {27.5, 20.25, 40.0}};
    scene.lights.push_back(Light{{0.3, -0.8, 0.5}, {0.6, 0.5, 0.3}, false});
    scene.background = {0.05, 0.1, 0.2};
    Camera camera = orbitCamera(volume->geometry(), 65, -25, Projection::Perspective);
    RenderSettings settings;
    settings.width = 64;
    settings.height = 48;
    const Image image = render(scene, camera, settings);
    expectFinite(image);
    const ImageDifference d = compareWithReference(*this, scene, camera, settings, "ML crop, 2 lights, perspective", image);
    EXPECT_LT(d.rmse, 5e-6);  // as for Marschner-Lobb above
    EXPECT_LT(d.maxAbs, 1e-4);
}

// Boundary emphasis (the third TF axis): the GLSL's f'' texture and emphasis-table lookup against the reference's
// on-the-fly f'' and TfTable::lookup(value, g, f''); and the emphasis must change the picture.
TEST_P(GlTest, BoundaryEmphasisMatchesTheReference) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlBoundaryTf());
    Camera camera = orbitCamera(volume->geometry(), 30, 20);
    RenderSettings settings;
    settings.width = settings.height = 64;
    const Image off = render(scene, camera, settings);
    scene.setTransferFunction(mlBoundaryTf(1.0));
    RenderStats stats;
    const Image on = render(scene, camera, settings, &stats);
    expectFinite(on);
    EXPECT_EQ(stats.extra["second_derivative"], 1.0);
    EXPECT_GT(compareImages(on, off).rmse, 0.01) << "emphasis did not change the picture";
    const ImageDifference d = compareWithReference(*this, scene, camera, settings, "ML boundary emphasis", on);
    // As for Marschner-Lobb above, plus f'' stored as float (relative 6e-8) before the emphasis lookup.
    EXPECT_LT(d.rmse, 5e-6);
    EXPECT_LT(d.maxAbs, 1e-4);
}

// The gradient texture's formula at the volume's border: the outer half-voxel shell, where the reference's
// central difference shrinks, seen edge-on by an orthographic camera along an axis and by a tilted one.
TEST_P(GlTest, GradientTextureMatchesSampledGradientsAtTheBorder) {
    VolumeGeometry g;
    g.dims = {9, 7, 8};
    g.spacing = {1.0, 1.5, 0.8};
    auto volume = makeVolume<std::uint8_t>(g, [](int i, int j, int k) { return (i * 37 + j * 11 + k * 23) % 200; });
    TransferFunction tf = greyRampTf(0.0, 200.0);
    tf.opacityPoints = {{0.0, 0.05}, {200.0, 0.3}};
    Scene scene(volume, tf);
    RenderSettings settings;
    settings.width = settings.height = 48;
    for (double azimuth : {0.0, 33.0}) {
        renderer().options().filtering = azimuth == 0.0 ? RaymarchOptions::Filtering::Exact : RaymarchOptions::Filtering::Auto;
        Camera camera = orbitCamera(g, azimuth, azimuth / 2);
        renderer().options().gradientTextureMaxBytes = std::size_t(1) << 30;
        const Image fromTexture = render(scene, camera, settings);
        renderer().options().gradientTextureMaxBytes = 0;
        const Image fromSamples = render(scene, camera, settings);
        const ImageDifference d = compareImages(fromTexture, fromSamples);
        std::printf("[ gradient ] texture vs 6 samples, azimuth %2.0f: %s\n", azimuth, describe(d).c_str());
        // 1e-5: the two agree up to float rounding of differences of values up to 200 (a few 1e-5 relative in a
        // normal), in a shaded colour of order 1.
        EXPECT_LT(d.maxAbs, 1e-5);
    }
}
TEST_P(GlTest, PerspectiveFromInsideMatchesTheReference) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    Camera camera = frameVolume(volume->geometry(), Projection::Perspective);
    camera.azimuthDegrees = -40;
    camera.distance = 0.3;  // inside the [-1,1]^3 box
    RenderSettings settings;
    settings.width = settings.height = 64;
    const Image image = render(scene, camera, settings);
    expectFinite(image);
    const ImageDifference d = compareWithReference(*this, scene, camera, settings, "ML perspective, eye inside", image);
    EXPECT_LT(d.rmse, 5e-6);  // as above; measured 2e-7 RMSE
    EXPECT_LT(d.maxAbs, 1e-4);
}
#endif

// The CT head, when the data is here (scripts/fetch-data.sh or Debian's invesalius-examples).
class CtHead {
public:
    static std::shared_ptr<const Volume> get() {
#ifdef VOLSCOPE_HAVE_IO
        static std::shared_ptr<const Volume> volume = [] {
            const std::filesystem::path path = ctHeadPath();
            return path.empty() ? nullptr : std::make_shared<const Volume>(readVolume(path));
        }();
        return volume;
#else
        return nullptr;
#endif
    }
};

TEST_P(GlTest, CtHeadMatchesTheReferenceAndSkippingChangesNothing) {
    auto volume = CtHead::get();
    if (!volume) GTEST_SKIP() << "the CT head (data/Cranium.inv3) or the volume readers are not here";
    RenderSettings settings;
    settings.width = settings.height = 96;
    settings.stepVoxels = 0.5;  // the benchmark's step; keeps the reference at a few seconds
    Camera camera = frameVolume(volume->geometry());
    camera.azimuthDegrees = 30;
#ifdef VOLSCOPE_HAVE_IO
    for (const char* presetName : {"ct-bone", "ct-skin"}) {
        const Preset preset = readPresetFile(presetDirectory() / (std::string(presetName) + ".json"));
        const TransferFunction& tf = preset.transferFunction;
        Scene scene(volume, tf, preset.material);
        RaymarchOptions& options = renderer().options();
        options.emptySpaceSkipping = true;
        settings.earlyTermination = false;
        RenderStats skipping;
        const Image withSkip = render(scene, camera, settings, &skipping);
        options.emptySpaceSkipping = false;
        RenderStats plain;
        const Image without = render(scene, camera, settings, &plain);
        expectFinite(withSkip);
        expectFinite(without);
        // Skipped samples have alpha exactly 0 and the others sit on the same lattice: bit-identical in principle;
        // 1e-6 allows the compiler to schedule the two programs' float arithmetic differently.
        const ImageDifference skip = compareImages(withSkip, without);
        std::printf("[ skip     ] %-8s on vs off: %s; samples %llu vs %llu, skipped %llu\n", tf.name.c_str(),
                    describe(skip).c_str(), (unsigned long long)skipping.samplesTaken,
                    (unsigned long long)plain.samplesTaken, (unsigned long long)skipping.samplesSkipped);
        EXPECT_LT(skip.maxAbs, 1e-6) << tf.name;
        EXPECT_LT(skipping.samplesTaken, plain.samplesTaken) << "empty-space skipping skipped nothing";
        EXPECT_EQ(skipping.samplesTaken + skipping.samplesSkipped, plain.samplesTaken);
#ifdef VOLSCOPE_HAVE_REFERENCE
        const ImageDifference d = compareWithReference(*this, scene, camera, settings, tf.name.c_str(), withSkip);
        // 5e-5 RMSE / 5e-3 max: float rounding again, amplified at sharp bone edges, where values change by up to
        // ~1500 HU per voxel: a sample position off by 1e-5 voxel (float at index ~250) moves its value by ~0.02 HU,
        // and a float opacity crossing a TF ramp or a normal at a ridge can move one pixel by a few 1e-4.
        // Measured 7e-6 RMSE, 6.4e-4 max (ct-bone) and 1.3e-6 / 2.7e-5 (ct-skin).
        EXPECT_LT(d.rmse, 5e-5) << tf.name;
        EXPECT_LT(d.maxAbs, 5e-3) << tf.name;
#endif
        // Early termination: stops rays, counts them, and changes a pixel by at most what was left to add: (1 - A)
        // times the brightest a shaded sample can be (ambient + diffuse + specular, not clamped) or the background.
        settings.earlyTermination = true;
        options.emptySpaceSkipping = true;
        RenderStats early;
        const Image terminated = render(scene, camera, settings, &early);
        settings.earlyTermination = false;
        EXPECT_GT(early.extra["rays_terminated_early"], 0.0);
        EXPECT_GT(early.extra["samples_skipped_termination"], 0.0);
        const Material& mat = scene.material;
        EXPECT_LE(compareImages(terminated, withSkip).maxAbs,
                  (1.0 - settings.terminationAlpha) * (mat.ambient + mat.diffuse + mat.specular) + 1e-6);
    }
#endif
}

// --- Re-uploads and state -----------------------------------------------------------------------------------------

// Both GL renderers keep their textures in the shared layer (volume_resources.h), so both re-upload alike.
TEST_P(GlTest, CameraMovesUploadNothingAndTfChangesUploadOnlyTheTable) {
    std::unique_ptr<SlicingRenderer> slicer = makeSlicingRenderer(GetParam());
    for (Renderer* glRenderer : {static_cast<Renderer*>(&renderer()), static_cast<Renderer*>(slicer.get())}) {
        SCOPED_TRACE(std::string(glRenderer->name()));
        auto volume = makeMarschnerLobbVolume(17);
        Scene scene(volume, mlCompositeTf());
        RenderSettings settings;
        settings.width = settings.height = 16;
        Camera camera = frameVolume(volume->geometry());
        RenderStats first, moved, retf;
        glRenderer->render(scene, camera, settings, first);
        EXPECT_EQ(first.extra["uploaded_volume"], 1.0);
        EXPECT_EQ(first.extra["uploaded_tf"], 1.0);
        camera.azimuthDegrees = 50;
        glRenderer->render(scene, camera, settings, moved);
        EXPECT_EQ(moved.extra["uploaded_volume"], 0.0);
        EXPECT_EQ(moved.extra["uploaded_tf"], 0.0);
        scene.setTransferFunction(greyRampTf(0.2, 0.8));
        glRenderer->render(scene, camera, settings, retf);
        EXPECT_EQ(retf.extra["uploaded_volume"], 0.0);
        EXPECT_EQ(retf.extra["uploaded_tf"], 1.0);
    }
}

// Shadows through the light volume (core/light_volume.h) against the reference's shadow rays on the ball in front of a
// wall, for a light on the eye's side and one facing the eye; the light volume is computed once for a light and
// kept over camera moves, and computed again when the light or the TF changes.
TEST_P(GlTest, ShadowsMatchTheShadowedReferenceAndTheLightVolumeIsKeptOverCameraMoves) {
    ShadowCase c;
    Scene& scene = c.scene;
    Camera& camera = c.camera;
    const RenderSettings& settings = c.settings;
    for (const glm::dvec3& toLight : kShadowLights) {
        c.light(toLight);
        const Image truth = referenceImage(scene, camera, settings);
        RenderSettings unshadowed = settings;
        unshadowed.shadows = false;
        const double shadowEffect = compareImages(referenceImage(scene, camera, unshadowed), truth).rmse;
        double previous = 1.0;
        for (int nearShadow : {0, 1}) {
            renderer().options().nearShadowVoxels = nearShadow;
            RenderStats stats;
            const ImageDifference d = compareImages(render(scene, camera, settings, &stats), truth);
            std::printf("[ shadows  ] light %+.1f,%+.1f,%+.1f, short shadow ray %d voxel: %s; unshadowed differs by "
                        "RMSE %.3g\n",
                        toLight.x, toLight.y, toLight.z, nearShadow, differenceSummary(d).c_str(), shadowEffect);
            EXPECT_EQ(stats.extra["shadows"], 1.0);
            // Computed for the new light, and again for the short ray: without it the light volume is the gradient
            // texture's fourth channel, with it a texture of its own (light_in_gradient).
            EXPECT_EQ(stats.extra["light_volume_recomputed"], 1.0);
            EXPECT_EQ(stats.extra["light_in_gradient"], nearShadow == 0 ? 1.0 : 0.0);
            EXPECT_LT(d.rmse, previous);
            previous = d.rmse;
            // The light volume alone (bilinear per slice, 4 samples a voxel), then after a one-voxel shadow ray,
            // against shadow rays at 1/4 voxel. This phantom's surfaces step from 0 to 100 in one voxel under an
            // almost opaque TF: a surface's self-shadow is sharper than anything between voxel centres, the light
            // volume's worst case (on the CT head it is 0.007-0.011 alone, docs/BENCHMARKS.md "Shadows").
            EXPECT_LT(d.rmse, (nearShadow == 0 ? 0.2 : 0.1) * shadowEffect);
            if (nearShadow == 1) {
                EXPECT_LT(d.rmse, 0.03);
            }
        }
        renderer().options().nearShadowVoxels = RaymarchOptions{}.nearShadowVoxels;
    }
    RenderStats settled, moved, lightMoved, tfChanged;
    render(scene, camera, settings, &settled);  // the default's light volume, in the gradient texture
    EXPECT_EQ(settled.extra["light_volume_recomputed"], 1.0);
    camera.azimuthDegrees += 30;
    render(scene, camera, settings, &moved);
    EXPECT_EQ(moved.extra["light_volume_recomputed"], 0.0);
    scene.lights[0].direction = glm::normalize(glm::dvec3(1.0, -1.0, 1.0));
    render(scene, camera, settings, &lightMoved);
    EXPECT_EQ(lightMoved.extra["light_volume_recomputed"], 1.0);
    scene.setTransferFunction(constantTf(0.1, glm::dvec3(1.0)));
    render(scene, camera, settings, &tfChanged);
    EXPECT_EQ(tfChanged.extra["light_volume_recomputed"], 1.0);
}

// Translucency in the ray-marcher: the light volume's forward-scattered light (core/light_volume.h) against the
// reference's cone of shadow rays, on the ball and wall in an orange TF; swept once for a light and kept over camera
// moves, and swept again when translucency is turned on (the light volume then carries more).
TEST_P(GlTest, TranslucencyMatchesTheTranslucentReferenceAndIsKeptOverCameraMoves) {
    ShadowCase c;
    c.scene.setTransferFunction(ballAndWallTf(glm::dvec3(1.0, 0.7, 0.4)));
    for (const glm::dvec3& toLight : kShadowLights) {
        c.light(toLight);
        RenderSettings opaque = c.settings;
        RenderStats before, stats;
        render(c.scene, c.camera, opaque, &before);
        c.settings.lighting.translucency = 0.8;
        const Image truth = referenceImage(c.scene, c.camera, c.settings);
        const double effect = compareImages(referenceImage(c.scene, c.camera, opaque), truth).rmse;
        const ImageDifference d = compareImages(render(c.scene, c.camera, c.settings, &stats), truth);
        std::printf("[ translucency ] light %+.1f,%+.1f,%+.1f: %s; without translucency RMSE %.3g\n", toLight.x,
                    toLight.y, toLight.z, differenceSummary(d).c_str(), effect);
        EXPECT_EQ(stats.extra["light_volume_recomputed"], 1.0);
        // The light volume's own error (the ball's self-shadow between voxel centres, as in the test above) and the
        // cone's section taken in the slices' plane.
        EXPECT_LT(d.rmse, 0.25 * effect);
        Camera moved = c.camera;
        moved.azimuthDegrees += 30;
        RenderStats afterMove;
        render(c.scene, moved, c.settings, &afterMove);
        EXPECT_EQ(afterMove.extra["light_volume_recomputed"], 0.0);
        c.settings.lighting.translucency = 0.0;
    }
}

// The light volume read in the gradient texture's fetch (its fourth channel, the default with a gradient texture and
// no near shadow ray) draws the image of the light volume read from a texture of its own (without a gradient texture,
// gradients from the volume): the same light, the same gradients up to float rounding.
TEST_P(GlTest, LightInTheGradientTextureIsTheLightVolumesImage) {
    ShadowCase c;
    c.light(kShadowLights[0]);
    RenderStats inGradient, separate;
    const Image a = render(c.scene, c.camera, c.settings, &inGradient);
    EXPECT_EQ(inGradient.extra["light_in_gradient"], 1.0);
    renderer().options().gradientTextureMaxBytes = 0;
    const Image b = render(c.scene, c.camera, c.settings, &separate);
    renderer().options().gradientTextureMaxBytes = RaymarchOptions{}.gradientTextureMaxBytes;
    EXPECT_EQ(separate.extra["light_in_gradient"], 0.0);
    const ImageDifference d = compareImages(a, b);
    std::printf("[ shadows  ] light in the gradient texture against its own texture: %s\n",
                differenceSummary(d).c_str());
    EXPECT_LT(d.maxAbs, 1e-4);
}

// The light volume swept on the GPU (gl/light_sweep.h, shaders/light_sweep.comp) read back against computeLightVolume
// on the CPU, its definition: a light along an index axis and an oblique one, with and without translucency, in one
// texture (the light in the gradient texture's alpha, and in a texture of its own) and bricked (8-voxel bricks), then
// cropped and clipped. The two differ by float against double rounding, compounded over the 40 slices.
TEST_P(GlTest, GpuLightVolumeEqualsTheCpuSweep) {
    ShadowCase c;
    c.scene.setTransferFunction(ballAndWallTf(glm::dvec3(1.0, 0.7, 0.4)));
    c.settings.width = c.settings.height = 8;  // the frame only triggers the sweep
    struct Case {
        const char* name;
        int brickSize;
        std::size_t gradientTextureMaxBytes;
        bool cropAndClip;
    };
    const Case cases[] = {{"light in the gradient texture", 0, RaymarchOptions{}.gradientTextureMaxBytes, false},
                          {"a texture of its own", 0, 0, false},
                          {"bricked", 8, RaymarchOptions{}.gradientTextureMaxBytes, false},
                          {"cropped and clipped, bricked", 8, 0, true}};
    for (const Case& k : cases) {
        renderer().options().bricking.brickSize = k.brickSize;
        renderer().options().gradientTextureMaxBytes = k.gradientTextureMaxBytes;
        c.scene.crop.reset();
        c.scene.clipPlanes.clear();
        if (k.cropAndClip) {
            c.scene.crop = CropBox{glm::dvec3(2.5, -0.5, 4.5), glm::dvec3(36.5, 39.5, 30.5)};
            c.scene.clipPlanes = {ClipPlane{glm::dvec3(20.0, 20.0, 20.0), glm::normalize(glm::dvec3(1.0, 0.3, 0.2))}};
        }
        for (const glm::dvec3& toLight : {glm::dvec3(0.0, -1.0, 0.0), kShadowLights[1]}) {
            for (double translucency : {0.0, 0.8}) {
                SCOPED_TRACE(std::string(k.name) + ", translucency " + std::to_string(translucency) + ", light " +
                             std::to_string(toLight.x) + "," + std::to_string(toLight.y) + "," +
                             std::to_string(toLight.z));
                c.light(toLight);
                c.settings.lighting.translucency = translucency;
                RenderStats stats;
                render(c.scene, c.camera, c.settings, &stats);
                ASSERT_EQ(stats.extra["light_volume_gpu"], 1.0) << "this context has no compute shaders";
                EXPECT_EQ(stats.extra["bricked"], k.brickSize > 0 ? 1.0 : 0.0);
                EXPECT_EQ(stats.extra["light_in_gradient"], k.brickSize == 0 && k.gradientTextureMaxBytes > 0 ? 1.0 : 0.0);
                const LightVolume gpu = raymarch::testing::lightVolumeOf(renderer());
                const LightVolume cpu = computeLightVolume(c.scene, glm::normalize(toLight), translucency > 0.0);
                ASSERT_EQ(gpu.dims, cpu.dims);
                ASSERT_EQ(gpu.transmittance.size(), cpu.transmittance.size());
                ASSERT_EQ(gpu.indirect.size(), cpu.indirect.size());
                double maxDirect = 0.0, maxIndirect = 0.0, shadowed = 0.0;
                for (std::size_t i = 0; i < cpu.transmittance.size(); ++i) {
                    maxDirect = std::max(maxDirect, double(std::abs(gpu.transmittance[i] - cpu.transmittance[i])));
                    shadowed += cpu.transmittance[i] < 0.5 ? 1.0 : 0.0;
                }
                for (std::size_t i = 0; i < cpu.indirect.size(); ++i)
                    for (int ch = 0; ch < 3; ++ch)
                        maxIndirect = std::max(maxIndirect, double(std::abs(gpu.indirect[i][ch] - cpu.indirect[i][ch])));
                std::printf("[ light sweep ] %s, translucency %.1f: GPU against CPU max |dT| %.2g, |dI| %.2g (%.0f of "
                            "%zu voxels in shadow)\n",
                            k.name, translucency, maxDirect, maxIndirect, shadowed, cpu.transmittance.size());
                EXPECT_GT(shadowed, 1000.0);  // the ball and the wall shadow much of the box: a test that can fail
                // Float's 6e-8 relative rounding per operation, over some 40 slices x 4 substeps of products and the
                // bilinear reads between them (measured: at most 4e-6 here).
                EXPECT_LT(maxDirect, 2e-5);
                EXPECT_LT(maxIndirect, 2e-5);
            }
        }
    }
    renderer().options() = RaymarchOptions{};
}

// The light grid capped (RaymarchOptions::lightVolumeMaxVoxels, gl/light_sweep.h): 40^3 voxels under a cap of 20^3
// give a 20^3 grid, whose shadows stay near the full grid's against the reference's shadow rays.
TEST_P(GlTest, CappedLightVolumeIsCoarserAndStaysNearTheFullOnesShadows) {
    ShadowCase c;
    c.light(kShadowLights[0]);
    const Image truth = referenceImage(c.scene, c.camera, c.settings);
    RenderSettings unshadowed = c.settings;
    unshadowed.shadows = false;
    const double shadowEffect = compareImages(referenceImage(c.scene, c.camera, unshadowed), truth).rmse;
    RenderStats full, capped;
    const double fullError = compareImages(render(c.scene, c.camera, c.settings, &full), truth).rmse;
    renderer().options().lightVolumeMaxVoxels = 20 * 20 * 20;
    const double cappedError = compareImages(render(c.scene, c.camera, c.settings, &capped), truth).rmse;
    renderer().options() = RaymarchOptions{};
    std::printf("[ light sweep ] 40^3 light grid RMSE %.3g, capped to 20^3 %.3g; unshadowed %.3g\n", fullError,
                cappedError, shadowEffect);
    EXPECT_EQ(full.extra["light_volume_voxels"], 40.0 * 40 * 40);
    EXPECT_EQ(capped.extra["light_volume_voxels"], 20.0 * 20 * 20);
    EXPECT_EQ(capped.extra["light_in_gradient"], 0.0);  // the gradient texture is the volume's grid
    EXPECT_EQ(capped.extra["light_volume_recomputed"], 1.0);
    EXPECT_GT(cappedError, fullError);  // coarser light, a blurrier shadow
    EXPECT_LT(cappedError, 0.5 * shadowEffect);
}

// The shared GL layer (volume_resources.h), on the renderer's context: each resource is made again only when what it
// is made from changes, and what derives from the volume or the TF goes stale with it.
TEST_P(GlTest, VolumeResourcesRefreshOnlyWhatChanged) {
    auto volume = makeMarschnerLobbVolume(17);
    Scene scene(volume, mlCompositeTf());
    gl::VolumeResources r;
    EXPECT_TRUE(r.refreshVolume(scene));
    EXPECT_FALSE(r.refreshVolume(scene));
    EXPECT_TRUE(r.refreshTf(scene));
    EXPECT_FALSE(r.refreshTf(scene));
    EXPECT_TRUE(r.refreshOccupancy(*volume, scene.tfTable(), 4));
    EXPECT_FALSE(r.refreshOccupancy(*volume, scene.tfTable(), 4));
    EXPECT_EQ(r.bricks().count, glm::ivec3(5));  // ceil(17 / 4)
    EXPECT_GT(r.emptyBricks(), 0u);  // values below 0.3 are invisible: ML's low corners are empty
    EXPECT_LT(r.emptyBricks(), r.bricks().brickCount());
    EXPECT_TRUE(r.refreshOccupancyTexture());
    EXPECT_FALSE(r.refreshOccupancyTexture());
    EXPECT_TRUE(r.refreshPreintegration(scene.tfTable(), 0.5, 64));
    EXPECT_FALSE(r.refreshPreintegration(scene.tfTable(), 0.5, 64));
    EXPECT_TRUE(r.refreshPreintegration(scene.tfTable(), 0.25, 64));
    EXPECT_TRUE(r.refreshGradients(*volume));
    EXPECT_FALSE(r.refreshGradients(*volume));
    const std::uint64_t occupancyRevision = r.occupancyRevision();

    // A new TF revision: the TF textures, the occupancy (and its texture) and the pre-integration table again, the
    // volume and its gradients not.
    scene.setTransferFunction(greyRampTf(0.2, 0.8));
    EXPECT_FALSE(r.refreshVolume(scene));
    EXPECT_TRUE(r.refreshTf(scene));
    EXPECT_TRUE(r.refreshOccupancy(*volume, scene.tfTable(), 4));
    EXPECT_EQ(r.occupancyRevision(), occupancyRevision + 1);
    EXPECT_TRUE(r.refreshOccupancyTexture());
    EXPECT_TRUE(r.refreshPreintegration(scene.tfTable(), 0.25, 64));
    EXPECT_FALSE(r.refreshGradients(*volume));
    // Another brick size: the grid and its occupancy again.
    EXPECT_TRUE(r.refreshOccupancy(*volume, scene.tfTable(), 8));
    EXPECT_EQ(r.bricks().count, glm::ivec3(3));

    // Another volume: its texture, and the gradients and the brick grid of the old one are dropped.
    Scene other(makeMarschnerLobbVolume(17), mlCompositeTf());
    EXPECT_TRUE(r.refreshVolume(other));
    EXPECT_TRUE(r.refreshTf(other));  // another scene's table
    EXPECT_TRUE(r.refreshGradients(other.volume()));
    EXPECT_TRUE(r.refreshOccupancy(other.volume(), other.tfTable(), 8));
    gl::checkGlError("the resources' uploads");
}

// A render target is made again only for another size or other formats, and reads back what was drawn into it.
TEST_P(GlTest, RenderTargetIsRemadeOnlyWhenItsShapeChanges) {
    gl::StateGuard guard;
    gl::RenderTarget target;
    EXPECT_FALSE(target);
    EXPECT_TRUE(target.ensure(4, 3, {GL_RGBA32F, GL_RGBA32UI}, false, "test target"));
    EXPECT_FALSE(target.ensure(4, 3, {GL_RGBA32F, GL_RGBA32UI}, false, "test target"));
    EXPECT_TRUE(target.ensure(4, 3, {GL_RGBA32F}, true, "test target"));
    EXPECT_TRUE(target.ensure(5, 2, {GL_RGBA32F}, true, "test target"));
    EXPECT_EQ(target.width(), 5);
    EXPECT_EQ(target.height(), 2);
    target.clear(glm::vec4(0.25f, 0.5f, 0.75f, 1.0f));
    const Image image = target.readImage(0);
    ASSERT_EQ(image.pixels.size(), 10u);
    for (const glm::dvec4& p : image.pixels) EXPECT_EQ(p, glm::dvec4(0.25, 0.5, 0.75, 1.0));
    EXPECT_TRUE(target.ensure(2, 2, {GL_RGBA8}, false, "test target"));
    target.clear(glm::vec4(1.0f, 0.0f, 0.0f, 1.0f));
    const std::vector<std::uint8_t> bytes = target.readBytes(0);
    ASSERT_EQ(bytes.size(), 16u);
    for (std::size_t i = 0; i < bytes.size(); i += 4) {
        EXPECT_EQ(bytes[i], 255);
        EXPECT_EQ(bytes[i + 1], 0);
    }
    try {
        target.ensure(1 << 30, 1, {GL_RGBA32F}, false, "test target");
        ADD_FAILURE() << "made a render target wider than GL_MAX_RENDERBUFFER_SIZE";
    } catch (const gl::GlResourceError& e) {
        EXPECT_NE(std::string(e.what()).find("largest render target"), std::string::npos) << e.what();
    }
}

// One program per (shaders, defines), compiled once.
TEST_P(GlTest, ProgramCacheCompilesEachVariantOnce) {
    gl::ProgramCache programs(gl::glslVersionFor(renderer().contextInfo()));
    const GLuint a = programs.get("fullscreen.vert", "raymarch.frag", {"VS_MODE 1", "VS_MAX_LIGHTS 1"}).id();
    EXPECT_EQ(programs.get("fullscreen.vert", "raymarch.frag", {"VS_MODE 1", "VS_MAX_LIGHTS 1"}).id(), a);
    EXPECT_EQ(programs.size(), 1u);
    EXPECT_NE(programs.get("fullscreen.vert", "raymarch.frag", {"VS_MODE 2", "VS_MAX_LIGHTS 1"}).id(), a);
    EXPECT_EQ(programs.size(), 2u);
}

TEST_P(GlTest, PassRestoresGlState) {
    auto volume = makeMarschnerLobbVolume(9);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 8;
    glViewport(1, 2, 3, 4);
    glEnable(GL_BLEND);
    render(scene, frameVolume(volume->geometry()), settings);
    GLint viewport[4];
    glGetIntegerv(GL_VIEWPORT, viewport);
    EXPECT_EQ(viewport[0], 1);
    EXPECT_EQ(viewport[3], 4);
    EXPECT_TRUE(glIsEnabled(GL_BLEND));
    GLint framebuffer = -1, program = -1;
    glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &framebuffer);
    glGetIntegerv(GL_CURRENT_PROGRAM, &program);
    EXPECT_EQ(framebuffer, 0);
    EXPECT_EQ(program, 0);
    glDisable(GL_BLEND);
}

TEST_P(GlTest, JitterIsSeededAndKeepsTheIntegral) {
    auto volume = makeMarschnerLobbVolume(25);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 48;
    settings.stepVoxels = 0.5;
    const Camera camera = frameVolume(volume->geometry());
    const Image centred = render(scene, camera, settings);
    renderer().options().jitter = true;
    settings.seed = 7;
    const Image a = render(scene, camera, settings), b = render(scene, camera, settings);
    settings.seed = 8;
    const Image c = render(scene, camera, settings);
    EXPECT_EQ(compareImages(a, b).maxAbs, 0.0) << "the same seed must give the same image";
    EXPECT_GT(compareImages(a, c).maxAbs, 0.0) << "another seed should move the samples";
    // Jitter moves each sample within its interval: the image stays close to the centred lattice's (a half-voxel
    // step on a smooth signal: a few per cent at most).
    const ImageDifference d = compareImages(a, centred);
    std::printf("[ jitter   ] jittered vs centred lattice: %s\n", describe(d).c_str());
    EXPECT_LT(d.rmse, 0.02);
    EXPECT_GT(d.rmse, 0.0);
}

TEST_P(GlTest, NoNanForDegenerateScenes) {
    // A constant volume (zero gradient everywhere: the no-normal branch), shaded, opaque TF, from inside and outside,
    // with jitter on; and a TF that is transparent everywhere (exactly the background).
    VolumeGeometry g;
    g.dims = {6, 6, 6};
    auto volume = makeVolume<std::uint8_t>(g, [](int, int, int) { return 100; });
    Scene scene(volume, constantTf(1.0, glm::dvec3(0.3, 0.6, 0.9)));
    scene.background = {0.1, 0.2, 0.3};
    RenderSettings settings;
    settings.width = settings.height = 24;
    renderer().options().jitter = true;
    for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
        Camera camera = frameVolume(g, projection);
        if (projection == Projection::Perspective) camera.distance = 0.5;
        const Image image = render(scene, camera, settings);
        expectFinite(image);
        EXPECT_TRUE(allFiniteInUnitRange(image));
    }
    scene.setTransferFunction(constantTf(0.0, glm::dvec3(1.0)));
    const Image clear = render(scene, frameVolume(g), settings);
    for (const glm::dvec4& p : clear.pixels) {
        for (int c = 0; c < 3; ++c) EXPECT_EQ(p[c], double(static_cast<float>(scene.background[c])));  // float uniform
        EXPECT_EQ(p.a, 0.0);
    }
}

INSTANTIATE_TEST_SUITE_P(Egl, GlTest, testing::Values(GlBackend::Egl), backendName);
INSTANTIATE_TEST_SUITE_P(OsMesa, GlTest, testing::Values(GlBackend::OsMesa), backendName);

}  // namespace
}  // namespace volscope
