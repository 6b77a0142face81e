#include "render/gl/gl_context.h"

#include <dlfcn.h>
#include <link.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string_view>
#include <mutex>
#include <vector>

#include <glad/egl.h>
#include <glad/gl.h>

#include "core/error.h"

namespace volscope::gl {

namespace {

// OSMesa's API, declared here rather than through <GL/osmesa.h> (which includes the system <GL/gl.h>); values from
// Mesa's include/GL/osmesa.h.
using OSMesaContext = struct osmesa_context*;
using PfnOSMesaCreateContextAttribs = OSMesaContext (*)(const int* attribList, OSMesaContext shareList);
using PfnOSMesaDestroyContext = void (*)(OSMesaContext);
using PfnOSMesaMakeCurrent = unsigned char (*)(OSMesaContext, void* buffer, unsigned type, int width, int height);
using PfnOSMesaGetProcAddress = void* (*)(const char* name);
constexpr int kOsMesaFormat = 0x22, kOsMesaDepthBits = 0x30, kOsMesaStencilBits = 0x31, kOsMesaAccumBits = 0x32,
              kOsMesaProfile = 0x33, kOsMesaCoreProfile = 0x34, kOsMesaContextMajorVersion = 0x36,
              kOsMesaContextMinorVersion = 0x37;
constexpr int kOsMesaRgba = 0x1908;  // GL_RGBA

// The context whose function pointers glad holds on this thread (glad's table is thread-local: third_party/README.md).
thread_local std::uint64_t gLoadedContext = 0;  // a GlContext's serial_; 0: none

// A shared object opened once and kept for the life of the process: glad's EGL pointers are process-wide, Mesa does
// not support being unloaded and reloaded, and a second context then reuses the first one's library.
struct Library {
    void* handle = nullptr;
    explicit Library(const std::string& name) {
        static std::mutex mutex;
        static std::map<std::string, void*> opened;
        const std::lock_guard lock(mutex);
        auto it = opened.find(name);
        if (it == opened.end()) {
            void* h = dlopen(name.c_str(), RTLD_NOW | RTLD_LOCAL);
            if (!h) return;  // not cached: a later attempt may find it installed
            it = opened.emplace(name, h).first;
        }
        handle = it->second;
    }
    void* symbol(const char* name) const { return handle ? dlsym(handle, name) : nullptr; }
};

// Mesa's libEGL dlopens its DRI driver (swrast_dri.so, iris_dri.so, ...) and dlcloses it at eglTerminate. Unloading a
// GL driver in a running process is fragile (drivers keep threads and atexit handlers), and the allocations the
// unloaded driver still holds then look like leaks that LeakSanitizer cannot attribute. Once a context works, every
// loaded DRI driver is pinned (RTLD_NODELETE) so it stays until the process exits, as libEGL and libOSMesa do.
void pinLoadedGlDrivers() {
    std::vector<std::string> drivers;
    dl_iterate_phdr(
        [](dl_phdr_info* info, std::size_t, void* out) {
            const std::string_view name = info->dlpi_name ? info->dlpi_name : "";
            if (name.find("/dri/") != std::string_view::npos || name.ends_with("_dri.so"))
                static_cast<std::vector<std::string>*>(out)->emplace_back(name);
            return 0;
        },
        &drivers);
    for (const std::string& driver : drivers) dlopen(driver.c_str(), RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
}

std::string dlerrorString() {
    const char* e = dlerror();
    return e ? e : "unknown error";
}

void GLAD_API_PTR debugCallback(GLenum source, GLenum type, GLuint id, GLenum severity, GLsizei, const GLchar* message,
                                const void*) {
    if (severity == GL_DEBUG_SEVERITY_NOTIFICATION) return;
    std::fprintf(stderr, "volscope GL debug (source 0x%x, type 0x%x, id %u, severity 0x%x): %s\n", source, type, id,
                 severity, message);
}

// --- EGL --------------------------------------------------------------------------------------------------------

class EglContext final : public GlContext {
public:
    explicit EglContext(const GlContextOptions& options) : library_(options.eglLibrary) {
        if (!library_.handle) throw GlUnavailable("EGL: cannot open " + options.eglLibrary + ": " + dlerrorString());
        getProcAddress_ = reinterpret_cast<void* (*)(const char*)>(library_.symbol("eglGetProcAddress"));
        if (!getProcAddress_) throw GlUnavailable("EGL: " + options.eglLibrary + " has no eglGetProcAddress");
        // Client extensions first (no display yet): they carry eglGetPlatformDisplayEXT and eglQueryDevicesEXT.
        if (!gladLoadEGLUserPtr(EGL_NO_DISPLAY, &EglContext::load, this))
            throw GlUnavailable("EGL: cannot load the EGL entry points from " + options.eglLibrary);
        std::string reasons;
        const std::string platform = openDisplay(reasons);
        if (display_ == EGL_NO_DISPLAY) throw GlUnavailable("EGL: no display without a window system (" + reasons + ")");
        if (!eglBindAPI(EGL_OPENGL_API)) fail("eglBindAPI(EGL_OPENGL_API)");

        const EGLint configAttributes[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, 0, EGL_NONE};
        EGLConfig config = nullptr;
        EGLint configCount = 0;
        // A surfaceless context needs no config at all (EGL_KHR_no_config_context, core in 1.5); a config is used
        // when one exists because some drivers want one.
        if (!eglChooseConfig(display_, configAttributes, &config, 1, &configCount) || configCount < 1) config = nullptr;

        for (auto [major, minor] : {std::pair{options.majorVersion, options.minorVersion}, std::pair{3, 3}}) {
            const EGLint attributes[] = {EGL_CONTEXT_MAJOR_VERSION,
                                         major,
                                         EGL_CONTEXT_MINOR_VERSION,
                                         minor,
                                         EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                         EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                         EGL_CONTEXT_OPENGL_DEBUG,
                                         options.debug ? EGL_TRUE : EGL_FALSE,
                                         EGL_NONE};
            context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, attributes);
            if (context_ != EGL_NO_CONTEXT) break;
        }
        if (context_ == EGL_NO_CONTEXT) fail("eglCreateContext (4.5 and 3.3 core)");
        initialize(GlBackend::Egl, "EGL " + version_ + ", " + platform, options.debug);
    }

    ~EglContext() override {
        if (display_ != EGL_NO_DISPLAY) {
            if (context_ != EGL_NO_CONTEXT) {
                if (eglGetCurrentContext() == context_)
                    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
                eglDestroyContext(display_, context_);
            }
            releaseDisplay(display_);
        }
    }

protected:
    void makeCurrentPlatform() override {
        if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) fail("eglMakeCurrent");
    }
    void* procAddress(const char* name) const override { return getProcAddress_(name); }

private:
    static GLADapiproc load(void* self, const char* name) {
        auto* c = static_cast<EglContext*>(self);
        void* p = c->getProcAddress_(name);
        if (!p) p = c->library_.symbol(name);  // EGL 1.0-1.4 core functions need not come from eglGetProcAddress
        return reinterpret_cast<GLADapiproc>(p);
    }

