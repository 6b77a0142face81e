#include "render/gl/raymarch_renderer.h"

#include <chrono>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include <glad/gl.h>

#include "core/error.h"
#include "core/light_volume.h"
#include "core/preintegration.h"
#include "render/gl/gl_objects.h"
#include "render/gl/light_sweep.h"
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

static_assert(RaymarchOptions{}.gradientTextureMaxBytes == gl::kGradientTextureMaxBytes,
              "the ray-marcher's default is the layer's, which the slicer uses");
static_assert(RaymarchOptions{}.lightVolumeMaxVoxels == gl::kLightVolumeMaxVoxels,
              "the ray-marcher's default light grid cap is the sweep's");

// The light volume (shadows) is read from the unit after the volume resources' last.
constexpr GLint kLightVolumeUnit = gl::kPageTableUnit + 1;
constexpr GLint kLightIndirectUnit = kLightVolumeUnit + 1;  // its forward-scattered light (translucency)

// Per-fragment stats (the uvec4 at location 1 of raymarch.frag).
constexpr std::uint32_t kFlagTerminated = 1;

// What a frame samples, decided once from the options, the mode and the scene, and what had to be uploaded for it.
struct Frame {
    bool composite = true;
    gl::VolumeResources::SceneUploads uploaded;
    bool uploadedGradients = false;
    bool skipEmpty = false, preintegrated = false, useGradientTexture = false, useSecondDerivative = false;
    bool hardwareFiltering = false;
    double preintegrationMs = 0.0;  // when the table was rebuilt this frame
    std::size_t uploadedBricks = 0;
    bool shadows = false;
    // The light volume rides in the gradient texture's fourth channel (no near shadow ray, gradients from a texture):
    // a shadowed sample reads its light in the gradient's fetch instead of a fetch of its own.
    bool lightInGradient = false;
    double lightVolumeMs = -1.0;  // when the light volume was recomputed this frame
    bool translucent = false;     // shadows with translucency: the light volume carries the forward-scattered light
};

}  // namespace

struct RaymarchRenderer::Impl {
    std::unique_ptr<gl::GlContext> context;
    gl::VertexArray emptyVertexArray;
    gl::ProgramCache programs;
    gl::VolumeResources resources;
    gl::ResolutionLevels levels;
    gl::RenderTarget target;  // colour (RGBA32F) and per-ray counts (RGBA32UI)
    // Shadows' light volume and what it was computed for: recomputed when the volume, the TF, the light, the crop,
    // the clip planes or translucency change, never when only the camera does.
    // transmittance: R32F, or RGBA32F with the grid gradients (Frame::lightInGradient); indirect: the
    // forward-scattered light (Frame::translucent).
    gl::LightVolumeTextures light;
    struct LightKey {
        std::weak_ptr<const Volume> volume;
        std::uint64_t tfRevision = 0;
        glm::dvec3 toLight{0.0}, boxMin{0.0}, boxMax{0.0};
        std::vector<ClipPlane> clipPlanes;
        glm::ivec3 dims{0};
        bool inGradient = false, translucent = false;
    } lightKey;

