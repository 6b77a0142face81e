#include "render/gl/slicing_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <map>
#include <tuple>
#include <vector>

#include <glad/gl.h>
#include <glm/gtc/type_ptr.hpp>

#include "core/error.h"
#include "core/preintegration.h"
#include "core/proxy_slices.h"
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

enum TextureUnit : GLint { kVolumeUnit = 0, kTfUnit = 1, kTfMaxAlphaUnit = 2, kPreintegrationUnit = 3,
                           kGradientUnit = 4, kAccumulatedUnit = 5, kTfEmphasisUnit = 6, kSecondDerivativeUnit = 7 };

// The blend state a pass changes and StateGuard does not keep; put back on destruction.
class BlendStateGuard {
public:
    BlendStateGuard() {
        glGetIntegerv(GL_BLEND_SRC_RGB, &srcRgb_);
        glGetIntegerv(GL_BLEND_DST_RGB, &dstRgb_);
        glGetIntegerv(GL_BLEND_SRC_ALPHA, &srcAlpha_);
        glGetIntegerv(GL_BLEND_DST_ALPHA, &dstAlpha_);
        glGetIntegerv(GL_DEPTH_FUNC, &depthFunc_);
        glGetBooleanv(GL_DEPTH_WRITEMASK, &depthMask_);
        glGetBooleanv(GL_COLOR_WRITEMASK, colorMask_);
        glGetIntegerv(GL_ARRAY_BUFFER_BINDING, &arrayBuffer_);
    }
    ~BlendStateGuard() {
        glBlendFuncSeparate(GLenum(srcRgb_), GLenum(dstRgb_), GLenum(srcAlpha_), GLenum(dstAlpha_));
        glDepthFunc(GLenum(depthFunc_));
        glDepthMask(depthMask_);
        glColorMask(colorMask_[0], colorMask_[1], colorMask_[2], colorMask_[3]);
        glBindBuffer(GL_ARRAY_BUFFER, GLuint(arrayBuffer_));
    }
    BlendStateGuard(const BlendStateGuard&) = delete;
    BlendStateGuard& operator=(const BlendStateGuard&) = delete;

private:
    GLint srcRgb_ = GL_ONE, dstRgb_ = GL_ZERO, srcAlpha_ = GL_ONE, dstAlpha_ = GL_ZERO, depthFunc_ = GL_LESS;
    GLint arrayBuffer_ = 0;
    GLboolean depthMask_ = GL_TRUE, colorMask_[4] = {GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE};
};

}  // namespace

struct SlicingRenderer::Impl {
    std::unique_ptr<gl::GlContext> context;
    std::map<std::string, gl::Program> programs;
    gl::VertexArray vertexArray, emptyVertexArray;
    gl::Buffer vertexBuffer;
    // The vertex-shader proxy's only geometry: the slot numbers of a 6-slot polygon's fan, 4 triangles.
    gl::VertexArray slotVertexArray;
    gl::Buffer slotBuffer;

    std::weak_ptr<const Volume> volume;
    const Volume* volumeKey = nullptr;
    gl::VolumeTexture volumeTexture;
    gl::Texture gradientTexture;
    gl::BrickGrid bricks;
    bool haveBricks = false;
    std::vector<std::uint8_t> occupancy;  // per brick, under the current TF
    bool occupancyCurrent = false;
    std::uint64_t occupancyGeneration = 0;  // counts the occupancy's recomputations
    // The vertex proxy's box under the empty-brick skip: the non-empty bricks' bounding box (none if all are
    // empty), for (occupancyGeneration, dilated, the scene's box).
    struct OccupiedBox {
        std::uint64_t generation = ~std::uint64_t(0);
        bool dilated = false;
        glm::dvec3 sceneMin{0.0}, sceneMax{0.0};
        bool any = false;
        glm::dvec3 lo{0.0}, hi{0.0};
        std::size_t emptyBricks = 0;
    } occupiedBox;

