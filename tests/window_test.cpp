// The GLFW window context: the ray-marcher draws the same picture into a window's context as the reference
// computes, and a machine with no display gets a clear GlUnavailable. Runs under xvfb-run (see CMakeLists.txt).
#include <cstdlib>
#include <memory>

#include <gtest/gtest.h>

#include "core/camera.h"
#include "core/error.h"
#include "core/generators.h"
#include "core/scene.h"
#include "render/gl/glfw_context.h"
#include "render/gl/raymarch_renderer.h"
#include "render/reference/reference_renderer.h"

namespace volscope {
namespace {

TransferFunction shellTf() {
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {0.45, 0.0}, {0.5, 0.6}, {0.55, 0.0}, {1.0, 0.0}};
    tf.colorPoints = {{0.0, {0.2, 0.4, 0.9}}, {0.5, {0.95, 0.8, 0.35}}, {1.0, {0.9, 0.3, 0.2}}};
    return tf;
}

TEST(Window, RaymarcherInAWindowMatchesTheReference) {
    if (!std::getenv("DISPLAY")) GTEST_SKIP() << "no DISPLAY: run through ctest, which starts xvfb-run";
    gl::WindowOptions window;
    window.width = 64;
    window.height = 64;
    window.visible = false;
    auto context = gl::createWindow(window);
    EXPECT_EQ(context->info().backend, gl::GlBackend::Window);
    EXPECT_GE(context->info().majorVersion * 10 + context->info().minorVersion, 33);
    RaymarchRenderer raymarch(std::move(context));

    auto volume = std::make_shared<const Volume>(makeMarschnerLobb(33));
    Scene scene(volume, shellTf());
    Camera camera = frameVolume(volume->geometry());
    camera.azimuthDegrees = 25;
    camera.elevationDegrees = 15;
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.stepVoxels = 0.5;
    RenderStats stats;
    const Image gl = raymarch.render(scene, camera, settings, stats);
    ReferenceRenderer reference;
    const Image ref = reference.render(scene, camera, settings, stats);
    // The same bound as gl_test's Marschner-Lobb case: only float rounding separates them.
    const ImageDifference d = compareImages(gl, ref);
    EXPECT_LT(d.rmse, 5e-6);
    EXPECT_LT(d.maxAbs, 1e-4);
    EXPECT_GT(compareImages(ref, Image(64, 64, glm::dvec4(0, 0, 0, 0))).rmse, 0.01);  // something was drawn
}

TEST(Window, NoDisplayIsGlUnavailable) {
    // ctest runs this one without xvfb-run and with DISPLAY removed (see CMakeLists.txt).
    if (std::getenv("DISPLAY") || std::getenv("WAYLAND_DISPLAY")) GTEST_SKIP() << "a display is set";
    EXPECT_THROW(gl::createWindow(), GlUnavailable);
}

}  // namespace
}  // namespace volscope