    // The light volume for this frame's light, recomputed only when what it depends on changed; its ms when it was.
    // Swept on the GPU (light_sweep.h) where the context runs compute shaders, else by computeLightVolume on the CPU
    // at the volume's resolution and uploaded.
    double refreshLightVolume(const Scene& scene, const glm::dvec3& toLight, const glm::ivec3& dims, bool inGradient,
                              bool translucent, bool secondDerivative, bool hardwareFiltering) {
        glm::dvec3 boxMin, boxMax;
        scene.indexBox(boxMin, boxMax);
        const LightKey& k = lightKey;
        if (light.transmittance && k.volume.lock() == scene.sharedVolume() &&
            k.tfRevision == scene.transferFunctionRevision() && k.toLight == toLight && k.boxMin == boxMin &&
            k.boxMax == boxMax && k.clipPlanes == scene.clipPlanes && k.dims == dims && k.inGradient == inGradient &&
            k.translucent == translucent)
            return -1.0;
        const auto start = Clock::now();
        if (gl::canSweepLightVolume(programs)) {
            // In the gradient texture, the texture stays while the volume does: a sweep rewrites only its alpha.
            if (!inGradient || !k.inGradient || k.volume.lock() != scene.sharedVolume() || !light.transmittance) {
                light = {};  // its memory back before the new one is made
                if (inGradient) light.transmittance = gl::makeGradientsWithLight(scene.volume(), resources.format());
            }
            gl::sweepLightVolume(programs, resources, scene, toLight, dims, inGradient, translucent, secondDerivative,
                                 hardwareFiltering, light);
            glFinish();  // the sweep's time is the light stage's, not the draw's
        } else {
            light = {};
            const LightVolume cpu = computeLightVolume(scene, toLight, translucent);
            light.dims = cpu.dims;
            light.transmittance = inGradient
                                      ? gl::uploadGridGradientsWithLight(scene.volume(), resources.format(), cpu, true)
                                      : gl::uploadLightVolume(cpu);
            if (translucent) light.indirect = gl::uploadLightIndirect(cpu);
        }
        lightKey = {scene.sharedVolume(), scene.transferFunctionRevision(), toLight, boxMin, boxMax, scene.clipPlanes,
                    dims, inGradient, translucent};
        return millisecondsSince(start);
    }

    explicit Impl(std::unique_ptr<gl::GlContext> c)
        : context(std::move(c)), programs(gl::glslVersionFor(context->info())) {}
    // The GL objects go first, with their context current; the context (the first member) last.
    ~Impl() { context->makeCurrent(); }

