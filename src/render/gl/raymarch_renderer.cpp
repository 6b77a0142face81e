#include "render/gl/raymarch_renderer.h"

#include <chrono>
#include <cstdint>
#include <limits>
#include <map>
#include <vector>

#include <glad/gl.h>
#include <glm/gtc/type_ptr.hpp>

#include "core/error.h"
#include "core/preintegration.h"
#include "render/gl/brick_grid.h"
#include "render/gl/filtering_probe.h"
#include "render/gl/gl_objects.h"
#include "render/gl/gl_textures.h"
#include "render/gl/shader_library.h"
#include "render/gl/volume_uniforms.h"

namespace volscope {

namespace {

using Clock = std::chrono::steady_clock;
double millisecondsSince(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// Texture units the ray-marcher binds.
enum TextureUnit : GLint {
    kVolumeUnit = 0,
    kTfUnit = 1,
    kTfMaxAlphaUnit = 2,
    kOccupancyUnit = 3,
    kGradientUnit = 4,
    kPreintegrationUnit = 5,
    kTfEmphasisUnit = 6,       // the third axis: the emphasis table
    kSecondDerivativeUnit = 7  // and the per-voxel f''
};

// Per-fragment stats (the uvec4 at location 1 of raymarch.frag).
constexpr std::uint32_t kFlagTerminated = 1;

}  // namespace

struct RaymarchRenderer::Impl {
    std::unique_ptr<gl::GlContext> context;
    gl::VertexArray emptyVertexArray;
    std::map<std::string, gl::Program> programs;  // by their define list
    gl::Shader vertexShader;

    // The volume and what derives from it, kept while the same volume is drawn.
    std::weak_ptr<const Volume> volume;
    const Volume* volumeKey = nullptr;
    gl::VolumeTexture volumeTexture;
    gl::BrickGrid bricks;
    bool haveBricks = false;
    gl::Texture gradientTexture;  // empty until a frame needs gradients and the volume is small enough
    gl::Texture secondDerivativeTexture;  // empty until a frame's TF has boundary emphasis

    // The TF table: (scene, revision, table storage) identifies it.
    const Scene* tfScene = nullptr;
    std::uint64_t tfRevision = 0;
    const void* tfStorage = nullptr;
    gl::Texture tfTexture, tfMaxAlphaTexture, occupancyTexture;
    gl::Texture tfEmphasisTexture;  // empty unless the table has the third axis
    std::size_t emptyBricks = 0;
    bool occupancyCurrent = false;

    // The pre-integration table, for (the TF above, the step, the size).
    bool preintegrationCurrent = false;
    double preintegrationLength = 0.0;
    int preintegrationSize = 0;
    PreintegrationTable preintegrationTable;
    gl::Texture preintegrationTexture;

    gl::FilteringProbe filteringProbe;
    gl::Framebuffer framebuffer;
    gl::Texture colorTarget, statsTarget;
    int targetWidth = 0, targetHeight = 0;

    int glslVersion() const { return context->info().majorVersion * 100 + context->info().minorVersion * 10 >= 450 ? 450 : 330; }

    const gl::Program& program(const std::vector<std::string>& defines) {
        std::string key;
        for (const std::string& d : defines) key += d + ";";
        auto it = programs.find(key);
        if (it != programs.end()) return it->second;
        if (!vertexShader)
            vertexShader = gl::compileShader(GL_VERTEX_SHADER, gl::composeShader("fullscreen.vert", {}, glslVersion()),
                                             "fullscreen.vert");
        const gl::Shader fragment = gl::compileShader(
            GL_FRAGMENT_SHADER, gl::composeShader("raymarch.frag", defines, glslVersion()), "raymarch.frag [" + key + "]");
        return programs.emplace(key, gl::linkProgram(vertexShader, fragment, "raymarch [" + key + "]")).first->second;
    }

