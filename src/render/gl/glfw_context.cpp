#include "render/gl/glfw_context.h"

#include <mutex>

#include <GLFW/glfw3.h>

#include "core/error.h"

namespace volscope::gl {

namespace {

// GLFW reports errors through a callback; the last one becomes the GlUnavailable message.
std::string gLastGlfwError;

void recordGlfwError(int code, const char* description) {
    gLastGlfwError = "GLFW error " + std::to_string(code) + ": " + (description ? description : "");
}

// glfwInit once per process; glfwTerminate would destroy every window, so it is left to process exit.
void initializeGlfw() {
    static std::once_flag once;
    static bool ok = false;
    static std::string failure;
    std::call_once(once, [] {
        glfwSetErrorCallback(recordGlfwError);
        ok = glfwInit() == GLFW_TRUE;
        if (!ok) failure = gLastGlfwError;
    });
    if (!ok) throw GlUnavailable("window: cannot initialise GLFW (" + failure + ")");
}

}  // namespace

GlfwContext::GlfwContext(const WindowOptions& w, const GlContextOptions& options) {
    initializeGlfw();
    for (auto [major, minor] : {std::pair{options.majorVersion, options.minorVersion}, std::pair{3, 3}}) {
        glfwDefaultWindowHints();
        glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, major);
        glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, minor);
        glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
        glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
        glfwWindowHint(GLFW_OPENGL_DEBUG_CONTEXT, options.debug ? GLFW_TRUE : GLFW_FALSE);
        glfwWindowHint(GLFW_VISIBLE, w.visible ? GLFW_TRUE : GLFW_FALSE);
        window_ = glfwCreateWindow(w.width, w.height, w.title.c_str(), nullptr, nullptr);
        if (window_) break;
    }
    if (!window_) throw GlUnavailable("window: cannot open a 4.5 or 3.3 core window (" + gLastGlfwError + ")");
    initialize(GlBackend::Window, "GLFW " + std::string(glfwGetVersionString()), options.debug);
}

GlfwContext::~GlfwContext() {
    if (window_) glfwDestroyWindow(window_);
}

void GlfwContext::makeCurrentPlatform() {
    glfwMakeContextCurrent(window_);
}

void* GlfwContext::procAddress(const char* name) const {
    return reinterpret_cast<void*>(glfwGetProcAddress(name));
}

std::unique_ptr<GlfwContext> createWindow(const WindowOptions& window, const GlContextOptions& options) {
    return std::make_unique<GlfwContext>(window, options);
}

}  // namespace volscope::gl