    // Uploads only what changed.
    Frame refreshResources(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                           const RaymarchOptions& options) {
        Frame f;
        f.uploaded = resources.refreshScene(scene, options.bricking);
        const Volume& volume = scene.volume();
        const TfTable& table = scene.tfTable();
        gl::VolumeResources& r = resources;
        f.composite = settings.mode == CompositeMode::Composite;
        // A Scene brick takes the whole ray's samples one by one in its cells: no leaps, no intervals.
        const bool bricked = scene.brick().has_value();
        VS_CHECK(!bricked || (f.composite && !settings.earlyTermination && !settings.shadows));
        f.skipEmpty = f.composite && options.emptySpaceSkipping && !bricked;
        if (f.skipEmpty) {
            r.refreshOccupancy(volume, table, options.brickSize);
            r.refreshOccupancyTexture();
        }
        f.preintegrated = f.composite && options.preintegration && table.gradientCount == 1 && !bricked;
        if (r.bricked())
            f.uploadedBricks = r.refreshBricks(volume, table, !f.composite || f.preintegrated, options.brickSize);
        if (f.preintegrated) {
            const auto start = Clock::now();
            if (r.refreshPreintegration(table, settings.stepMillimetres(scene), options.preintegrationSize))
                f.preintegrationMs = millisecondsSince(start);
        }
        const bool needGradients = f.composite && (scene.material.shade || table.gradientCount > 1);
        // Bricked, gradients come from the pool (a gradient pool would be 6x the volume's bytes in RGB32F).
        f.useGradientTexture = needGradients && !r.bricked() &&
                               gl::gridGradientBytes(volume) <= options.gradientTextureMaxBytes;
        f.shadows = settings.shadows && f.composite && scene.material.shade;
        // The light grid: the volume's, or coarser for huge volumes (the CPU sweep's is always the volume's).
        const glm::ivec3 lightDims = gl::canSweepLightVolume(programs)
                                         ? gl::lightVolumeDims(volume.dims(), options.lightVolumeMaxVoxels)
                                         : volume.dims();
        f.lightInGradient = f.shadows && f.useGradientTexture && options.nearShadowVoxels == 0 &&
                            lightDims == volume.dims();
        f.translucent = f.shadows && settings.lighting.translucency > 0.0;
        // With the light in it, the gradient texture is the light volume's (refreshLightVolume).
        f.uploadedGradients = f.useGradientTexture && !f.lightInGradient && r.refreshGradients(volume);
        // The third axis: classify with f'' only in composite mode (the other modes classify at zero gradient).
        f.useSecondDerivative = f.composite && table.usesSecondDerivative();
        if (f.useSecondDerivative) r.refreshSecondDerivatives(volume);
        // Hardware filtering where asked for, or where it measures exact for every format this frame samples.
        f.hardwareFiltering = options.filtering == RaymarchOptions::Filtering::Hardware;
        if (options.filtering == RaymarchOptions::Filtering::Auto)
            f.hardwareFiltering = r.hardwareFilteringIsExact(f.useGradientTexture);
        r.setFiltering(f.hardwareFiltering);
        // Shadows: one light, shaded composite frames.
        if (f.shadows) {
            if (scene.lights.size() != 1)
                throw UsageError("the ray-marcher shadows one light; this scene has " +
                                 std::to_string(scene.lights.size()));
            f.lightVolumeMs = refreshLightVolume(scene, toLight(scene, camera), lightDims, f.lightInGradient,
                                                 f.translucent, f.useSecondDerivative, f.hardwareFiltering);
            if (f.lightInGradient) {
                glBindTexture(GL_TEXTURE_3D, light.transmittance.id());
                const GLint filter = f.hardwareFiltering ? GL_LINEAR : GL_NEAREST;  // as setFiltering's
                glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, filter);
                glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, filter);
            }
        }
        return f;
    }

    static glm::dvec3 toLight(const Scene& scene, const Camera& camera) {
        const Light& light = scene.lights[0];
        return glm::normalize(light.headlight ? glm::dmat3(camera.worldFromView()) * light.direction : light.direction);
    }

    // The program for this mode, in use, with the uniforms of the shared includes (volume_uniforms.h), then the
    // ray-marcher's own, and the samplers.
    GLuint useProgram(const Scene& scene, const Camera& camera, const RenderSettings& settings, const Frame& frame,
                      const RaymarchOptions& options) {
        const Volume& volume = scene.volume();
        const TfTable& table = scene.tfTable();
        const gl::VolumeResources& r = resources;
        const bool shade = frame.composite && scene.material.shade;
        std::vector<std::string> defines = {
            "VS_MODE " + std::to_string(settings.mode == CompositeMode::Composite ? 0
                                        : settings.mode == CompositeMode::Mip     ? 1
                                        : settings.mode == CompositeMode::MinIp   ? 2
                                                                                  : 3),
            "VS_MAX_LIGHTS " + std::to_string(std::max<std::size_t>(1, scene.lights.size()))};
        if (shade) defines.push_back("VS_SHADE");
        if (table.gradientCount > 1) defines.push_back("VS_TF_USES_GRADIENT");
        if (frame.useSecondDerivative) defines.push_back("VS_TF_USES_SECOND_DERIVATIVE");
        if (frame.skipEmpty) defines.push_back("VS_EMPTY_SPACE_SKIP");
        if (frame.composite && settings.earlyTermination) defines.push_back("VS_EARLY_TERMINATION");
        if (options.jitter) defines.push_back("VS_JITTER");
        if (frame.hardwareFiltering) defines.push_back("VS_HARDWARE_FILTERING");
        if (frame.useGradientTexture) defines.push_back("VS_GRADIENT_TEXTURE");
        if (frame.preintegrated) defines.push_back("VS_PREINTEGRATED");
        if (r.bricked()) defines.push_back("VS_BRICKED");
        if (frame.shadows) defines.push_back("VS_SHADOWS");
        if (frame.lightInGradient) defines.push_back("VS_LIGHT_IN_GRADIENT");
        if (frame.translucent) defines.push_back("VS_TRANSLUCENCY");
        const std::optional<SceneBrick>& brick = scene.brick();
        if (brick) defines.push_back("VS_SCENE_BRICK");
        const GLuint p = programs.get("fullscreen.vert", "raymarch.frag", defines).id();
        glUseProgram(p);

        // A brick's rays are the whole volume's, in its index space (Scene::indexBox is the whole box then).
        gl::setCameraRayUniforms(p, camera, brick ? brick->whole : volume.geometry(), settings.width, settings.height);
        gl::setVolumeUniforms(p, volume, r.format());
        gl::setTfUniforms(p, table, r.format());
        if (shade) gl::setShadingUniforms(p, scene, r.format(), camera.worldFromView(), settings.lighting);
        const gl::Uniforms u(p);
        glm::dvec3 boxMin, boxMax;
        scene.indexBox(boxMin, boxMax);
        u.setVec3("boxMin", boxMin);
        u.setVec3("boxMax", boxMax);
        gl::setClipPlaneUniforms(p, scene);
        if (brick) {  // the brick's cells, within the box (finite for the float uniforms)
            u.setVec3("ownMin", glm::max(brick->ownMin, boxMin - 1.0));
            u.setVec3("ownMax", glm::min(brick->ownMax, boxMax + 1.0));
            u.setVec3("brickFirst", glm::dvec3(brick->first));
        }
        const double step = settings.stepMillimetres(scene);
        VS_CHECK_GT(step, 0.0);
        u.setFloat("stepMm", step);
        u.setFloat("unitDistance", scene.unitDistance());
        u.setVec3("background", brick ? glm::dvec3(0.0) : scene.background);  // a brick's missed rays: nothing
        u.setFloat("terminationAlpha", settings.terminationAlpha);
        u.setUint("jitterSeed", std::uint32_t(settings.seed ^ (settings.seed >> 32)));
        if (frame.skipEmpty) {
            u.setIvec3("brickCount", r.bricks().count);
            u.setFloat("brickSize", r.bricks().brickSize);
        }
        if (r.bricked()) r.setBrickUniforms(p);
        if (frame.preintegrated) {
            gl::setPreintegrationUniforms(p, r.preintegrationTable(), r.format());
            u.setFloat("preintegrationLength", r.preintegrationTable().segmentLength);
        }
        r.bindSamplers(p, {.occupancy = frame.skipEmpty,
                           .gradients = frame.useGradientTexture,
                           .preintegration = frame.preintegrated,
                           .secondDerivative = frame.useSecondDerivative});
        if (frame.shadows) {
            // The short shadow ray: kNearShadowVoxels of the smallest spacing in steps of a quarter voxel.
            const double nearStepMm = 0.25 * volume.geometry().smallestSpacing();
            const glm::dvec3 toLightIndex =
                glm::dmat3(volume.geometry().indexFromWorld()) * toLight(scene, camera);
            u.setVec3("lightNearStep", toLightIndex * nearStepMm);
            u.setFloat("lightNearStepMm", nearStepMm);
            u.setInt("lightNearSteps", int(4 * options.nearShadowVoxels));
            u.setInt("lightVolume", kLightVolumeUnit);
            glActiveTexture(GL_TEXTURE0 + (frame.lightInGradient ? gl::kGradientUnit : kLightVolumeUnit));
            glBindTexture(GL_TEXTURE_3D, light.transmittance.id());
            if (frame.translucent) {
                u.setInt("lightIndirect", kLightIndirectUnit);
                glActiveTexture(GL_TEXTURE0 + kLightIndirectUnit);
                glBindTexture(GL_TEXTURE_3D, light.indirect.id());
            }
            glActiveTexture(GL_TEXTURE0);
        }
        return p;
    }
};

