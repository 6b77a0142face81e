#include "render/gl/slicing_renderer.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <tuple>
#include <vector>

#include <glad/gl.h>

#include "core/error.h"
#include "core/preintegration.h"
#include "core/proxy_slices.h"
#include "render/gl/gl_objects.h"
#include "render/gl/program_cache.h"
#include "render/gl/render_target.h"
#include "render/gl/volume_resources.h"
#include "render/gl/volume_uniforms.h"

namespace volscope {

namespace {

using Clock = std::chrono::steady_clock;
double millisecondsSince(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// The mark pass reads the accumulated image from the occupancy unit, which the slices do not sample.
constexpr GLint kAccumulatedUnit = gl::kOccupancyUnit;

// What a frame samples, decided once from the options and the scene, and what had to be uploaded for it.
struct Frame {
    gl::VolumeResources::SceneUploads uploaded;
    bool preintegrated = false, skipEmpty = false, useGradientTexture = false, useSecondDerivative = false;
    bool hardwareFiltering = false;
    double preintegrationMs = 0.0;  // when the table was rebuilt this frame
    std::size_t uploadedBricks = 0;
};

// A frame's planes: the stack along the view axis, the clip range around the box, and the proxy that covers what
// can be seen (the CPU's polygons per box, or the vertex proxy's range of planes through its one box).
struct Planes {
    glm::dmat4 viewFromIndex{1.0};
    DepthFunction depth;
    glm::dvec3 boxMin{0.0}, boxMax{0.0};  // Scene::indexBox
    double nearClip = 0.0, farClip = 0.0;
    SliceStack stack;
    bool vertexProxy = false;
    bool frontToBack = true;
    // The scene's box, the non-empty bricks clipped to it (CPU proxy), or their bounding box (vertex proxy).
    std::vector<std::array<glm::dvec3, 2>> boxes;
    std::size_t emptyBricks = 0;
    ProxyGeometry proxy;                   // CPU proxy: per-plane batches of triangles
    int vertexFirst = 0, vertexLast = -1;  // vertex proxy: the planes through its box
    // Batches are planes with polygons (CPU) or planes through the proxy box (vertex shader).
    int batches() const {
        return vertexProxy ? std::max(0, vertexLast - vertexFirst + 1) : int(proxy.planeOfBatch.size());
    }
};

}  // namespace

struct SlicingRenderer::Impl {
    std::unique_ptr<gl::GlContext> context;
    gl::ProgramCache programs;
    gl::VolumeResources resources;
    gl::ResolutionLevels levels;
    gl::VertexArray vertexArray, emptyVertexArray;
    gl::Buffer vertexBuffer;
    // The vertex-shader proxy's only geometry: the slot numbers of a 6-slot polygon's fan, 4 triangles.
    gl::VertexArray slotVertexArray;
    gl::Buffer slotBuffer;

    // The vertex proxy's box under the empty-brick skip: the non-empty bricks' bounding box (none if all are
    // empty), for (the occupancy's revision, dilated, the scene's box).
    struct OccupiedBox {
        std::uint64_t revision = ~std::uint64_t(0);
        bool dilated = false;
        glm::dvec3 sceneMin{0.0}, sceneMax{0.0};
        bool any = false;
        glm::dvec3 lo{0.0}, hi{0.0};
        std::size_t emptyBricks = 0;
    } occupiedBox;

    // The planes blend into `target` (colour and the opacity skip's depth); the mark pass reads a copy of it.
    gl::RenderTarget target, copyTarget;
    gl::Query fragmentQuery, markQuery;  // fragments the planes shade, pixels the mark pass marks

    explicit Impl(std::unique_ptr<gl::GlContext> c)
        : context(std::move(c)), programs(gl::glslVersionFor(context->info())) {}
    // The GL objects go first, with their context current; the context (the first member) last.
    ~Impl() { context->makeCurrent(); }