    const Scene* tfScene = nullptr;
    std::uint64_t tfRevision = 0;
    const void* tfStorage = nullptr;
    gl::Texture tfTexture, tfMaxAlphaTexture;
    gl::Texture tfEmphasisTexture;        // empty unless the table has the third axis (boundary emphasis)
    gl::Texture secondDerivativeTexture;  // per-voxel f'', made the first time a TF needs it

    // The pre-integration table: for (TF as above, segment length, size).
    bool preintegrationCurrent = false;
    double preintegrationLength = 0.0;
    int preintegrationSize = 0;
    PreintegrationTable preintegrationTable;
    gl::Texture preintegrationTexture;

    gl::FilteringProbe filteringProbe;
    gl::Framebuffer framebuffer, copyFramebuffer;
    gl::Texture colorTarget, copyTarget;
    gl::Renderbuffer depthTarget;
    int targetWidth = 0, targetHeight = 0;
    bool targetIsFloat = true;

    int glslVersion() const {
        return context->info().majorVersion * 100 + context->info().minorVersion * 10 >= 450 ? 450 : 330;
    }

    const gl::Program& program(const std::string& vertexName, const std::string& fragmentName,
                               const std::vector<std::string>& defines) {
        std::string key = vertexName + "|" + fragmentName + "|";
        for (const std::string& d : defines) key += d + ";";
        auto it = programs.find(key);
        if (it != programs.end()) return it->second;
        const gl::Shader vertex = gl::compileShader(
            GL_VERTEX_SHADER, gl::composeShader(vertexName, defines, glslVersion()), vertexName);
        const gl::Shader fragment = gl::compileShader(
            GL_FRAGMENT_SHADER, gl::composeShader(fragmentName, defines, glslVersion()), fragmentName + " [" + key + "]");
        return programs.emplace(key, gl::linkProgram(vertex, fragment, key)).first->second;
    }

    static void allocate2D(gl::Texture& texture, GLenum internalFormat, int width, int height) {
        texture = gl::makeTexture();
        glBindTexture(GL_TEXTURE_2D, texture.id());
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        glTexImage2D(GL_TEXTURE_2D, 0, internalFormat, width, height, 0, GL_RGBA, GL_FLOAT, nullptr);
    }

    void ensureTargets(int width, int height, bool floatTarget) {
        if (framebuffer && width == targetWidth && height == targetHeight && floatTarget == targetIsFloat) return;
        GLint maxSize = 0;
        glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &maxSize);
        if (width > maxSize || height > maxSize)
            throw gl::GlResourceError("image of " + std::to_string(width) + "x" + std::to_string(height) +
                                      " pixels exceeds this OpenGL's largest render target (" + std::to_string(maxSize) + ")");
        const GLenum format = floatTarget ? GL_RGBA32F : GL_RGBA8;
        framebuffer = gl::makeFramebuffer();
        copyFramebuffer = gl::makeFramebuffer();
        allocate2D(colorTarget, format, width, height);
        allocate2D(copyTarget, format, width, height);
        depthTarget = gl::makeRenderbuffer();
        glBindRenderbuffer(GL_RENDERBUFFER, depthTarget.id());
        glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width, height);
        gl::checkGlError("allocating the " + std::to_string(width) + "x" + std::to_string(height) + " render target");
        for (auto [fbo, texture] : {std::pair{&framebuffer, &colorTarget}, std::pair{&copyFramebuffer, &copyTarget}}) {
            glBindFramebuffer(GL_FRAMEBUFFER, fbo->id());
            glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, texture->id(), 0);
            if (fbo == &framebuffer)
                glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depthTarget.id());
            const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
            if (status != GL_FRAMEBUFFER_COMPLETE)
                throw gl::GlResourceError(std::string("the ") + (floatTarget ? "RGBA32F" : "RGBA8") +
                                          " slicing target is incomplete (status " + gl::glErrorName(status) + ")");
        }
        targetWidth = width;
        targetHeight = height;
        targetIsFloat = floatTarget;
    }
};