RaymarchRenderer::RaymarchRenderer(std::unique_ptr<gl::GlContext> context, RaymarchOptions options)
    : options_(options) {
    VS_CHECK(context != nullptr);
    context->makeCurrent();
    impl_ = std::make_unique<Impl>(std::move(context));
    impl_->emptyVertexArray = gl::makeVertexArray();
}

RaymarchRenderer::~RaymarchRenderer() = default;

const gl::GlContextInfo& RaymarchRenderer::contextInfo() const { return impl_->context->info(); }

Image RaymarchRenderer::render(const Scene& original, const Camera& camera, const RenderSettings& settings,
                               RenderStats& stats) {
    VS_CHECK_GT(settings.width, 0);
    VS_CHECK_GT(settings.height, 0);
    VS_CHECK_GT(options_.brickSize, 0);
    Impl& m = *impl_;
    m.context->makeCurrent();
    gl::StateGuard guard;

    const auto uploadStart = Clock::now();
    // The original, or its reduced-resolution stand-in where the bricks the frame needs do not fit the budget.
    const bool allBricks = settings.mode != CompositeMode::Composite ||
                           (options_.preintegration && original.tfTable().gradientCount == 1);
    const Scene& scene = m.levels.sceneToDraw(original, camera, allBricks, options_.bricking, options_.brickSize, m.resources);
    const Frame frame = m.refreshResources(scene, camera, settings, options_);
    m.target.ensure(settings.width, settings.height, {GL_RGBA32F, GL_RGBA32UI}, false,
                    "RGBA32F + RGBA32UI render target");
    stats.addStage("upload", millisecondsSince(uploadStart) - std::max(0.0, frame.lightVolumeMs));
    if (frame.lightVolumeMs >= 0.0) stats.addStage("light", frame.lightVolumeMs);
    m.useProgram(scene, camera, settings, frame, options_);

    // --- The pass: one triangle over the viewport into the float target and the stats target.
    const auto drawStart = Clock::now();
    m.target.bindForDrawing();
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
    Image image = m.target.readImage(0);
    const std::vector<std::uint32_t> counts = m.target.readUnsigned(1);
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
    stats.extra["bricks"] = frame.skipEmpty ? double(m.resources.bricks().brickCount()) : 0.0;
    stats.extra["bricks_empty"] = frame.skipEmpty ? double(m.resources.emptyBricks()) : 0.0;
    stats.extra["uploaded_volume"] = frame.uploaded.volume ? 1.0 : 0.0;
    stats.extra["uploaded_tf"] = frame.uploaded.tf ? 1.0 : 0.0;
    stats.extra["uploaded_gradients"] = frame.uploadedGradients ? 1.0 : 0.0;
    stats.extra["gradient_texture"] = frame.useGradientTexture ? 1.0 : 0.0;
    stats.extra["light_in_gradient"] = frame.lightInGradient ? 1.0 : 0.0;
    stats.extra["second_derivative"] = frame.useSecondDerivative ? 1.0 : 0.0;
    stats.extra["hardware_filtering"] = frame.hardwareFiltering ? 1.0 : 0.0;
    stats.extra["samples_per_pixel"] = double(taken) / (double(settings.width) * settings.height);
    stats.extra["preintegrated"] = frame.preintegrated ? 1.0 : 0.0;
    stats.extra["preintegration_ms"] = frame.preintegrationMs;
    gl::addBrickStats(m.resources, frame.uploadedBricks, stats.extra);
    stats.extra["reduced_resolution"] = m.levels.level();
    stats.extra["shadows"] = frame.shadows ? 1.0 : 0.0;
    stats.extra["light_volume_recomputed"] = frame.lightVolumeMs >= 0.0 ? 1.0 : 0.0;
    stats.extra["light_volume_gpu"] = frame.shadows && gl::canSweepLightVolume(m.programs) ? 1.0 : 0.0;
    stats.extra["light_volume_voxels"] = frame.shadows ? double(m.light.dims.x) * m.light.dims.y * m.light.dims.z : 0.0;
    return image;
}

LightVolume raymarch::testing::lightVolumeOf(RaymarchRenderer& renderer) {
    RaymarchRenderer::Impl& m = *renderer.impl_;
    VS_CHECK(m.light.transmittance);  // was a shadowed frame drawn?
    m.context->makeCurrent();
    gl::StateGuard guard;
    return gl::readLightVolume(m.light, m.lightKey.inGradient);
}

std::unique_ptr<RaymarchRenderer> makeRaymarchRenderer(gl::GlBackend backend, RaymarchOptions options,
                                                       const gl::GlContextOptions& contextOptions) {
    return std::make_unique<RaymarchRenderer>(gl::createContext(backend, contextOptions), options);
}

}  // namespace volscope
