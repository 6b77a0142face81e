// OpenGL contexts behind one interface, as f3d's engine offers createEGL() / createOSMesa(): a renderer takes a
// GlContext and does not care where it came from.
//
// - EGL without a display server: the Mesa surfaceless platform first (EGL_MESA_platform_surfaceless, what Mesa's
//   llvmpipe offers a headless machine), then the EGL device platform (EGL_EXT_platform_device, what an NVIDIA
//   server offers). The context is made current with EGL_NO_SURFACE; renderers draw into their own framebuffers.
// - OSMesa: Mesa's off-screen software context (OSMesaCreateContextAttribs, core profile).
// - A GLFW window for the viewer (glfw_context.h, GlBackend::Window).
//
// libEGL and libOSMesa are opened at run time (dlopen), and every GL entry point is loaded through glad with
// eglGetProcAddress / OSMesaGetProcAddress. volscope links neither libGL nor libOpenGL, which avoids the trap where
// plain GL symbols resolve to glvnd's libGL and fail under OSMesa, and lets a machine without Mesa still run the
// CPU renderers: making a context then throws GlUnavailable instead of failing to start.
//
// glad's GL function pointers are process-wide: makeCurrent() reloads them when a different context was current.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>

namespace volscope::gl {

// Window is the GLFW context of glfw_context.h, made only by createWindow() (never by Auto).
enum class GlBackend { Auto, Egl, OsMesa, Window };

std::string_view glBackendName(GlBackend backend);                // "auto", "egl", "osmesa"
std::optional<GlBackend> parseGlBackend(std::string_view name);  // inverse of glBackendName
inline std::ostream& operator<<(std::ostream& out, GlBackend backend) { return out << glBackendName(backend); }

struct GlContextOptions {
    // Asked for first; when refused, 3.3 core is asked for (everything volscope's shaders need is in 3.3).
    int majorVersion = 4;
    int minorVersion = 5;
#ifdef NDEBUG
    bool debug = false;  // a debug context and KHR_debug output (messages go to stderr)
#else
    bool debug = true;
#endif
    // Shared objects opened at run time. The defaults can be overridden by the environment variables
    // VOLSCOPE_EGL_LIBRARY and VOLSCOPE_OSMESA_LIBRARY (naming a missing file exercises the "no GL" path from outside
    // the process, e.g. in the CLI's end-to-end test); tests set these fields directly.
    std::string eglLibrary = defaultLibrary("VOLSCOPE_EGL_LIBRARY", "libEGL.so.1");
    std::string osmesaLibrary = defaultLibrary("VOLSCOPE_OSMESA_LIBRARY", "libOSMesa.so.8");

    static std::string defaultLibrary(const char* environmentVariable, const char* fallback);
};

// What a context turned out to be, for --verbose.
struct GlContextInfo {
    GlBackend backend = GlBackend::Auto;  // the backend that made it (never Auto)
    std::string platform;                 // "EGL 1.5, surfaceless platform", "OSMesa 11.2", ...
    std::string vendor, renderer, version, glslVersion;  // GL_VENDOR, GL_RENDERER, GL_VERSION, GLSL version
    int majorVersion = 0, minorVersion = 0;
    int max3DTextureSize = 0, maxTextureSize = 0;
    bool debugOutput = false;  // KHR_debug messages are being reported
    std::string describe() const;  // one line: "egl (EGL 1.5, surfaceless platform): llvmpipe ..., 4.5 (Core Profile) ..."
};

class GlContext {
public:
    virtual ~GlContext();
    GlContext(const GlContext&) = delete;
    GlContext& operator=(const GlContext&) = delete;

    // Makes this context current on the calling thread and points glad's GL functions at it.
    void makeCurrent();
    const GlContextInfo& info() const { return info_; }

protected:
    GlContext();
    virtual void makeCurrentPlatform() = 0;              // eglMakeCurrent, OSMesaMakeCurrent, glfwMakeContextCurrent
    virtual void* procAddress(const char* name) const = 0;  // eglGetProcAddress, OSMesaGetProcAddress, ...
    // Loads GL through procAddress(), checks the version and fills info_; throws GlUnavailable when GL is too old.
    void initialize(GlBackend backend, std::string platform, bool debug);

private:
    void loadFunctions();
    GlContextInfo info_;
    // Unique in the process: which context a thread's glad table was loaded for, even after one is destroyed on
    // another thread and a new one is made at its address.
    std::uint64_t serial_;
};

// Each throws GlUnavailable (core/error.h) with a one-line reason when it cannot make a context.
std::unique_ptr<GlContext> createEgl(const GlContextOptions& options = {});
std::unique_ptr<GlContext> createOsMesa(const GlContextOptions& options = {});
// Auto tries EGL, then OSMesa; when both fail the message gives both reasons.
std::unique_ptr<GlContext> createContext(GlBackend backend, const GlContextOptions& options = {});

}  // namespace volscope::gl
