#include "render/gl/slicing_renderer.h"

#include <algorithm>
#include <atomic>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <tuple>
#include <utility>
#include <vector>

#include <glad/gl.h>

#include "core/error.h"
#include "core/optics.h"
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
// Half-angle slicing's eye pass reads the light buffer from the unit after the volume resources' last.
constexpr GLint kLightBufferUnit = gl::kPageTableUnit + 1;

// Half-angle slicing (Kniss, Premoze, Hansen & Ebert, Vis 2002; GPU Gems 2004 ch. 39.5.1): the axis the planes are
// perpendicular to, halfway between the light's direction of travel and the view's (the light on the eye's side:
// both front to back) or the view's reversed (the light facing the eye: back to front for the eye), so that the planes
// run away from the light for the light buffer and in one order for the eye. The spacing along that axis is the step
// times the cosine of the half angle, so that the view rays (and the light's) are sampled at the step.
struct HalfAngle {
    DepthFunction depth;     // mm along the axis, increasing away from the light
    double spacing = 0.0;    // between planes along the axis
    double lightSpacing = 0.0;  // a plane's slab along a light ray
    bool eyeFrontToBack = true;
    double halfAngleDegrees = 0.0;
    glm::dvec3 lightTravelIndex{0.0};  // -toLight in index space, per world mm
    glm::dmat4 lightTexFromIndex{1.0};  // the light buffer's texture coordinates (xy) of an index-space point
    glm::dmat4 lightClipFromIndex{1.0};
    int lightWidth = 1, lightHeight = 1;
    double texelMm = 1.0;  // the light buffer's texels are square
    // Translucency (Lighting::translucency > 0): the light buffer's rgb carries the forward-scattered light's
    // chromatic transmittance (core/optics.h, indirectSegment), blurred over Kniss et al.'s cone a batch at a time
    // from one light buffer into the other (shaders/slice_light_blur.frag) and multiplied in plane by plane
    // (shaders/slice_light.frag).
    bool translucent = false;
    // Planes drawn into the eye's image before the light buffer takes them in (SlicingOptions::shadowBatchVoxels).
    int batchPlanes = 1;
    // The light pass draws every lightGroupPlanes-th plane of a batch, for itself and the next, sampled at their
    // middle over their slabs (shaders/slice_light.frag): two where that samples the light rays at a quarter voxel or
    // finer (a thin occluder's shadow edge frays at coarser steps; docs/BENCHMARKS.md, "The slicer's shadow cost:
    // batches of planes", measures the error), else one.
    int lightGroupPlanes = 1;
};