    void ensureTargets(int width, int height) {
        if (framebuffer && width == targetWidth && height == targetHeight) return;
        GLint maxSize = 0;
        glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &maxSize);
        if (width > maxSize || height > maxSize)
            throw gl::GlResourceError("image of " + std::to_string(width) + "x" + std::to_string(height) +
                                      " pixels exceeds this OpenGL's largest render target (" + std::to_string(maxSize) + ")");
        framebuffer = gl::makeFramebuffer();
        colorTarget = gl::makeTexture();
        statsTarget = gl::makeTexture();
        glBindTexture(GL_TEXTURE_2D, colorTarget.id());
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, width, height, 0, GL_RGBA, GL_FLOAT, nullptr);
        glBindTexture(GL_TEXTURE_2D, statsTarget.id());
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32UI, width, height, 0, GL_RGBA_INTEGER, GL_UNSIGNED_INT, nullptr);
        gl::checkGlError("allocating the " + std::to_string(width) + "x" + std::to_string(height) + " render target");
        glBindFramebuffer(GL_FRAMEBUFFER, framebuffer.id());
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, colorTarget.id(), 0);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_TEXTURE_2D, statsTarget.id(), 0);
        const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
        if (status != GL_FRAMEBUFFER_COMPLETE)
            throw gl::GlResourceError("the RGBA32F + RGBA32UI render target is incomplete (status " +
                                      gl::glErrorName(status) + ")");
        targetWidth = width;
        targetHeight = height;
    }
};

RaymarchRenderer::RaymarchRenderer(std::unique_ptr<gl::GlContext> context, RaymarchOptions options)
    : impl_(std::make_unique<Impl>()), options_(options) {
    VS_CHECK(context != nullptr);
    impl_->context = std::move(context);
    impl_->context->makeCurrent();
    impl_->emptyVertexArray = gl::makeVertexArray();
}

RaymarchRenderer::~RaymarchRenderer() {
    if (!impl_) return;
    // The GL objects go first, with their context current; the context last.
    impl_->context->makeCurrent();
    auto context = std::move(impl_->context);
    impl_.reset();
}

const gl::GlContextInfo& RaymarchRenderer::contextInfo() const { return impl_->context->info(); }