    [[noreturn]] void fail(const std::string& what) const {
        char code[16];
        std::snprintf(code, sizeof code, "0x%04x", unsigned(eglGetError()));
        throw GlUnavailable("EGL: " + what + " failed (error " + code + ")");
    }

    // A platform display is one object per (platform, native display): two contexts share it, and eglTerminate
    // would destroy both. It is initialised once per user and terminated when the last one goes.
    static std::map<EGLDisplay, int>& displayUsers() {
        static std::map<EGLDisplay, int> users;
        return users;
    }
    static void releaseDisplay(EGLDisplay display) {
        auto it = displayUsers().find(display);
        if (it != displayUsers().end() && --it->second == 0) {
            displayUsers().erase(it);
            eglTerminate(display);
        }
    }

    bool initializeDisplay(EGLDisplay display) {
        EGLint major = 0, minor = 0;
        if (display == EGL_NO_DISPLAY || !eglInitialize(display, &major, &minor)) return false;
        ++displayUsers()[display];
        display_ = display;
        version_ = std::to_string(major) + "." + std::to_string(minor);
        // Display extensions and the 1.x functions of this display's version.
        gladLoadEGLUserPtr(display_, &EglContext::load, this);
        return true;
    }

    // Surfaceless first (Mesa), then the device platform (NVIDIA's headless EGL); returns the one that worked.
    std::string openDisplay(std::string& reasons) {
        if (!eglGetPlatformDisplayEXT && !eglGetPlatformDisplay) {
            reasons = "no eglGetPlatformDisplay";
            return {};
        }
        auto platformDisplay = [&](EGLenum platform, void* native) {
            if (eglGetPlatformDisplay) return eglGetPlatformDisplay(platform, native, nullptr);
            return eglGetPlatformDisplayEXT(platform, native, nullptr);
        };
        if (GLAD_EGL_MESA_platform_surfaceless) {
            if (initializeDisplay(platformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY)))
                return "surfaceless platform";
            reasons += "surfaceless platform failed; ";
        } else {
            reasons += "no EGL_MESA_platform_surfaceless; ";
        }
        if (GLAD_EGL_EXT_platform_device && eglQueryDevicesEXT) {
            EGLint count = 0;
            eglQueryDevicesEXT(0, nullptr, &count);
            std::vector<EGLDeviceEXT> devices(std::size_t(std::max(count, 0)));
            if (count > 0) eglQueryDevicesEXT(count, devices.data(), &count);
            for (EGLint i = 0; i < count; ++i)
                if (initializeDisplay(platformDisplay(EGL_PLATFORM_DEVICE_EXT, devices[std::size_t(i)])))
                    return "device platform, device " + std::to_string(i) + " of " + std::to_string(count);
            reasons += "device platform: " + std::to_string(count) + " devices, none initialised";
        } else {
            reasons += "no EGL_EXT_platform_device";
        }
        return {};
    }