    void ensureTargets(int width, int height, bool floatTarget) {
        const GLenum format = floatTarget ? GL_RGBA32F : GL_RGBA8;
        const std::string what = std::string(floatTarget ? "RGBA32F" : "RGBA8") + " slicing target";
        target.ensure(width, height, {format}, true, what);
        copyTarget.ensure(width, height, {format}, false, what);
    }

    // Uploads only what changed.
    Frame refreshResources(const Scene& scene, double spacing, const SlicingOptions& options) {
        Frame f;
        f.uploaded = resources.refreshScene(scene, options.bricking);
        const Volume& volume = scene.volume();
        const TfTable& table = scene.tfTable();
        gl::VolumeResources& r = resources;
        // Pre-integration for 1D TFs only; a TF with a gradient axis classifies point samples.
        f.preintegrated = options.preintegration && table.gradientCount == 1;
        if (f.preintegrated) {
            const auto start = Clock::now();
            if (r.refreshPreintegration(table, spacing, options.preintegrationSize))
                f.preintegrationMs = millisecondsSince(start);
        }
        // A pre-integrated segment reaches one spacing behind its plane: the dilated grid covers that when the
        // spacing (in voxels of the smallest spacing, a bound in every direction) is at most a brick.
        f.skipEmpty = options.emptySpaceSkipping &&
                      (!f.preintegrated || spacing <= options.brickSize * volume.geometry().smallestSpacing());
        if (f.skipEmpty) r.refreshOccupancy(volume, table, options.brickSize);
        // Bricked, the slices stay the global planes and sample through the page table (brick_pool.h says why).
        if (r.bricked()) f.uploadedBricks = r.refreshBricks(volume, table, f.preintegrated, options.brickSize);
        const bool needGradients = scene.material.shade || table.gradientCount > 1;
        f.useGradientTexture = needGradients && !r.bricked() &&
                               gl::gridGradientBytes(volume) <= gl::kGradientTextureMaxBytes;
        if (f.useGradientTexture) r.refreshGradients(volume);
        // Boundary emphasis (the TF's f'' axis), as the ray-marcher classifies it.
        f.useSecondDerivative = table.usesSecondDerivative();
        if (f.useSecondDerivative) r.refreshSecondDerivatives(volume);
        f.hardwareFiltering = options.hardwareFilteringWhereExact && r.hardwareFilteringIsExact(f.useGradientTexture);
        r.setFiltering(f.hardwareFiltering);
        return f;
    }

    Planes placePlanes(const Scene& scene, const Camera& camera, double spacing, const Frame& frame,
                       const SlicingOptions& options) {
        Planes planes;
        planes.viewFromIndex = camera.viewFromWorld() * scene.volume().geometry().worldFromIndex();
        planes.depth = depthFromIndex(planes.viewFromIndex);
        const DepthFunction& depth = planes.depth;
        glm::dvec3& boxMin = planes.boxMin;
        glm::dvec3& boxMax = planes.boxMax;
        scene.indexBox(boxMin, boxMax);
        double nearest = std::numeric_limits<double>::infinity(), farthest = -nearest;
        for (int corner = 0; corner < 8; ++corner) {
            const glm::dvec3 p((corner & 1) ? boxMax.x : boxMin.x, (corner & 2) ? boxMax.y : boxMin.y,
                               (corner & 4) ? boxMax.z : boxMin.z);
            nearest = std::min(nearest, depth(p));
            farthest = std::max(farthest, depth(p));
        }
        // Clip planes a margin outside the box's depth range; a perspective near plane in front of the eye, the
        // slices starting just behind it (rays start at the eye: the first plane stands for the chord from there).
        const double margin = 1e-3 * std::max(1.0, farthest - nearest);
        planes.nearClip = nearest - margin;
        planes.farClip = farthest + margin;
        double minDepth = -std::numeric_limits<double>::infinity();
        if (camera.projection == Projection::Perspective) {
            planes.nearClip = std::max(1e-4 * std::max(farthest, 1e-6), nearest - margin);
            planes.farClip = std::max(planes.farClip, 2.0 * planes.nearClip);
            minDepth = planes.nearClip * (1.0 + 1e-3);
        }
        planes.stack = sliceStack(depth, boxMin, boxMax, spacing, minDepth);
        planes.vertexProxy = options.proxy == SliceProxy::VertexShader;
        planes.frontToBack = options.blendOrder == SlicingOptions::BlendOrder::FrontToBack;
        if (frame.skipEmpty)
            collectBrickBoxes(planes, frame.preintegrated);
        else
            planes.boxes.push_back({boxMin, boxMax});
        if (!planes.vertexProxy)
            planes.proxy = proxySlices(depth, planes.stack, planes.boxes, planes.frontToBack);
        else if (!planes.boxes.empty())
            std::tie(planes.vertexFirst, planes.vertexLast) =
                planesCrossing(depth, planes.stack, planes.boxes[0][0], planes.boxes[0][1]);
        return planes;
    }