Image RaymarchRenderer::render(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                               RenderStats& stats) {
    VS_CHECK_GT(settings.width, 0);
    VS_CHECK_GT(settings.height, 0);
    VS_CHECK_GT(options_.brickSize, 0);
    Impl& m = *impl_;
    m.context->makeCurrent();
    gl::StateGuard guard;
    const Volume& volume = scene.volume();
    const TfTable& table = scene.tfTable();

    // --- Uploads: only what changed.
    const auto uploadStart = Clock::now();
    bool uploadedVolume = false, uploadedTf = false;
    if (m.volumeKey != &volume || m.volume.expired() || m.volume.lock() != scene.sharedVolume()) {
        m.volumeTexture = {};
        m.volumeKey = nullptr;  // a failed upload must not leave the old key pointing at an empty texture
        m.volume.reset();
        m.volumeTexture = gl::uploadVolume(volume, false);
        m.volume = scene.sharedVolume();
        m.volumeKey = &volume;
        m.haveBricks = false;
        m.occupancyCurrent = false;
        m.gradientTexture.reset();
        m.secondDerivativeTexture.reset();
        uploadedVolume = true;
    }
    if (m.tfScene != &scene || m.tfRevision != scene.transferFunctionRevision() || m.tfStorage != table.rgba.data() ||
        !m.tfTexture) {
        m.tfTexture = gl::uploadTfTable(table, false);
        m.tfMaxAlphaTexture = gl::uploadTfMaxAlpha(table);
        m.tfEmphasisTexture = table.usesSecondDerivative() ? gl::uploadEmphasisTable(table) : gl::Texture{};
        m.tfScene = &scene;
        m.tfRevision = scene.transferFunctionRevision();
        m.tfStorage = table.rgba.data();
        m.occupancyCurrent = false;
        m.preintegrationCurrent = false;
        uploadedTf = true;
    }
    const bool composite = settings.mode == CompositeMode::Composite;
    const bool skipEmpty = composite && options_.emptySpaceSkipping;
    if (skipEmpty) {
        if (!m.haveBricks || m.bricks.brickSize != options_.brickSize) {
            m.bricks = gl::computeBrickGrid(volume, options_.brickSize);
            m.haveBricks = true;
            m.occupancyCurrent = false;
        }
        if (!m.occupancyCurrent) {
            const std::vector<std::uint8_t> occupancy = gl::brickOccupancy(m.bricks, table);
            m.emptyBricks = std::size_t(std::count(occupancy.begin(), occupancy.end(), std::uint8_t{0}));
            gl::uploadOccupancy(m.occupancyTexture, occupancy, m.bricks.count);
            m.occupancyCurrent = true;
        }
    }
    const bool preintegrated = composite && options_.preintegration && table.gradientCount == 1;
    double preintegrationMs = 0.0;
    if (preintegrated && (!m.preintegrationCurrent || m.preintegrationLength != settings.stepMillimetres(scene) ||
                          m.preintegrationSize != options_.preintegrationSize)) {
        const auto start = Clock::now();
        m.preintegrationTable = preintegrate(table, settings.stepMillimetres(scene), options_.preintegrationSize);
        m.preintegrationTexture = gl::uploadPreintegrationTable(m.preintegrationTable, false);
        m.preintegrationLength = settings.stepMillimetres(scene);
        m.preintegrationSize = options_.preintegrationSize;
        m.preintegrationCurrent = true;
        preintegrationMs = millisecondsSince(start);
    }
    const bool needGradients = composite && (scene.material.shade || table.gradientCount > 1);
    const bool useGradientTexture =
        needGradients && gl::gridGradientBytes(volume) <= options_.gradientTextureMaxBytes;
    bool uploadedGradients = false;
    if (useGradientTexture && !m.gradientTexture) {
        m.gradientTexture = gl::uploadGridGradients(volume, m.volumeTexture.format, false);
        uploadedGradients = true;
    }
    // The third axis: classify with f'' only in composite mode (the other modes classify at zero gradient).
    const bool useSecondDerivative = composite && table.usesSecondDerivative();
    if (useSecondDerivative && !m.secondDerivativeTexture)
        m.secondDerivativeTexture = gl::uploadSecondDerivatives(volume, m.volumeTexture.format);
    // Hardware filtering where asked for, or where it measures exact for every format this frame samples.
    bool hardwareFiltering = options_.filtering == RaymarchOptions::Filtering::Hardware;
    if (options_.filtering == RaymarchOptions::Filtering::Auto)
        hardwareFiltering = m.filteringProbe.isExact(m.volumeTexture.format.internalFormat, true) &&
                            m.filteringProbe.isExact(GL_RGBA32F, false) &&
                            (!useGradientTexture || m.filteringProbe.isExact(GL_RGB32F, true));
    // The filter mode may change between frames without a re-upload.
    for (auto [target, texture] : {std::pair{GL_TEXTURE_3D, &m.volumeTexture.texture}, std::pair{GL_TEXTURE_2D, &m.tfTexture},
                                   std::pair{GL_TEXTURE_3D, &m.gradientTexture},
                                   std::pair{GL_TEXTURE_2D, &m.preintegrationTexture}}) {
        if (!*texture) continue;
        glBindTexture(target, texture->id());
        const GLint filter = hardwareFiltering ? GL_LINEAR : GL_NEAREST;
        glTexParameteri(target, GL_TEXTURE_MIN_FILTER, filter);
        glTexParameteri(target, GL_TEXTURE_MAG_FILTER, filter);
    }
    m.ensureTargets(settings.width, settings.height);
    stats.addStage("upload", millisecondsSince(uploadStart));

    // --- The program for this mode.
    const bool shade = composite && scene.material.shade;
    std::vector<std::string> defines = {
        "VS_MODE " + std::to_string(settings.mode == CompositeMode::Composite ? 0
                                    : settings.mode == CompositeMode::Mip     ? 1
                                    : settings.mode == CompositeMode::MinIp   ? 2
                                                                              : 3),
        "VS_MAX_LIGHTS " + std::to_string(std::max<std::size_t>(1, scene.lights.size()))};
    if (shade) defines.push_back("VS_SHADE");
    if (table.gradientCount > 1) defines.push_back("VS_TF_USES_GRADIENT");
    if (useSecondDerivative) defines.push_back("VS_TF_USES_SECOND_DERIVATIVE");
    if (skipEmpty) defines.push_back("VS_EMPTY_SPACE_SKIP");
    if (composite && settings.earlyTermination) defines.push_back("VS_EARLY_TERMINATION");
    if (options_.jitter) defines.push_back("VS_JITTER");
    if (hardwareFiltering) defines.push_back("VS_HARDWARE_FILTERING");
    if (useGradientTexture) defines.push_back("VS_GRADIENT_TEXTURE");
    if (preintegrated) defines.push_back("VS_PREINTEGRATED");
    const gl::Program& program = m.program(defines);
    const GLuint p = program.id();
    glUseProgram(p);
    auto loc = [p](const char* name) { return glGetUniformLocation(p, name); };

    // --- Uniforms of the shared includes (volume_uniforms.h), then the ray-marcher's own.
    const glm::dmat4 worldFromView = camera.worldFromView();
    gl::setCameraRayUniforms(p, camera, volume.geometry(), settings.width, settings.height);
    gl::setVolumeUniforms(p, volume, m.volumeTexture.format);
    gl::setTfUniforms(p, table, m.volumeTexture.format);
    if (shade) gl::setShadingUniforms(p, scene, m.volumeTexture.format, worldFromView);
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    glUniform3f(loc("boxMin"), float(boxMin.x), float(boxMin.y), float(boxMin.z));
    glUniform3f(loc("boxMax"), float(boxMax.x), float(boxMax.y), float(boxMax.z));
    const double step = settings.stepMillimetres(scene);
    VS_CHECK_GT(step, 0.0);
    glUniform1f(loc("stepMm"), float(step));
    glUniform1f(loc("unitDistance"), float(scene.unitDistance()));
    glUniform3f(loc("background"), float(scene.background.r), float(scene.background.g), float(scene.background.b));
    glUniform1f(loc("terminationAlpha"), float(settings.terminationAlpha));
    glUniform1ui(loc("jitterSeed"), GLuint(settings.seed ^ (settings.seed >> 32)));
    if (skipEmpty) {
        glUniform3i(loc("brickCount"), m.bricks.count.x, m.bricks.count.y, m.bricks.count.z);
        glUniform1f(loc("brickSize"), float(m.bricks.brickSize));
    }

    if (preintegrated) {
        gl::setPreintegrationUniforms(p, m.preintegrationTable, m.volumeTexture.format);
        glUniform1f(loc("preintegrationLength"), float(m.preintegrationTable.segmentLength));
        glUniform1i(loc("preintegrationTexture"), kPreintegrationUnit);
        glActiveTexture(GL_TEXTURE0 + kPreintegrationUnit);
        glBindTexture(GL_TEXTURE_2D, m.preintegrationTexture.id());
    }
    glUniform1i(loc("volumeTexture"), kVolumeUnit);
    glUniform1i(loc("tfTexture"), kTfUnit);
    glUniform1i(loc("tfMaxAlphaTexture"), kTfMaxAlphaUnit);
    glUniform1i(loc("occupancyTexture"), kOccupancyUnit);
    glUniform1i(loc("gradientTexture"), kGradientUnit);
    glUniform1i(loc("tfEmphasisTexture"), kTfEmphasisUnit);
    glUniform1i(loc("secondDerivativeTexture"), kSecondDerivativeUnit);
    glActiveTexture(GL_TEXTURE0 + kTfEmphasisUnit);
    glBindTexture(GL_TEXTURE_2D, useSecondDerivative ? m.tfEmphasisTexture.id() : 0);
    glActiveTexture(GL_TEXTURE0 + kSecondDerivativeUnit);
    glBindTexture(GL_TEXTURE_3D, useSecondDerivative ? m.secondDerivativeTexture.id() : 0);
    glActiveTexture(GL_TEXTURE0 + kGradientUnit);
    glBindTexture(GL_TEXTURE_3D, useGradientTexture ? m.gradientTexture.id() : 0);
    glActiveTexture(GL_TEXTURE0 + kVolumeUnit);
    glBindTexture(GL_TEXTURE_3D, m.volumeTexture.texture.id());
    glActiveTexture(GL_TEXTURE0 + kTfUnit);
    glBindTexture(GL_TEXTURE_2D, m.tfTexture.id());
    glActiveTexture(GL_TEXTURE0 + kTfMaxAlphaUnit);
    glBindTexture(GL_TEXTURE_2D, m.tfMaxAlphaTexture.id());
    glActiveTexture(GL_TEXTURE0 + kOccupancyUnit);
    glBindTexture(GL_TEXTURE_3D, skipEmpty ? m.occupancyTexture.id() : 0);

    // --- The pass: one triangle over the viewport into the float target and the stats target.
    const auto drawStart = Clock::now();
    glBindFramebuffer(GL_FRAMEBUFFER, m.framebuffer.id());
    const GLenum drawBuffers[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    glDrawBuffers(2, drawBuffers);
    glViewport(0, 0, settings.width, settings.height);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_BLEND);
    glDisable(GL_CULL_FACE);
    glDisable(GL_SCISSOR_TEST);
    glBindVertexArray(m.emptyVertexArray.id());
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glFinish();
    gl::checkGlError("ray-marching a " + std::to_string(settings.width) + "x" + std::to_string(settings.height) + " image");
    stats.addStage("raymarch", millisecondsSince(drawStart));

    // --- Readback: colour, then the per-ray counts.
    const auto readStart = Clock::now();
    glBindFramebuffer(GL_READ_FRAMEBUFFER, m.framebuffer.id());
    Image image = gl::readImage(settings.width, settings.height, GL_COLOR_ATTACHMENT0);
    std::vector<std::uint32_t> counts(std::size_t(settings.width) * settings.height * 4);
    glReadBuffer(GL_COLOR_ATTACHMENT1);
    glReadPixels(0, 0, settings.width, settings.height, GL_RGBA_INTEGER, GL_UNSIGNED_INT, counts.data());
    gl::checkGlError("reading back the ray counts");
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    stats.addStage("readback", millisecondsSince(readStart));

    std::uint64_t taken = 0, skippedEmpty = 0, skippedTermination = 0, terminated = 0, rays = 0;
    for (std::size_t i = 0; i < counts.size(); i += 4) {
        taken += counts[i];
        skippedEmpty += counts[i + 1];
        skippedTermination += counts[i + 2];
        terminated += (counts[i + 3] & kFlagTerminated) ? 1 : 0;
        rays += (counts[i] + counts[i + 1]) > 0 ? 1 : 0;
    }
    stats.raysCast += rays;
    stats.samplesTaken += taken;
    stats.samplesSkipped += skippedEmpty + skippedTermination;
    stats.extra["samples_skipped_empty"] = double(skippedEmpty);
    stats.extra["samples_skipped_termination"] = double(skippedTermination);
    stats.extra["rays_terminated_early"] = double(terminated);
    stats.extra["bricks"] = skipEmpty ? double(m.bricks.brickCount()) : 0.0;
    stats.extra["bricks_empty"] = skipEmpty ? double(m.emptyBricks) : 0.0;
    stats.extra["uploaded_volume"] = uploadedVolume ? 1.0 : 0.0;
    stats.extra["uploaded_tf"] = uploadedTf ? 1.0 : 0.0;
    stats.extra["uploaded_gradients"] = uploadedGradients ? 1.0 : 0.0;
    stats.extra["gradient_texture"] = useGradientTexture ? 1.0 : 0.0;
    stats.extra["second_derivative"] = useSecondDerivative ? 1.0 : 0.0;
    stats.extra["hardware_filtering"] = hardwareFiltering ? 1.0 : 0.0;
    stats.extra["samples_per_pixel"] = double(taken) / (double(settings.width) * settings.height);
    stats.extra["preintegrated"] = preintegrated ? 1.0 : 0.0;
    stats.extra["preintegration_ms"] = preintegrationMs;
    return image;
}

std::unique_ptr<RaymarchRenderer> makeRaymarchRenderer(gl::GlBackend backend, RaymarchOptions options,
                                                       const gl::GlContextOptions& contextOptions) {
    return std::make_unique<RaymarchRenderer>(gl::createContext(backend, contextOptions), options);
}

}  // namespace volscope