    Library library_;
    void* (*getProcAddress_)(const char*) = nullptr;
    EGLDisplay display_ = EGL_NO_DISPLAY;
    EGLContext context_ = EGL_NO_CONTEXT;
    std::string version_;
};

// --- OSMesa -----------------------------------------------------------------------------------------------------

class OsMesaContext final : public GlContext {
public:
    explicit OsMesaContext(const GlContextOptions& options) : library_(options.osmesaLibrary) {
        if (!library_.handle)
            throw GlUnavailable("OSMesa: cannot open " + options.osmesaLibrary + ": " + dlerrorString());
        create_ = reinterpret_cast<PfnOSMesaCreateContextAttribs>(library_.symbol("OSMesaCreateContextAttribs"));
        destroy_ = reinterpret_cast<PfnOSMesaDestroyContext>(library_.symbol("OSMesaDestroyContext"));
        makeCurrent_ = reinterpret_cast<PfnOSMesaMakeCurrent>(library_.symbol("OSMesaMakeCurrent"));
        getProcAddress_ = reinterpret_cast<PfnOSMesaGetProcAddress>(library_.symbol("OSMesaGetProcAddress"));
        if (!create_ || !destroy_ || !makeCurrent_ || !getProcAddress_)
            throw GlUnavailable("OSMesa: " + options.osmesaLibrary + " lacks OSMesaCreateContextAttribs (Mesa >= 12)");
        for (auto [major, minor] : {std::pair{options.majorVersion, options.minorVersion}, std::pair{3, 3}}) {
            const int attributes[] = {kOsMesaFormat,
                                      kOsMesaRgba,
                                      kOsMesaDepthBits,
                                      0,
                                      kOsMesaStencilBits,
                                      0,
                                      kOsMesaAccumBits,
                                      0,
                                      kOsMesaProfile,
                                      kOsMesaCoreProfile,
                                      kOsMesaContextMajorVersion,
                                      major,
                                      kOsMesaContextMinorVersion,
                                      minor,
                                      0};
            context_ = create_(attributes, nullptr);
            if (context_) break;
        }
        if (!context_) throw GlUnavailable("OSMesa: OSMesaCreateContextAttribs refused 4.5 and 3.3 core profiles");
        initialize(GlBackend::OsMesa, "OSMesa", options.debug);
    }

    ~OsMesaContext() override {
        if (context_) destroy_(context_);
    }

protected:
    void makeCurrentPlatform() override {
        // OSMesa insists on a colour buffer; renderers draw into their own framebuffers, so 1x1 is enough.
        if (!makeCurrent_(context_, buffer_, GL_UNSIGNED_BYTE, 1, 1))
            throw GlUnavailable("OSMesa: OSMesaMakeCurrent failed");
    }
    void* procAddress(const char* name) const override { return getProcAddress_(name); }

private:
    Library library_;
    PfnOSMesaCreateContextAttribs create_ = nullptr;
    PfnOSMesaDestroyContext destroy_ = nullptr;
    PfnOSMesaMakeCurrent makeCurrent_ = nullptr;
    PfnOSMesaGetProcAddress getProcAddress_ = nullptr;
    OSMesaContext context_ = nullptr;
    unsigned char buffer_[4] = {};
};

}  // namespace