    // The empty-brick skip's boxes: each non-empty brick clipped to the scene's box for the CPU proxy, their bounding
    // box for the vertex proxy; with pre-integration (`dilated`) a brick counts as non-empty when a neighbour is.
    void collectBrickBoxes(Planes& planes, bool dilated) {
        const gl::BrickGrid& bricks = resources.bricks();
        const std::vector<std::uint8_t>& occupancy = resources.occupancy();
        const glm::ivec3 n = bricks.count;
        const glm::dvec3 boxMin = planes.boxMin, boxMax = planes.boxMax;
        auto occupied = [&](int x, int y, int z) {
            if (!dilated) return occupancy[bricks.index(x, y, z)] != 0;
            for (int dz = -1; dz <= 1; ++dz)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const int a = x + dx, b = y + dy, c = z + dz;
                        if (a >= 0 && b >= 0 && c >= 0 && a < n.x && b < n.y && c < n.z &&
                            occupancy[bricks.index(a, b, c)] != 0)
                            return true;
                    }
            return false;
        };
        OccupiedBox& ob = occupiedBox;
        const bool boxCurrent = ob.revision == resources.occupancyRevision() && ob.dilated == dilated &&
                                ob.sceneMin == boxMin && ob.sceneMax == boxMax;
        // The vertex proxy needs the non-empty bricks' bounding box only when the TF (or the crop) changed.
        if (!planes.vertexProxy || !boxCurrent) {
            ob = {};
            ob.lo = boxMax;
            ob.hi = boxMin;
            const double s = bricks.brickSize;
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
                        if (!planes.vertexProxy) planes.boxes.push_back({lo, hi});
                        ob.lo = glm::min(ob.lo, lo);
                        ob.hi = glm::max(ob.hi, hi);
                        ob.any = true;
                    }
            ob.revision = resources.occupancyRevision();
            ob.dilated = dilated;
            ob.sceneMin = boxMin;
            ob.sceneMax = boxMax;
        }
        planes.emptyBricks = ob.emptyBricks;
        if (planes.vertexProxy && ob.any) planes.boxes.push_back({ob.lo, ob.hi});
    }