SlicingRenderer::SlicingRenderer(std::unique_ptr<gl::GlContext> context, SlicingOptions options)
    : impl_(std::make_unique<Impl>()), options_(options) {
    VS_CHECK(context != nullptr);
    impl_->context = std::move(context);
    impl_->context->makeCurrent();
    impl_->vertexArray = gl::makeVertexArray();
    impl_->emptyVertexArray = gl::makeVertexArray();
    impl_->vertexBuffer = gl::makeBuffer();
    glBindVertexArray(impl_->vertexArray.id());
    glBindBuffer(GL_ARRAY_BUFFER, impl_->vertexBuffer.id());
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, sizeof(glm::vec4), nullptr);
    impl_->slotVertexArray = gl::makeVertexArray();
    impl_->slotBuffer = gl::makeBuffer();
    glBindVertexArray(impl_->slotVertexArray.id());
    glBindBuffer(GL_ARRAY_BUFFER, impl_->slotBuffer.id());
    const float fan[12] = {0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5};
    glBufferData(GL_ARRAY_BUFFER, sizeof fan, fan, GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 1, GL_FLOAT, GL_FALSE, sizeof(float), nullptr);
    glBindVertexArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
}

SlicingRenderer::~SlicingRenderer() {
    if (!impl_) return;
    impl_->context->makeCurrent();
    auto context = std::move(impl_->context);
    impl_.reset();
}

const gl::GlContextInfo& SlicingRenderer::contextInfo() const { return impl_->context->info(); }