std::string GlContextOptions::defaultLibrary(const char* environmentVariable, const char* fallback) {
    const char* value = std::getenv(environmentVariable);
    return value && *value ? value : fallback;
}

std::string_view glBackendName(GlBackend backend) {
    switch (backend) {
        case GlBackend::Auto: return "auto";
        case GlBackend::Egl: return "egl";
        case GlBackend::OsMesa: return "osmesa";
        case GlBackend::Window: return "window";
    }
    return "unknown";
}

std::optional<GlBackend> parseGlBackend(std::string_view name) {
    for (GlBackend b : {GlBackend::Auto, GlBackend::Egl, GlBackend::OsMesa})
        if (glBackendName(b) == name) return b;
    return std::nullopt;
}

std::string GlContextInfo::describe() const {
    return std::string(glBackendName(backend)) + " (" + platform + "): " + renderer + ", OpenGL " + version +
           ", GLSL " + glslVersion + ", vendor " + vendor + ", max 3D texture " + std::to_string(max3DTextureSize) +
           (debugOutput ? ", debug output on" : "");
}

GlContext::GlContext() {
    static std::atomic<std::uint64_t> next{1};
    serial_ = next.fetch_add(1);
}

GlContext::~GlContext() {
    if (gLoadedContext == serial_) gLoadedContext = 0;
}

void GlContext::makeCurrent() {
    makeCurrentPlatform();
    if (gLoadedContext != serial_) loadFunctions();
}

void GlContext::loadFunctions() {
    const auto loader = [](void* self, const char* name) {
        return reinterpret_cast<GLADapiproc>(static_cast<GlContext*>(self)->procAddress(name));
    };
    if (!gladLoadGLUserPtr(loader, this)) {
        gLoadedContext = 0;
        throw GlUnavailable("cannot load the OpenGL entry points of the " +
                            std::string(glBackendName(info_.backend)) + " context");
    }
    gLoadedContext = serial_;
}

void GlContext::initialize(GlBackend backend, std::string platform, bool debug) {
    info_.backend = backend;
    info_.platform = std::move(platform);
    makeCurrentPlatform();
    loadFunctions();
    auto str = [](GLenum name) {
        const GLubyte* s = glGetString(name);
        return s ? std::string(reinterpret_cast<const char*>(s)) : std::string();
    };
    info_.vendor = str(GL_VENDOR);
    info_.renderer = str(GL_RENDERER);
    info_.version = str(GL_VERSION);
    info_.glslVersion = str(GL_SHADING_LANGUAGE_VERSION);
    glGetIntegerv(GL_MAJOR_VERSION, &info_.majorVersion);
    glGetIntegerv(GL_MINOR_VERSION, &info_.minorVersion);
    if (info_.majorVersion * 10 + info_.minorVersion < 33)
        throw GlUnavailable(std::string(glBackendName(backend)) + ": OpenGL " + info_.version +
                            " is older than the 3.3 core profile volscope needs");
    pinLoadedGlDrivers();
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &info_.max3DTextureSize);
    glGetIntegerv(GL_MAX_TEXTURE_SIZE, &info_.maxTextureSize);
    if (debug && glDebugMessageCallback) {
        glEnable(GL_DEBUG_OUTPUT);
        glEnable(GL_DEBUG_OUTPUT_SYNCHRONOUS);
        glDebugMessageCallback(debugCallback, nullptr);
        info_.debugOutput = true;
    }
    while (glGetError() != GL_NO_ERROR) {
    }
}

std::unique_ptr<GlContext> createEgl(const GlContextOptions& options) {
    return std::make_unique<EglContext>(options);
}

std::unique_ptr<GlContext> createOsMesa(const GlContextOptions& options) {
    return std::make_unique<OsMesaContext>(options);
}

std::unique_ptr<GlContext> createContext(GlBackend backend, const GlContextOptions& options) {
    switch (backend) {
        case GlBackend::Egl: return createEgl(options);
        case GlBackend::OsMesa: return createOsMesa(options);
        case GlBackend::Window: throw GlUnavailable("a window context is made by createWindow() (glfw_context.h)");
        case GlBackend::Auto: break;
    }
    std::string eglReason;
    try {
        return createEgl(options);
    } catch (const GlUnavailable& e) {
        eglReason = e.what();
    }
    try {
        return createOsMesa(options);
    } catch (const GlUnavailable& e) {
        throw GlUnavailable("no OpenGL context: " + eglReason + "; " + e.what() + " (the CPU renderers still work)");
    }
}

}  // namespace volscope::gl