    // The slices' program for this frame, in use, with its uniforms and samplers set.
    GLuint useSliceProgram(const Scene& scene, const Camera& camera, const RenderSettings& settings, const Frame& frame,
                           const Planes& planes) {
        const TfTable& table = scene.tfTable();
        const gl::VolumeResources& r = resources;
        std::vector<std::string> defines = {"VS_MAX_LIGHTS " +
                                            std::to_string(std::max<std::size_t>(1, scene.lights.size()))};
        const bool shade = scene.material.shade;
        if (shade) defines.push_back("VS_SHADE");
        if (table.gradientCount > 1) defines.push_back("VS_TF_USES_GRADIENT");
        if (frame.hardwareFiltering) defines.push_back("VS_HARDWARE_FILTERING");
        if (frame.useGradientTexture) defines.push_back("VS_GRADIENT_TEXTURE");
        if (frame.preintegrated) defines.push_back("VS_PREINTEGRATED");
        if (frame.useSecondDerivative) defines.push_back("VS_TF_USES_SECOND_DERIVATIVE");
        if (r.bricked()) defines.push_back("VS_BRICKED");
        const GLuint p =
            programs.get(planes.vertexProxy ? "slice_proxy.vert" : "slice.vert", "slice.frag", defines).id();
        glUseProgram(p);
        const gl::Uniforms u(p);
        const double aspect = double(settings.width) / double(settings.height);
        u.setMat4("clipFromIndex",
                  glm::mat4(camera.clipFromView(aspect, planes.nearClip, planes.farClip) * planes.viewFromIndex));
        gl::setCameraRayUniforms(p, camera, scene.volume().geometry(), settings.width, settings.height);
        gl::setVolumeUniforms(p, scene.volume(), r.format());
        gl::setTfUniforms(p, table, r.format());
        if (shade) gl::setShadingUniforms(p, scene, r.format(), camera.worldFromView());
        if (r.bricked()) r.setBrickUniforms(p);
        if (frame.preintegrated) {
            gl::setPreintegrationUniforms(p, r.preintegrationTable(), r.format());
            u.setFloat("preintegrationLength", r.preintegrationTable().segmentLength);
        }
        u.setVec3("boxMin", planes.boxMin);
        u.setVec3("boxMax", planes.boxMax);
        u.setFloat("sliceFront", planes.stack.front);
        u.setFloat("sliceSpacing", planes.stack.spacing);
        if (planes.vertexProxy && !planes.boxes.empty()) {
            const glm::dvec3 lo = planes.boxes[0][0], hi = planes.boxes[0][1];
            const int front = frontCorner(planes.depth);
            const glm::dvec3 frontPoint((front & 1) ? hi.x : lo.x, (front & 2) ? hi.y : lo.y,
                                        (front & 4) ? hi.z : lo.z);
            u.setVec3("proxyMin", lo);
            u.setVec3("proxyMax", hi);
            u.setInt("frontCorner", front);
            u.setVec3("depthGradient", planes.depth.gradient);
            u.setFloat("firstPlaneDepth", planes.stack.depth(0) - planes.depth(frontPoint));
            u.setInt("planeStep", planes.frontToBack ? 1 : -1);
        }
        u.setFloat("unitDistance", scene.unitDistance());
        r.bindSamplers(p, {.occupancy = false,
                           .gradients = frame.useGradientTexture,
                           .preintegration = frame.preintegrated,
                           .secondDerivative = frame.useSecondDerivative});
        return p;
    }

    struct DrawCounts {
        std::uint64_t fragments = 0;  // shaded, from occlusion queries
        int batches = 0, planesDrawn = 0;
        int marked = 0;  // pixels the last mark pass found done
    };

    // The planes in order, blended; front to back in batches with the opacity skip between them. Ends with glFinish.
    DrawCounts drawPlanes(GLuint program, const Scene& scene, const Camera& camera, const RenderSettings& settings,
                          const Planes& planes, const SlicingOptions& options) {
        glDisable(GL_CULL_FACE);
        glDisable(GL_SCISSOR_TEST);
        glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
        glDepthMask(GL_TRUE);
        target.clear(glm::vec4(0.0f));
        const bool vertexProxy = planes.vertexProxy;
        const GLuint planeVertexArray = vertexProxy ? slotVertexArray.id() : vertexArray.id();
        glBindVertexArray(planeVertexArray);
        if (!vertexProxy) {
            const std::vector<glm::vec4>& vertices = planes.proxy.vertices;
            gl::fillBuffer(vertexBuffer, vertices.size() * sizeof(glm::vec4), vertices.empty() ? nullptr : vertices.data(),
                           GL_STREAM_DRAW);
        }
        glEnable(GL_BLEND);
        if (planes.frontToBack)
            glBlendFunc(GL_ONE_MINUS_DST_ALPHA, GL_ONE);
        else
            glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
        const bool opacitySkip = planes.frontToBack && settings.earlyTermination;
        DrawCounts counts;
        counts.batches = planes.batches();
        const std::int64_t pixels = std::int64_t(settings.width) * settings.height;
        if (opacitySkip) {
            glEnable(GL_DEPTH_TEST);
            glDepthFunc(GL_LESS);
        } else {
            glDisable(GL_DEPTH_TEST);
        }
        glDepthMask(GL_FALSE);
        const gl::Uniforms u(program);
        for (int first = 0; first < counts.batches;) {
            const int last = opacitySkip ? std::min(counts.batches, first + options.planesPerBatch) : counts.batches;
            counts.fragments += gl::samplesPassed(fragmentQuery, [&] {
                if (vertexProxy) {
                    u.setInt("firstPlane", planes.frontToBack ? planes.vertexFirst + first : planes.vertexLast - first);
                    glDrawArraysInstanced(GL_TRIANGLES, 0, 12, last - first);
                } else {
                    const std::vector<int>& firstVertex = planes.proxy.firstVertex;
                    glDrawArrays(GL_TRIANGLES, firstVertex[std::size_t(first)],
                                 firstVertex[std::size_t(last)] - firstVertex[std::size_t(first)]);
                }
            });
            counts.planesDrawn += last - first;
            first = last;
            if (!opacitySkip || first >= counts.batches) continue;
            const std::int64_t marked = markFinishedPixels(scene, camera, settings, planes);
            counts.marked = int(marked);
            glBindVertexArray(planeVertexArray);
            glUseProgram(program);
            if (marked >= pixels) break;
        }
        glFinish();
        return counts;
    }