HalfAngle halfAngleFor(const Scene& scene, const Camera& camera, const glm::dvec3& toLight, double step,
                       int lightBufferSize) {
    HalfAngle h;
    const glm::dmat4 worldFromIndex = scene.volume().geometry().worldFromIndex();
    const glm::dvec3 view = glm::normalize(glm::dmat3(camera.worldFromView()) * glm::dvec3(0.0, 0.0, -1.0));
    const glm::dvec3 travel = -glm::normalize(toLight);
    h.eyeFrontToBack = glm::dot(view, travel) >= 0.0;
    const glm::dvec3 axis = glm::normalize(h.eyeFrontToBack ? view + travel : travel - view);
    h.halfAngleDegrees = glm::degrees(std::acos(std::clamp(glm::dot(axis, travel), -1.0, 1.0)));
    // depth(p) = dot(axis, worldFromIndex p): its index-space gradient is the transpose of the linear part times axis.
    const glm::dmat3 linear(worldFromIndex);
    h.depth.gradient = glm::transpose(linear) * axis;
    h.depth.offset = glm::dot(axis, glm::dvec3(worldFromIndex[3]));
    const double cosHalf = std::abs(glm::dot(axis, travel));
    h.spacing = step * cosHalf;
    h.lightSpacing = step;
    h.lightTravelIndex = glm::inverse(linear) * travel;
    // The light buffer looks along the light at the box's shadow: two axes across the light, over the box's extent.
    const glm::dvec3 helper = std::abs(travel.x) < 0.9 ? glm::dvec3(1.0, 0.0, 0.0) : glm::dvec3(0.0, 1.0, 0.0);
    const glm::dvec3 e1 = glm::normalize(glm::cross(travel, helper)), e2 = glm::cross(travel, e1);
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    glm::dvec2 lo(std::numeric_limits<double>::infinity()), hi(-std::numeric_limits<double>::infinity());
    for (int corner = 0; corner < 8; ++corner) {
        const glm::dvec3 p((corner & 1) ? boxMax.x : boxMin.x, (corner & 2) ? boxMax.y : boxMin.y,
                           (corner & 4) ? boxMax.z : boxMin.z);
        const glm::dvec3 w(worldFromIndex * glm::dvec4(p, 1.0));
        const glm::dvec2 uv(glm::dot(e1, w), glm::dot(e2, w));
        lo = glm::min(lo, uv);
        hi = glm::max(hi, uv);
    }
    const glm::dvec2 extent = glm::max(hi - lo, glm::dvec2(1e-9));
    const double texelMm = std::max(extent.x, extent.y) / lightBufferSize;
    h.texelMm = texelMm;
    h.lightWidth = std::max(1, int(std::ceil(extent.x / texelMm)));
    h.lightHeight = std::max(1, int(std::ceil(extent.y / texelMm)));
    // Texture coordinates over the texels' whole extent (which the box's shadow may not fill on its short side).
    const glm::dvec2 size(h.lightWidth * texelMm, h.lightHeight * texelMm);
    glm::dmat4 texFromWorld(0.0);
    for (int c = 0; c < 3; ++c) {
        texFromWorld[c][0] = e1[c] / size.x;
        texFromWorld[c][1] = e2[c] / size.y;
    }
    texFromWorld[3] = glm::dvec4(-lo.x / size.x, -lo.y / size.y, 0.0, 1.0);
    h.lightTexFromIndex = texFromWorld * worldFromIndex;
    glm::dmat4 clipFromTex(1.0);
    clipFromTex[0][0] = clipFromTex[1][1] = 2.0;
    clipFromTex[2][2] = 0.0;  // every plane at depth 0: the light's pass has no depth test
    clipFromTex[3] = glm::dvec4(-1.0, -1.0, 0.0, 1.0);
    h.lightClipFromIndex = clipFromTex * h.lightTexFromIndex;
    return h;
}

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
    // CPU proxy: the planes cut and drawn a range at a time (proxySlices' ranges), this many planes a range, so that
    // one range's triangles are held and uploaded at a time.
    int planesPerRange = 1;
    int vertexFirst = 0, vertexLast = -1;  // vertex proxy: the planes through its box
};