Image SlicingRenderer::render(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                              RenderStats& stats) {
    VS_CHECK_GT(settings.width, 0);
    VS_CHECK_GT(settings.height, 0);
    VS_CHECK_GT(options_.brickSize, 0);
    VS_CHECK_GT(options_.planesPerBatch, 0);
    if (settings.mode != CompositeMode::Composite)
        throw UsageError("the slicing renderer draws composite mode only (use raymarch or reference for mip, minip, "
                         "average)");
    Impl& m = *impl_;
    m.context->makeCurrent();
    gl::StateGuard guard;
    BlendStateGuard blendGuard;
    const Volume& volume = scene.volume();
    const TfTable& table = scene.tfTable();
    const double spacing = settings.stepMillimetres(scene);
    VS_CHECK_GT(spacing, 0.0);

    // --- Uploads: only what changed (as the ray-marcher keeps them).
    const auto uploadStart = Clock::now();
    bool uploadedVolume = false, uploadedTf = false;
    if (m.volumeKey != &volume || m.volume.expired() || m.volume.lock() != scene.sharedVolume()) {
        m.volumeTexture = {};
        m.volumeKey = nullptr;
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
    // Pre-integration for 1D TFs only; a TF with a gradient axis classifies point samples.
    const bool preintegrated = options_.preintegration && table.gradientCount == 1;
    double preintegrationMs = 0.0;
    if (preintegrated && (!m.preintegrationCurrent || m.preintegrationLength != spacing ||
                          m.preintegrationSize != options_.preintegrationSize)) {
        const auto start = Clock::now();
        m.preintegrationTable = preintegrate(table, spacing, options_.preintegrationSize);
        m.preintegrationTexture = gl::uploadPreintegrationTable(m.preintegrationTable, false);
        m.preintegrationLength = spacing;
        m.preintegrationSize = options_.preintegrationSize;
        m.preintegrationCurrent = true;
        preintegrationMs = millisecondsSince(start);
    }
    // A pre-integrated segment reaches one spacing behind its plane: the dilated grid covers that when the spacing
    // (in voxels of the smallest spacing, a bound in every direction) is at most a brick.
    const bool skipEmpty = options_.emptySpaceSkipping &&
                           (!preintegrated || spacing <= options_.brickSize * volume.geometry().smallestSpacing());
    if (skipEmpty) {
        if (!m.haveBricks || m.bricks.brickSize != options_.brickSize) {
            m.bricks = gl::computeBrickGrid(volume, options_.brickSize);
            m.haveBricks = true;
            m.occupancyCurrent = false;
        }
        if (!m.occupancyCurrent) {
            m.occupancy = gl::brickOccupancy(m.bricks, table);
            m.occupancyCurrent = true;
            ++m.occupancyGeneration;
        }
    }
    const bool needGradients = scene.material.shade || table.gradientCount > 1;
    const bool useGradientTexture = needGradients && gl::gridGradientBytes(volume) <= (std::size_t(512) << 20);
    if (useGradientTexture && !m.gradientTexture)
        m.gradientTexture = gl::uploadGridGradients(volume, m.volumeTexture.format, false);
    const bool hardwareFiltering =
        options_.hardwareFilteringWhereExact && m.filteringProbe.isExact(m.volumeTexture.format.internalFormat, true) &&
        m.filteringProbe.isExact(GL_RGBA32F, false) && (!useGradientTexture || m.filteringProbe.isExact(GL_RGB32F, true));
    for (auto [target, texture] : {std::pair{GL_TEXTURE_3D, &m.volumeTexture.texture}, std::pair{GL_TEXTURE_2D, &m.tfTexture},
                                   std::pair{GL_TEXTURE_3D, &m.gradientTexture},
                                   std::pair{GL_TEXTURE_2D, &m.preintegrationTexture}}) {
        if (!*texture) continue;
        glBindTexture(target, texture->id());
        const GLint filter = hardwareFiltering ? GL_LINEAR : GL_NEAREST;
        glTexParameteri(target, GL_TEXTURE_MIN_FILTER, filter);
        glTexParameteri(target, GL_TEXTURE_MAG_FILTER, filter);
    }
    m.ensureTargets(settings.width, settings.height, options_.floatTarget);
    stats.addStage("upload", millisecondsSince(uploadStart));

    // --- Proxy geometry.
    const auto proxyStart = Clock::now();
    const VolumeGeometry& geometry = volume.geometry();
    const glm::dmat4 viewFromWorld = camera.viewFromWorld();
    const glm::dmat4 viewFromIndex = viewFromWorld * geometry.worldFromIndex();
    const DepthFunction depth = depthFromIndex(viewFromIndex);
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    const bool perspective = camera.projection == Projection::Perspective;
    double nearest = std::numeric_limits<double>::infinity(), farthest = -nearest;
    for (int corner = 0; corner < 8; ++corner) {
        const glm::dvec3 p((corner & 1) ? boxMax.x : boxMin.x, (corner & 2) ? boxMax.y : boxMin.y,
                           (corner & 4) ? boxMax.z : boxMin.z);
        nearest = std::min(nearest, depth(p));
        farthest = std::max(farthest, depth(p));
    }
    // Clip planes a margin outside the box's depth range; a perspective near plane in front of the eye, the slices
    // starting just behind it (rays start at the eye: the first plane stands for the chord from there).
    const double margin = 1e-3 * std::max(1.0, farthest - nearest);
    double nearClip = nearest - margin, farClip = farthest + margin;
    double minDepth = -std::numeric_limits<double>::infinity();
    if (perspective) {
        nearClip = std::max(1e-4 * std::max(farthest, 1e-6), nearest - margin);
        farClip = std::max(farClip, 2.0 * nearClip);
        minDepth = nearClip * (1.0 + 1e-3);
    }
    const SliceStack stack = sliceStack(depth, boxMin, boxMax, spacing, minDepth);
    const bool vertexProxy = options_.proxy == SliceProxy::VertexShader;
    std::vector<std::array<glm::dvec3, 2>> boxes;
    std::size_t emptyBricks = 0;
    if (skipEmpty) {
        const glm::ivec3 n = m.bricks.count;
        auto occupied = [&](int x, int y, int z) {
            if (!preintegrated) return m.occupancy[m.bricks.index(x, y, z)] != 0;
            for (int dz = -1; dz <= 1; ++dz)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const int a = x + dx, b = y + dy, c = z + dz;
                        if (a >= 0 && b >= 0 && c >= 0 && a < n.x && b < n.y && c < n.z &&
                            m.occupancy[m.bricks.index(a, b, c)] != 0)
                            return true;
                    }
            return false;
        };
        Impl::OccupiedBox& ob = m.occupiedBox;
        const bool boxCurrent = ob.generation == m.occupancyGeneration && ob.dilated == preintegrated &&
                                ob.sceneMin == boxMin && ob.sceneMax == boxMax;
        // The vertex proxy needs the non-empty bricks' bounding box only when the TF (or the crop) changed.
        if (!vertexProxy || !boxCurrent) {
            ob = {};
            ob.lo = boxMax;
            ob.hi = boxMin;
            const double s = m.bricks.brickSize;
            for (int z = 0; z < n.z; ++z)
                for (int y = 0; y < n.y; ++y)
                    for (int x = 0; x < n.x; ++x) {
                        if (!occupied(x, y, z)) {
                            ++ob.emptyBricks;
                            continue;
                        }
                        const glm::dvec3 lo = glm::max(glm::dvec3(x, y, z) * s - 0.5, boxMin);
                        const glm::dvec3 hi = glm::min(glm::dvec3(x + 1, y + 1, z + 1) * s - 0.5, boxMax);
                        if (!(hi.x > lo.x && hi.y > lo.y && hi.z > lo.z)) continue;
                        if (!vertexProxy) boxes.push_back({lo, hi});
                        ob.lo = glm::min(ob.lo, lo);
                        ob.hi = glm::max(ob.hi, hi);
                        ob.any = true;
                    }
            ob.generation = m.occupancyGeneration;
            ob.dilated = preintegrated;
            ob.sceneMin = boxMin;
            ob.sceneMax = boxMax;
        }
        emptyBricks = ob.emptyBricks;
        if (vertexProxy && ob.any) boxes.push_back({ob.lo, ob.hi});
    } else {
        boxes.push_back({boxMin, boxMax});
    }
    const bool frontToBack = options_.blendOrder == SlicingOptions::BlendOrder::FrontToBack;
    // The CPU proxy: per-plane batches of triangles. The vertex proxy: the range of planes through its one box,
    // drawn as instances in plane order.
    ProxyGeometry proxy;
    int vertexFirst = 0, vertexLast = -1;
    if (!vertexProxy) {
        proxy = proxySlices(depth, stack, boxes, frontToBack);
    } else if (!boxes.empty()) {
        std::tie(vertexFirst, vertexLast) = planesCrossing(depth, stack, boxes[0][0], boxes[0][1]);
    }
    stats.addStage("proxy", millisecondsSince(proxyStart));

    // --- Programs and uniforms.
    std::vector<std::string> defines = {"VS_MAX_LIGHTS " + std::to_string(std::max<std::size_t>(1, scene.lights.size()))};
    const bool shade = scene.material.shade;
    if (shade) defines.push_back("VS_SHADE");
    if (table.gradientCount > 1) defines.push_back("VS_TF_USES_GRADIENT");
    if (hardwareFiltering) defines.push_back("VS_HARDWARE_FILTERING");
    if (useGradientTexture) defines.push_back("VS_GRADIENT_TEXTURE");
    if (preintegrated) defines.push_back("VS_PREINTEGRATED");
    // Boundary emphasis (the TF's f'' axis), as the ray-marcher classifies it.
    const bool useSecondDerivative = table.usesSecondDerivative();
    if (useSecondDerivative) {
        defines.push_back("VS_TF_USES_SECOND_DERIVATIVE");
        if (!m.secondDerivativeTexture)
            m.secondDerivativeTexture = gl::uploadSecondDerivatives(volume, m.volumeTexture.format);
    }
    const gl::Program& sliceProgram = m.program(vertexProxy ? "slice_proxy.vert" : "slice.vert", "slice.frag", defines);
    const GLuint p = sliceProgram.id();
    glUseProgram(p);
    auto loc = [p](const char* name) { return glGetUniformLocation(p, name); };
    const double aspect = double(settings.width) / double(settings.height);
    const glm::mat4 clipFromIndex(camera.clipFromView(aspect, nearClip, farClip) * viewFromIndex);
    glUniformMatrix4fv(loc("clipFromIndex"), 1, GL_FALSE, glm::value_ptr(clipFromIndex));
    gl::setCameraRayUniforms(p, camera, geometry, settings.width, settings.height);
    gl::setVolumeUniforms(p, volume, m.volumeTexture.format);
    gl::setTfUniforms(p, table, m.volumeTexture.format);
    if (shade) gl::setShadingUniforms(p, scene, m.volumeTexture.format, camera.worldFromView());
    if (preintegrated) {
        gl::setPreintegrationUniforms(p, m.preintegrationTable, m.volumeTexture.format);
        glUniform1f(loc("preintegrationLength"), float(m.preintegrationTable.segmentLength));
    }
    glUniform3f(loc("boxMin"), float(boxMin.x), float(boxMin.y), float(boxMin.z));
    glUniform3f(loc("boxMax"), float(boxMax.x), float(boxMax.y), float(boxMax.z));
    glUniform1f(loc("sliceFront"), float(stack.front));
    glUniform1f(loc("sliceSpacing"), float(stack.spacing));
    if (vertexProxy && !boxes.empty()) {
        const glm::dvec3 lo = boxes[0][0], hi = boxes[0][1];
        const int front = frontCorner(depth);
        const glm::dvec3 frontPoint((front & 1) ? hi.x : lo.x, (front & 2) ? hi.y : lo.y, (front & 4) ? hi.z : lo.z);
        glUniform3f(loc("proxyMin"), float(lo.x), float(lo.y), float(lo.z));
        glUniform3f(loc("proxyMax"), float(hi.x), float(hi.y), float(hi.z));
        glUniform1i(loc("frontCorner"), front);
        glUniform3f(loc("depthGradient"), float(depth.gradient.x), float(depth.gradient.y), float(depth.gradient.z));
        glUniform1f(loc("firstPlaneDepth"), float(stack.depth(0) - depth(frontPoint)));
        glUniform1i(loc("planeStep"), frontToBack ? 1 : -1);
    }
    glUniform1f(loc("unitDistance"), float(scene.unitDistance()));
    glUniform1i(loc("volumeTexture"), kVolumeUnit);
    glUniform1i(loc("tfTexture"), kTfUnit);
    glUniform1i(loc("tfMaxAlphaTexture"), kTfMaxAlphaUnit);
    glUniform1i(loc("preintegrationTexture"), kPreintegrationUnit);
    glUniform1i(loc("gradientTexture"), kGradientUnit);
    glUniform1i(loc("tfEmphasisTexture"), kTfEmphasisUnit);
    glUniform1i(loc("secondDerivativeTexture"), kSecondDerivativeUnit);
    const std::pair<GLint, std::pair<GLenum, GLuint>> bindings[] = {
        {kVolumeUnit, {GL_TEXTURE_3D, m.volumeTexture.texture.id()}},
        {kTfUnit, {GL_TEXTURE_2D, m.tfTexture.id()}},
        {kTfMaxAlphaUnit, {GL_TEXTURE_2D, m.tfMaxAlphaTexture.id()}},
        {kPreintegrationUnit, {GL_TEXTURE_2D, preintegrated ? m.preintegrationTexture.id() : 0}},
        {kGradientUnit, {GL_TEXTURE_3D, useGradientTexture ? m.gradientTexture.id() : 0}},
        {kTfEmphasisUnit, {GL_TEXTURE_2D, useSecondDerivative ? m.tfEmphasisTexture.id() : 0}},
        {kSecondDerivativeUnit, {GL_TEXTURE_3D, useSecondDerivative ? m.secondDerivativeTexture.id() : 0}}};
    for (const auto& [unit, binding] : bindings) {
        glActiveTexture(GL_TEXTURE0 + unit);
        glBindTexture(binding.first, binding.second);
    }

    // --- Drawing: the planes in order, blended; front to back in batches with the opacity skip between them.
    const auto drawStart = Clock::now();
    glBindFramebuffer(GL_FRAMEBUFFER, m.framebuffer.id());
    glDrawBuffer(GL_COLOR_ATTACHMENT0);
    glViewport(0, 0, settings.width, settings.height);
    glDisable(GL_CULL_FACE);
    glDisable(GL_SCISSOR_TEST);
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    glDepthMask(GL_TRUE);
    glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
    glClearDepth(1.0);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    const GLuint planeVertexArray = vertexProxy ? m.slotVertexArray.id() : m.vertexArray.id();
    glBindVertexArray(planeVertexArray);
    if (!vertexProxy) {
        glBindBuffer(GL_ARRAY_BUFFER, m.vertexBuffer.id());
        glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(proxy.vertices.size() * sizeof(glm::vec4)),
                     proxy.vertices.empty() ? nullptr : proxy.vertices.data(), GL_STREAM_DRAW);
    }
    glEnable(GL_BLEND);
    if (frontToBack)
        glBlendFunc(GL_ONE_MINUS_DST_ALPHA, GL_ONE);
    else
        glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    const bool opacitySkip = frontToBack && settings.earlyTermination;
    gl::Query fragmentQuery = gl::makeQuery(), markQuery = gl::makeQuery();
    std::uint64_t fragments = 0;
    // Batches are planes with polygons (CPU) or planes through the proxy box (vertex shader).
    const int batches = vertexProxy ? std::max(0, vertexLast - vertexFirst + 1) : int(proxy.planeOfBatch.size());
    int planesDrawn = 0, marked = 0;
    const std::int64_t pixels = std::int64_t(settings.width) * settings.height;
    if (opacitySkip) {
        glEnable(GL_DEPTH_TEST);
        glDepthFunc(GL_LESS);
    } else {
        glDisable(GL_DEPTH_TEST);
    }
    glDepthMask(GL_FALSE);
    for (int first = 0; first < batches;) {
        const int last = opacitySkip ? std::min(batches, first + options_.planesPerBatch) : batches;
        glBeginQuery(GL_SAMPLES_PASSED, fragmentQuery.id());
        if (vertexProxy) {
            glUniform1i(loc("firstPlane"), frontToBack ? vertexFirst + first : vertexLast - first);
            glDrawArraysInstanced(GL_TRIANGLES, 0, 12, last - first);
        } else {
            glDrawArrays(GL_TRIANGLES, proxy.firstVertex[std::size_t(first)],
                         proxy.firstVertex[std::size_t(last)] - proxy.firstVertex[std::size_t(first)]);
        }
        glEndQuery(GL_SAMPLES_PASSED);
        GLuint64 passed = 0;
        glGetQueryObjectui64v(fragmentQuery.id(), GL_QUERY_RESULT, &passed);
        fragments += passed;
        planesDrawn += last - first;
        first = last;
        if (!opacitySkip || first >= batches) continue;
        // Mark the pixels that need no more planes, from a copy of the target (a texture cannot be read while it
        // is drawn to); stop once every pixel is marked.
        glBindFramebuffer(GL_READ_FRAMEBUFFER, m.framebuffer.id());
        glBindFramebuffer(GL_DRAW_FRAMEBUFFER, m.copyFramebuffer.id());
        glBlitFramebuffer(0, 0, settings.width, settings.height, 0, 0, settings.width, settings.height,
                          GL_COLOR_BUFFER_BIT, GL_NEAREST);
        glBindFramebuffer(GL_FRAMEBUFFER, m.framebuffer.id());
        const gl::Program& markProgram = m.program("fullscreen.vert", "slice_mark.frag", {});
        glUseProgram(markProgram.id());
        const GLuint q = markProgram.id();
        gl::setCameraRayUniforms(q, camera, geometry, settings.width, settings.height);
        glUniform3f(glGetUniformLocation(q, "boxMin"), float(boxMin.x), float(boxMin.y), float(boxMin.z));
        glUniform3f(glGetUniformLocation(q, "boxMax"), float(boxMax.x), float(boxMax.y), float(boxMax.z));
        glUniform1f(glGetUniformLocation(q, "terminationAlpha"), float(settings.terminationAlpha));
        glUniform1i(glGetUniformLocation(q, "accumulated"), kAccumulatedUnit);
        glActiveTexture(GL_TEXTURE0 + kAccumulatedUnit);
        glBindTexture(GL_TEXTURE_2D, m.copyTarget.id());
        glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
        glDepthMask(GL_TRUE);
        glDepthFunc(GL_ALWAYS);
        glBindVertexArray(m.emptyVertexArray.id());
        glBeginQuery(GL_SAMPLES_PASSED, markQuery.id());
        glDrawArrays(GL_TRIANGLES, 0, 3);
        glEndQuery(GL_SAMPLES_PASSED);
        GLuint64 markedNow = 0;
        glGetQueryObjectui64v(markQuery.id(), GL_QUERY_RESULT, &markedNow);
        marked = int(markedNow);
        glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
        glDepthMask(GL_FALSE);
        glDepthFunc(GL_LESS);
        glBindVertexArray(planeVertexArray);
        glUseProgram(p);
        if (std::int64_t(markedNow) >= pixels) break;
    }
    glFinish();
    gl::checkGlError("slicing a " + std::to_string(settings.width) + "x" + std::to_string(settings.height) + " image");
    stats.addStage("slice", millisecondsSince(drawStart));

    // --- Readback, composited over the background once, as FrontToBack::over does.
    const auto readStart = Clock::now();
    glBindFramebuffer(GL_READ_FRAMEBUFFER, m.framebuffer.id());
    Image image = gl::readImage(settings.width, settings.height, GL_COLOR_ATTACHMENT0);
    for (glm::dvec4& px : image.pixels) {
        FrontToBack acc;
        acc.color = glm::dvec3(px);
        acc.alpha = px.a;
        px = glm::dvec4(acc.over(scene.background), px.a);
    }
    stats.addStage("readback", millisecondsSince(readStart));

    stats.samplesTaken += fragments;
    stats.extra["planes"] = double(stack.count);
    stats.extra["second_derivative"] = useSecondDerivative ? 1.0 : 0.0;
    stats.extra["planes_drawn"] = double(planesDrawn);
    stats.extra["planes_with_polygons"] = double(batches);
    stats.extra["pixels_marked_done"] = double(marked);
    stats.extra["polygons"] = vertexProxy ? double(batches) : double(proxy.polygons);
    stats.extra["vertex_proxy"] = vertexProxy ? 1.0 : 0.0;
    stats.extra["vertices"] = double(proxy.vertices.size());
    stats.extra["bricks"] = skipEmpty ? double(m.bricks.brickCount()) : 0.0;
    stats.extra["bricks_empty"] = double(emptyBricks);
    stats.extra["preintegrated"] = preintegrated ? 1.0 : 0.0;
    stats.extra["preintegration_ms"] = preintegrationMs;
    stats.extra["uploaded_volume"] = uploadedVolume ? 1.0 : 0.0;
    stats.extra["uploaded_tf"] = uploadedTf ? 1.0 : 0.0;
    stats.extra["hardware_filtering"] = hardwareFiltering ? 1.0 : 0.0;
    stats.extra["samples_per_pixel"] = double(fragments) / double(pixels);
    return image;
}

std::unique_ptr<SlicingRenderer> makeSlicingRenderer(gl::GlBackend backend, SlicingOptions options,
                                                     const gl::GlContextOptions& contextOptions) {
    return std::make_unique<SlicingRenderer>(gl::createContext(backend, contextOptions), options);
}

}  // namespace volscope