    // Marks the pixels that need no more planes in the depth buffer, from a copy of the target (a texture cannot be
    // read while it is drawn to), and counts them. Leaves the slices' blend and depth state as it found it.
    std::int64_t markFinishedPixels(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                    const Planes& planes) {
        glBindFramebuffer(GL_READ_FRAMEBUFFER, target.framebuffer());
        glBindFramebuffer(GL_DRAW_FRAMEBUFFER, copyTarget.framebuffer());
        glBlitFramebuffer(0, 0, settings.width, settings.height, 0, 0, settings.width, settings.height,
                          GL_COLOR_BUFFER_BIT, GL_NEAREST);
        glBindFramebuffer(GL_FRAMEBUFFER, target.framebuffer());
        const GLuint q = programs.get("fullscreen.vert", "slice_mark.frag", {}).id();
        glUseProgram(q);
        gl::setCameraRayUniforms(q, camera, scene.volume().geometry(), settings.width, settings.height);
        const gl::Uniforms u(q);
        u.setVec3("boxMin", planes.boxMin);
        u.setVec3("boxMax", planes.boxMax);
        u.setFloat("terminationAlpha", settings.terminationAlpha);
        u.setInt("accumulated", kAccumulatedUnit);
        glActiveTexture(GL_TEXTURE0 + kAccumulatedUnit);
        glBindTexture(GL_TEXTURE_2D, copyTarget.colorTexture(0));
        glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
        glDepthMask(GL_TRUE);
        glDepthFunc(GL_ALWAYS);
        glBindVertexArray(emptyVertexArray.id());
        const std::uint64_t marked = gl::samplesPassed(markQuery, [] { glDrawArrays(GL_TRIANGLES, 0, 3); });
        glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
        glDepthMask(GL_FALSE);
        glDepthFunc(GL_LESS);
        return std::int64_t(marked);
    }
};

SlicingRenderer::SlicingRenderer(std::unique_ptr<gl::GlContext> context, SlicingOptions options)
    : options_(options) {
    VS_CHECK(context != nullptr);
    context->makeCurrent();
    impl_ = std::make_unique<Impl>(std::move(context));
    impl_->emptyVertexArray = gl::makeVertexArray();
    impl_->vertexBuffer = gl::makeBuffer();
    impl_->vertexArray = gl::makeVertexArray(impl_->vertexBuffer, 4);  // the CPU proxy's vertices (glm::vec4)
    impl_->slotBuffer = gl::makeBuffer();
    const float fan[12] = {0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5};
    gl::fillBuffer(impl_->slotBuffer, sizeof fan, fan, GL_STATIC_DRAW);
    impl_->slotVertexArray = gl::makeVertexArray(impl_->slotBuffer, 1);
    impl_->fragmentQuery = gl::makeQuery();
    impl_->markQuery = gl::makeQuery();
}