// CPU proxy: each range's triangles at most this many vertices (16 MiB), by proxyVertexBound.
constexpr std::size_t kRangeVertices = std::size_t(1) << 20;
std::atomic<std::size_t> rangeVertices{kRangeVertices};  // slicing::testing::setProxyRangeVertices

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
    gl::RenderTarget lightTarget;  // half-angle slicing's light buffer: RGBA32F, alpha the light's opacity so far
    gl::RenderTarget lightTargetNext;  // with translucency, the buffer the next batch blurs into (ping-pong)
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
    Frame refreshResources(const Scene& scene, double spacing, const SlicingOptions& options, bool halfAngle) {
        Frame f;
        f.uploaded = resources.refreshScene(scene, options.bricking);
        const Volume& volume = scene.volume();
        const TfTable& table = scene.tfTable();
        gl::VolumeResources& r = resources;
        // Pre-integration for 1D TFs only; a TF with a gradient axis classifies point samples.
        // Not under half-angle slicing, whose light pass classifies point samples.
        // A Scene brick takes the whole volume's plane samples in its cells: point samples, every plane's polygon whole.
        const bool bricked = scene.brick().has_value();
        VS_CHECK(!bricked || !halfAngle);
        f.preintegrated = options.preintegration && table.gradientCount == 1 && !halfAngle && !bricked;
        if (f.preintegrated) {
            const auto start = Clock::now();
            if (r.refreshPreintegration(table, spacing, options.preintegrationSize))
                f.preintegrationMs = millisecondsSince(start);
        }
        // A pre-integrated segment reaches one spacing behind its plane: the dilated grid covers that when the
        // spacing (in voxels of the smallest spacing, a bound in every direction) is at most a brick.
        f.skipEmpty = options.emptySpaceSkipping && !bricked &&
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

    // View-aligned planes, or with `halfAngle` its planes (from its light's side; the CPU proxy).
    Planes placePlanes(const Scene& scene, const Camera& camera, double spacing, const Frame& frame,
                       const SlicingOptions& options, const HalfAngle* halfAngle) {
        Planes planes;
        // A brick's planes are the whole volume's, in its index space (Scene::indexBox is the whole box then).
        const VolumeGeometry& geometry = scene.brick() ? scene.brick()->whole : scene.volume().geometry();
        planes.viewFromIndex = camera.viewFromWorld() * geometry.worldFromIndex();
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
        if (halfAngle) {
            // Planes behind a perspective eye are left to each fragment's own ray test (tPlane >= tEntry).
            planes.depth = halfAngle->depth;
            planes.stack = sliceStack(planes.depth, boxMin, boxMax, halfAngle->spacing,
                                      -std::numeric_limits<double>::infinity());
            planes.vertexProxy = false;
            planes.frontToBack = true;  // away from the light
        }
        if (frame.skipEmpty)
            collectBrickBoxes(planes, frame.preintegrated);
        else
            planes.boxes.push_back({boxMin, boxMax});
        if (!planes.vertexProxy) {
            const std::size_t bound = proxyVertexBound(planes.depth, planes.stack, planes.boxes);
            const double rangeShare = double(rangeVertices.load()) / double(std::max<std::size_t>(bound, 1));
            planes.planesPerRange = std::max(1, int(std::min(1.0, rangeShare) * planes.stack.count));
        } else if (!planes.boxes.empty())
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
    // With `halfAngle`, its eye pass (shaders/slice_half_angle.frag).
    GLuint useSliceProgram(const Scene& scene, const Camera& camera, const RenderSettings& settings, const Frame& frame,
                           const Planes& planes, const HalfAngle* halfAngle) {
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
        if (halfAngle && halfAngle->translucent) defines.push_back("VS_TRANSLUCENCY");
        const std::optional<SceneBrick>& brick = scene.brick();
        if (brick) defines.push_back("VS_SCENE_BRICK");
        const GLuint p = halfAngle ? programs.get("slice_half_angle.vert", "slice_half_angle.frag", defines).id()
                                   : programs.get(planes.vertexProxy ? "slice_proxy.vert" : "slice.vert", "slice.frag",
                                                  defines)
                                         .id();
        glUseProgram(p);
        const gl::Uniforms u(p);
        const double aspect = double(settings.width) / double(settings.height);
        u.setMat4("clipFromIndex",
                  glm::mat4(camera.clipFromView(aspect, planes.nearClip, planes.farClip) * planes.viewFromIndex));
        if (halfAngle) {
            setHalfAngleUniforms(p, scene, planes, *halfAngle, frame);
            u.setMat4("lightTexFromIndex", glm::mat4(halfAngle->lightTexFromIndex));
            u.setInt("lightBuffer", kLightBufferUnit);
        }
        gl::setCameraRayUniforms(p, camera, brick ? brick->whole : scene.volume().geometry(), settings.width,
                                 settings.height);
        gl::setVolumeUniforms(p, scene.volume(), r.format());
        gl::setTfUniforms(p, table, r.format());
        if (shade) gl::setShadingUniforms(p, scene, r.format(), camera.worldFromView(), settings.lighting);
        if (r.bricked()) r.setBrickUniforms(p);
        if (brick) {  // the brick's cells, within the box (finite for the float uniforms)
            u.setVec3("ownMin", glm::max(brick->ownMin, planes.boxMin - 1.0));
            u.setVec3("ownMax", glm::min(brick->ownMax, planes.boxMax + 1.0));
            u.setVec3("brickFirst", glm::dvec3(brick->first));
        }
        if (frame.preintegrated) {
            gl::setPreintegrationUniforms(p, r.preintegrationTable(), r.format());
            u.setFloat("preintegrationLength", r.preintegrationTable().segmentLength);
        }
        u.setVec3("boxMin", planes.boxMin);
        u.setVec3("boxMax", planes.boxMax);
        gl::setClipPlaneUniforms(p, scene);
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

    // What both half-angle passes read: the planes' axis, the light's travel, the volume, TF and box.
    void setHalfAngleUniforms(GLuint p, const Scene& scene, const Planes& planes, const HalfAngle& h,
                              const Frame& frame) {
        const gl::Uniforms u(p);
        const gl::VolumeResources& r = resources;
        gl::setVolumeUniforms(p, scene.volume(), r.format());
        gl::setTfUniforms(p, scene.tfTable(), r.format());
        if (r.bricked()) r.setBrickUniforms(p);
        u.setVec3("boxMin", planes.boxMin);
        u.setVec3("boxMax", planes.boxMax);
        gl::setClipPlaneUniforms(p, scene);
        u.setFloat("sliceFront", planes.stack.front);
        u.setFloat("sliceSpacing", planes.stack.spacing);
        u.setVec3("depthGradient", h.depth.gradient);
        u.setFloat("depthOffset", h.depth.offset);
        u.setVec3("lightTravel", h.lightTravelIndex);
        u.setFloat("lightSpacing", h.lightSpacing);
        u.setFloat("unitDistance", scene.unitDistance());
        r.bindSamplers(p, {.occupancy = false,
                           .gradients = frame.useGradientTexture,
                           .preintegration = false,
                           .secondDerivative = frame.useSecondDerivative});
    }

    // Half-angle slicing's light pass (shaders/slice_light.frag), with the eye pass's defines.
    GLuint useLightProgram(const Scene& scene, const Frame& frame, const Planes& planes, const HalfAngle& h) {
        std::vector<std::string> defines = {"VS_MAX_LIGHTS 1"};
        const TfTable& table = scene.tfTable();
        if (table.gradientCount > 1) defines.push_back("VS_TF_USES_GRADIENT");
        if (frame.hardwareFiltering) defines.push_back("VS_HARDWARE_FILTERING");
        if (frame.useGradientTexture) defines.push_back("VS_GRADIENT_TEXTURE");
        if (frame.useSecondDerivative) defines.push_back("VS_TF_USES_SECOND_DERIVATIVE");
        if (resources.bricked()) defines.push_back("VS_BRICKED");
        if (h.translucent) defines.push_back("VS_TRANSLUCENCY");
        const GLuint p = programs.get("slice_half_angle.vert", "slice_light.frag", defines).id();
        glUseProgram(p);
        gl::Uniforms(p).setMat4("clipFromIndex", glm::mat4(h.lightClipFromIndex));
        setHalfAngleUniforms(p, scene, planes, h, frame);
        return p;
    }

    // Translucency's cone blur of the light buffer (shaders/slice_light_blur.frag), or 0 without translucency.
    GLuint useLightBlurProgram(const HalfAngle& h) {
        if (!h.translucent) return 0;
        const GLuint p = programs.get("fullscreen.vert", "slice_light_blur.frag", {}).id();
        glUseProgram(p);
        gl::Uniforms(p).setInt("previousLight", kLightBufferUnit);
        return p;
    }

    struct DrawCounts {
        std::uint64_t fragments = 0;  // shaded, from occlusion queries
        int batches = 0, planesDrawn = 0;
        int marked = 0;  // pixels the last mark pass found done
        std::size_t polygons = 0, vertices = 0;  // the CPU proxy's, over the ranges cut
        int ranges = 0;                          // of planes cut and drawn (CPU proxy)
        double proxyMs = 0.0;                    // cutting them
    };

    // The CPU proxy's triangles, a range of planes at a time in draw order, each range uploaded into vertexBuffer
    // before f(range) draws it; f returns false to stop. The time spent cutting goes to counts.proxyMs.
    template <class F>
    void forEachProxyRange(const Planes& planes, DrawCounts& counts, F&& f) {
        for (int from = 0; from < planes.stack.count; from += planes.planesPerRange) {
            const auto start = Clock::now();
            const ProxyGeometry range = proxySlices(planes.depth, planes.stack, planes.boxes, planes.frontToBack, from,
                                                    from + planes.planesPerRange);
            counts.proxyMs += millisecondsSince(start);
            ++counts.ranges;
            counts.polygons += range.polygons;
            counts.vertices += range.vertices.size();
            if (range.vertices.empty()) continue;
            gl::fillBuffer(vertexBuffer, range.vertices.size() * sizeof(glm::vec4), range.vertices.data(),
                           GL_STREAM_DRAW);
            if (!f(range, from + planes.planesPerRange >= planes.stack.count)) return;
        }
    }

    // The planes in order, blended; front to back in groups of planesPerBatch planes with polygons, the opacity skip
    // between them. Ends with glFinish.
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
        glEnable(GL_BLEND);
        if (planes.frontToBack)
            glBlendFunc(GL_ONE_MINUS_DST_ALPHA, GL_ONE);
        else
            glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
        const bool opacitySkip = planes.frontToBack && settings.earlyTermination;
        DrawCounts counts;
        const std::int64_t pixels = std::int64_t(settings.width) * settings.height;
        if (opacitySkip) {
            glEnable(GL_DEPTH_TEST);
            glDepthFunc(GL_LESS);
        } else {
            glDisable(GL_DEPTH_TEST);
        }
        glDepthMask(GL_FALSE);
        const gl::Uniforms u(program);
        // After each full group of planes but the last: mark the finished pixels; false when every one is.
        auto markAfterGroup = [&] {
            const std::int64_t marked = markFinishedPixels(scene, camera, settings, planes);
            counts.marked = int(marked);
            glBindVertexArray(planeVertexArray);
            glUseProgram(program);
            return marked < pixels;
        };
        if (vertexProxy) {
            const int batches = std::max(0, planes.vertexLast - planes.vertexFirst + 1);
            counts.batches = batches;
            for (int first = 0; first < batches;) {
                const int last = opacitySkip ? std::min(batches, first + options.planesPerBatch) : batches;
                counts.fragments += gl::samplesPassed(fragmentQuery, [&] {
                    u.setInt("firstPlane", planes.frontToBack ? planes.vertexFirst + first : planes.vertexLast - first);
                    glDrawArraysInstanced(GL_TRIANGLES, 0, 12, last - first);
                });
                counts.planesDrawn += last - first;
                first = last;
                if (opacitySkip && first < batches && !markAfterGroup()) break;
            }
        } else {
            int inGroup = 0;  // planes drawn since the last mark
            forEachProxyRange(planes, counts, [&](const ProxyGeometry& range, bool lastRange) {
                const int batches = int(range.planeOfBatch.size());
                counts.batches += batches;
                for (int first = 0; first < batches;) {
                    const int last =
                        opacitySkip ? std::min(batches, first + options.planesPerBatch - inGroup) : batches;
                    counts.fragments += gl::samplesPassed(fragmentQuery, [&] {
                        glDrawArrays(GL_TRIANGLES, range.firstVertex[std::size_t(first)],
                                     range.firstVertex[std::size_t(last)] - range.firstVertex[std::size_t(first)]);
                    });
                    counts.planesDrawn += last - first;
                    inGroup += last - first;
                    first = last;
                    if (!opacitySkip || inGroup < options.planesPerBatch) continue;
                    inGroup = 0;
                    if (lastRange && first >= batches) break;  // nothing left to skip
                    if (!markAfterGroup()) return false;
                }
                return true;
            });
        }
        glFinish();
        return counts;
    }

    // Half-angle slicing: the planes into the eye's image, lit through the light buffer, then into the light buffer, a
    // batch of h.batchPlanes at a time: the eye's image and the light buffer are two framebuffers, and llvmpipe
    // rasterises and waits for what was drawn into one at each switch to the other (docs/BENCHMARKS.md, "The slicer's
    // shadow cost: batches of planes"), so a frame switches twice a batch instead of twice a plane. The eye pass
    // lights a batch's planes through the buffer as it was before the batch, and the batch's planes between a sample
    // and the buffer through one sample at their middle (slice_half_angle.frag). Ends with glFinish.
    DrawCounts drawHalfAngle(GLuint eyeProgram, GLuint lightProgram, GLuint blurProgram, const Planes& planes,
                             const HalfAngle& h) {
        glDisable(GL_CULL_FACE);
        glDisable(GL_SCISSOR_TEST);
        glDisable(GL_DEPTH_TEST);
        glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
        glDepthMask(GL_FALSE);
        target.clear(glm::vec4(0.0f));
        // The light's opacity starts at 0, and the forward-scattered light's transmittance (translucency) at 1.
        const glm::vec4 unlit = h.translucent ? glm::vec4(1.0f, 1.0f, 1.0f, 0.0f) : glm::vec4(0.0f);
        // With translucency each batch is blurred from one buffer into the other; both start as the light came in.
        const gl::RenderTarget* lightRead = &lightTarget;
        const gl::RenderTarget* lightWrite = &lightTargetNext;
        for (const gl::RenderTarget* t : {lightRead, lightWrite}) {
            if (!h.translucent && t == lightWrite) break;
            t->clear(unlit);
            glBindTexture(GL_TEXTURE_2D, t->colorTexture(0));
            glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
            glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
            glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
            glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
        }
        glEnable(GL_BLEND);
        const GLint bufferPlaneLocation = glGetUniformLocation(eyeProgram, "lightBufferPlane");
        const double coneVariance = std::pow(
            std::tan(glm::radians(kForwardScatterConeDegrees)) * h.lightSpacing / h.texelMm, 2.0);
        const GLint blurVarianceLocation = blurProgram ? glGetUniformLocation(blurProgram, "blurVariance") : -1;
        const GLint groupLocation = glGetUniformLocation(lightProgram, "lightGroupPlanes");
        std::vector<GLint> groupFirst;
        std::vector<GLsizei> groupCount;
        const std::uint64_t lightTexels = std::uint64_t(h.lightWidth) * std::uint64_t(h.lightHeight);
        DrawCounts counts;
        forEachProxyRange(planes, counts, [&](const ProxyGeometry& range, bool) {
            const int batches = int(range.planeOfBatch.size());
            counts.batches += batches;
            std::uint64_t blurred = 0;  // the blur's fragments, which the query counts and are no samples
            counts.fragments += gl::samplesPassed(fragmentQuery, [&] {
                for (int n = 0; n < batches; n += h.batchPlanes) {
                    const int end = std::min(batches, n + h.batchPlanes);
                    const GLint first = range.firstVertex[std::size_t(n)];
                    const GLsizei count = range.firstVertex[std::size_t(end)] - first;
                    target.bindForDrawing();
                    glBindVertexArray(vertexArray.id());
                    glUseProgram(eyeProgram);
                    glUniform1i(bufferPlaneLocation, range.planeOfBatch[std::size_t(n)]);
                    if (h.eyeFrontToBack)
                        glBlendFunc(GL_ONE_MINUS_DST_ALPHA, GL_ONE);
                    else
                        glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
                    glActiveTexture(GL_TEXTURE0 + kLightBufferUnit);
                    glBindTexture(GL_TEXTURE_2D, lightRead->colorTexture(0));
                    glDrawArrays(GL_TRIANGLES, first, count);
                    if (h.translucent) {
                        // Plane k spreads the scattered light by 2 k coneVariance texels^2 (slice_light_blur.frag).
                        double variance = 0.0;
                        for (int b = n; b < end; ++b)
                            variance += 2.0 * range.planeOfBatch[std::size_t(b)] * coneVariance;
                        lightWrite->bindForDrawing();
                        glDisable(GL_BLEND);
                        glUseProgram(blurProgram);
                        glUniform1f(blurVarianceLocation, float(variance));
                        glBindVertexArray(emptyVertexArray.id());
                        glDrawArrays(GL_TRIANGLES, 0, 3);
                        blurred += lightTexels;
                        glEnable(GL_BLEND);
                        // The batch's planes multiply their transmittance in, their opacity "under".
                        glBlendFuncSeparate(GL_ZERO, GL_SRC_COLOR, GL_ONE_MINUS_DST_ALPHA, GL_ONE);
                        std::swap(lightRead, lightWrite);
                    } else {
                        // The light's opacity accumulates "under", front to back from the light.
                        lightTarget.bindForDrawing();
                        glBlendFunc(GL_ONE_MINUS_DST_ALPHA, GL_ONE);
                    }
                    glBindVertexArray(vertexArray.id());
                    glUseProgram(lightProgram);
                    // Whole groups in one draw, the batch's odd plane (if any) on its own.
                    const int groups = (end - n) / h.lightGroupPlanes;
                    groupFirst.clear();
                    groupCount.clear();
                    for (int g = 0; g < groups; ++g) {
                        const std::size_t k = std::size_t(n + g * h.lightGroupPlanes);
                        groupFirst.push_back(range.firstVertex[k]);
                        groupCount.push_back(range.firstVertex[k + 1] - range.firstVertex[k]);
                    }
                    if (groups > 0) {
                        glUniform1f(groupLocation, float(h.lightGroupPlanes));
                        glMultiDrawArrays(GL_TRIANGLES, groupFirst.data(), groupCount.data(), groups);
                    }
                    if (const int rest = n + groups * h.lightGroupPlanes; rest < end) {
                        glUniform1f(groupLocation, 1.0f);
                        const GLint restFirst = range.firstVertex[std::size_t(rest)];
                        glDrawArrays(GL_TRIANGLES, restFirst, range.firstVertex[std::size_t(end)] - restFirst);
                    }
                }
            });
            counts.fragments -= blurred;
            return true;
        });
        counts.planesDrawn = counts.batches;
        glActiveTexture(GL_TEXTURE0 + kLightBufferUnit);
        glBindTexture(GL_TEXTURE_2D, 0);
        target.bindForDrawing();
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
        gl::setClipPlaneUniforms(q, scene);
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
    // Shadows: half-angle slicing, of the one light of a shaded scene.
    const bool halfAngle = settings.shadows && original.material.shade && settings.mode == CompositeMode::Composite;
    if (halfAngle && original.lights.size() != 1)
        throw UsageError("the slicing renderer shadows one light; this scene has " +
                         std::to_string(original.lights.size()));
    const Scene& scene = m.levels.sceneToDraw(
        original, camera, options_.preintegration && original.tfTable().gradientCount == 1 && !halfAngle, options_.bricking,
        options_.brickSize, m.resources);
    const double spacing = settings.stepMillimetres(scene);
    VS_CHECK_GT(spacing, 0.0);
    std::optional<HalfAngle> half;
    if (halfAngle) {
        const Light& light = scene.lights[0];
        const glm::dvec3 toLight =
            light.headlight ? glm::dmat3(camera.worldFromView()) * light.direction : light.direction;
        half = halfAngleFor(scene, camera, toLight, spacing, options_.lightBufferSize);
        half->translucent = settings.lighting.translucency > 0.0;
        // At least one plane a batch; the batch's extent along the light in voxels, as the step is given.
        half->batchPlanes = std::max(1, int(std::floor(options_.shadowBatchVoxels / settings.stepVoxels + 1e-6)));
        half->lightGroupPlanes = half->batchPlanes > 1 && 2.0 * settings.stepVoxels <= 0.25 + 1e-9 ? 2 : 1;
    }

    const auto uploadStart = Clock::now();
    const Frame frame = m.refreshResources(scene, spacing, options_, halfAngle);
    m.ensureTargets(settings.width, settings.height, options_.floatTarget);
    if (half) m.lightTarget.ensure(half->lightWidth, half->lightHeight, {GL_RGBA32F}, false, "RGBA32F light buffer");
    if (half && half->translucent)
        m.lightTargetNext.ensure(half->lightWidth, half->lightHeight, {GL_RGBA32F}, false, "RGBA32F light buffer");
    stats.addStage("upload", millisecondsSince(uploadStart));

    const auto proxyStart = Clock::now();
    const Planes planes = m.placePlanes(scene, camera, spacing, frame, options_, half ? &*half : nullptr);
    const double placeMs = millisecondsSince(proxyStart);

    const GLuint program = m.useSliceProgram(scene, camera, settings, frame, planes, half ? &*half : nullptr);
    const auto drawStart = Clock::now();
    const Impl::DrawCounts counts =
        half ? m.drawHalfAngle(program, m.useLightProgram(scene, frame, planes, *half), m.useLightBlurProgram(*half),
                               planes, *half)
             : m.drawPlanes(program, scene, camera, settings, planes, options_);
    gl::checkGlError("slicing a " + std::to_string(settings.width) + "x" + std::to_string(settings.height) + " image");
    // "proxy": placing the planes and cutting the polygons (done range by range while drawing), "slice" the rest.
    stats.addStage("proxy", placeMs + counts.proxyMs);
    stats.addStage("slice", millisecondsSince(drawStart) - counts.proxyMs);

    // --- Readback, composited over the background once, as FrontToBack::over does.
    const auto readStart = Clock::now();
    Image image = m.target.readImage(0);
    // A brick's pixels stay premultiplied, without background: the compositor's.
    if (!scene.brick())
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
    stats.extra["polygons"] = planes.vertexProxy ? double(counts.batches) : double(counts.polygons);
    stats.extra["vertex_proxy"] = planes.vertexProxy ? 1.0 : 0.0;
    stats.extra["vertices"] = double(counts.vertices);
    stats.extra["proxy_ranges"] = double(counts.ranges);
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
    stats.extra["half_angle"] = half ? 1.0 : 0.0;
    if (half) {
        stats.extra["half_angle_degrees"] = half->halfAngleDegrees;
        stats.extra["light_buffer_width"] = half->lightWidth;
        stats.extra["light_buffer_height"] = half->lightHeight;
        stats.extra["eye_front_to_back"] = half->eyeFrontToBack ? 1.0 : 0.0;
        stats.extra["light_batch_planes"] = half->batchPlanes;
        stats.extra["light_group_planes"] = half->lightGroupPlanes;
    }
    return image;
}

std::unique_ptr<SlicingRenderer> makeSlicingRenderer(gl::GlBackend backend, SlicingOptions options,
                                                     const gl::GlContextOptions& contextOptions) {
    return std::make_unique<SlicingRenderer>(gl::createContext(backend, contextOptions), options);
}

void slicing::testing::setProxyRangeVertices(std::size_t vertices) {
    rangeVertices = vertices > 0 ? vertices : kRangeVertices;
}

}  // namespace volscope
