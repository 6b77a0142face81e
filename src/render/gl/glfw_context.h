// A GLFW window as a GlContext, for the interactive viewer: the same renderers draw into it as into the offscreen
// EGL and OSMesa contexts. GL entry points are loaded through glad with glfwGetProcAddress, like the others.
#pragma once

#include <memory>
#include <string>

#include "render/gl/gl_context.h"

struct GLFWwindow;

namespace volscope::gl {

struct WindowOptions {
    int width = 1280;
    int height = 800;
    std::string title = "volscope";
    bool visible = true;  // a hidden window still has a working context (tests, screenshots)
};

class GlfwContext final : public GlContext {
public:
    GlfwContext(const WindowOptions& window, const GlContextOptions& options);
    ~GlfwContext() override;

    GLFWwindow* window() const { return window_; }

protected:
    void makeCurrentPlatform() override;
    void* procAddress(const char* name) const override;

private:
    GLFWwindow* window_ = nullptr;
};

// Throws GlUnavailable with GLFW's own reason (e.g. no DISPLAY) when no window can be opened.
std::unique_ptr<GlfwContext> createWindow(const WindowOptions& window = {}, const GlContextOptions& options = {});

}  // namespace volscope::gl