SlicingRenderer::~SlicingRenderer() = default;

const gl::GlContextInfo& SlicingRenderer::contextInfo() const { return impl_->context->info(); }

Image SlicingRenderer::render(const Scene& original, const Camera& camera, const RenderSettings& settings,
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
    // The original, or its reduced-resolution stand-in where the bricks the frame needs do not fit the budget.
    const Scene& scene = m.levels.sceneToDraw(original, options_.preintegration && original.tfTable().gradientCount == 1,
                                              options_.bricking, options_.brickSize, m.resources);
    const double spacing = settings.stepMillimetres(scene);
    VS_CHECK_GT(spacing, 0.0);

    const auto uploadStart = Clock::now();
    const Frame frame = m.refreshResources(scene, spacing, options_);
    m.ensureTargets(settings.width, settings.height, options_.floatTarget);
    stats.addStage("upload", millisecondsSince(uploadStart));

    const auto proxyStart = Clock::now();
    const Planes planes = m.placePlanes(scene, camera, spacing, frame, options_);
    stats.addStage("proxy", millisecondsSince(proxyStart));

    const GLuint program = m.useSliceProgram(scene, camera, settings, frame, planes);
    const auto drawStart = Clock::now();
    const Impl::DrawCounts counts = m.drawPlanes(program, scene, camera, settings, planes, options_);
    gl::checkGlError("slicing a " + std::to_string(settings.width) + "x" + std::to_string(settings.height) + " image");
    stats.addStage("slice", millisecondsSince(drawStart));

    // --- Readback, composited over the background once, as FrontToBack::over does.
    const auto readStart = Clock::now();
    Image image = m.target.readImage(0);
    for (glm::dvec4& px : image.pixels) {
        FrontToBack acc;
        acc.color = glm::dvec3(px);
        acc.alpha = px.a;
        px = glm::dvec4(acc.over(scene.background), px.a);
    }
    stats.addStage("readback", millisecondsSince(readStart));

    const double pixels = double(settings.width) * settings.height;
    stats.samplesTaken += counts.fragments;
    stats.extra["planes"] = double(planes.stack.count);
    stats.extra["second_derivative"] = frame.useSecondDerivative ? 1.0 : 0.0;
    stats.extra["planes_drawn"] = double(counts.planesDrawn);
    stats.extra["planes_with_polygons"] = double(counts.batches);
    stats.extra["pixels_marked_done"] = double(counts.marked);
    stats.extra["polygons"] = planes.vertexProxy ? double(counts.batches) : double(planes.proxy.polygons);
    stats.extra["vertex_proxy"] = planes.vertexProxy ? 1.0 : 0.0;
    stats.extra["vertices"] = double(planes.proxy.vertices.size());
    stats.extra["bricks"] = frame.skipEmpty ? double(m.resources.bricks().brickCount()) : 0.0;
    stats.extra["bricks_empty"] = double(planes.emptyBricks);
    stats.extra["preintegrated"] = frame.preintegrated ? 1.0 : 0.0;
    stats.extra["preintegration_ms"] = frame.preintegrationMs;
    stats.extra["uploaded_volume"] = frame.uploaded.volume ? 1.0 : 0.0;
    stats.extra["uploaded_tf"] = frame.uploaded.tf ? 1.0 : 0.0;
    stats.extra["hardware_filtering"] = frame.hardwareFiltering ? 1.0 : 0.0;
    stats.extra["samples_per_pixel"] = double(counts.fragments) / pixels;
    gl::addBrickStats(m.resources, frame.uploadedBricks, stats.extra);
    stats.extra["reduced_resolution"] = m.levels.level();
    return image;
}

std::unique_ptr<SlicingRenderer> makeSlicingRenderer(gl::GlBackend backend, SlicingOptions options,
                                                     const gl::GlContextOptions& contextOptions) {
    return std::make_unique<SlicingRenderer>(gl::createContext(backend, contextOptions), options);
}

}  // namespace volscope
