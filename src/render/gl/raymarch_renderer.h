// The GLSL ray-marcher: the reference's per-pixel algorithm (src/render/reference/reference_renderer.h) on the GPU,
// one fragment per ray (shaders/raymarch.frag), with the skips that make it interactive:
// - early ray termination (RenderSettings::earlyTermination / terminationAlpha);
// - empty-space skipping over a brick grid (brick_grid.h) whose occupancy under the current TF is recomputed only
//   when the TF's revision changes; rays leap over empty bricks without moving the sample lattice, so the image
//   equals the unskipped one;
// - optional seeded jitter of the lattice against wood-grain (off by default: it moves the samples, so images no
//   longer compare sample for sample with the reference).
// Shadows (RenderSettings::shadows, one light, shaded composite frames, one texture or bricked): each sample's light is
// attenuated by a short shadow ray (RaymarchOptions::nearShadowVoxels) and then by a light volume, the light's
// transmittance at every voxel (core/light_volume.h, Behrens & Ratering 1998), swept on the GPU slice by slice into an
// R32F texture (gl/light_sweep.h; on the CPU by computeLightVolume where the context has no compute shaders), its grid
// capped for huge volumes (RaymarchOptions::lightVolumeMaxVoxels), computed again only when the volume, the TF, the
// light, the crop, the clip planes or translucency change, never on a camera move (stage "light", extra
// light_volume_recomputed). With gradients from a texture and no near shadow ray (the defaults), the light volume is
// that texture's fourth channel (RGBA32F), so that a shadowed sample reads its light in the gradient's fetch (extra
// light_in_gradient; docs/BENCHMARKS.md, "Lighting"). With translucency (Lighting::translucency > 0) the same sweep
// carries the forward-scattered light, blurred over Kniss et al.'s cone slice by slice, into an RGBA32F texture beside
// it.
// The volume texture is uploaded once per volume and the TF texture once per TF revision (the GL resources both GL
// renderers share, volume_resources.h); a camera move uploads nothing.
//
// Stats: stages "upload" (what had to be uploaded this frame), "raymarch" (draw to completion), "readback";
// raysCast (rays with at least one sample), samplesTaken (volume samples, gradients not counted), samplesSkipped
// (skipped in empty bricks + left after early termination); extra: samples_skipped_empty,
// samples_skipped_termination, rays_terminated_early, bricks, bricks_empty, uploaded_volume, uploaded_tf,
// uploaded_gradients, gradient_texture (1 when gradients came from the gradient texture), hardware_filtering (1 when
// the texture unit interpolated), samples_per_pixel, preintegrated, preintegration_ms (table rebuilt this frame);
// the bricking's (volume_resources.h, addBrickStats) and reduced_resolution (the pyramid level drawn, 0: full).
//
// Volumes past the 3D-texture limit or the GPU-memory budget are bricked (gl/brick_pool.h) and, where their
// visible bricks do not fit the budget, drawn from a coarser level (gl/volume_resources.h, ResolutionLevels).
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "core/light_volume.h"
#include "render/gl/brick_pool.h"
#include "render/gl/gl_context.h"
#include "render/renderer.h"

namespace volscope {

// The ray-marcher's own knobs (RenderSettings carries the ones every renderer shares: mode, step, early termination
// and its threshold, seed).
struct RaymarchOptions {
    bool emptySpaceSkipping = true;
    // Shadows (RenderSettings::shadows): voxels of the short shadow ray each sample casts before the light volume
    // (core/light_volume.h) takes over (raymarch.frag, lightTransmittanceAt). 0, the light volume alone, meets the
    // error target on the CT head at the least cost; more voxels lower the error most on hard-edged surfaces, at a
    // cost per frame (docs/BENCHMARKS.md, "Shadows").
    int nearShadowVoxels = 0;
    // The light volume's grid: the volume's, or for volumes of more voxels than this, coarser by the same factor
    // along each axis (gl/light_sweep.h; the CPU sweep, for contexts without compute shaders, is never capped).
    std::size_t lightVolumeMaxVoxels = std::size_t(1) << 24;
    int brickSize = 8;  // voxels per brick edge
    bool jitter = false;  // seeded by RenderSettings::seed
    // How samples are interpolated (volume: trilinear, TF: bilinear):
    // - Exact: by hand from texelFetch, exactly as VoxelGrid::sample and TfTable::lookup do;
    // - Hardware: by the texture unit (fewer instructions; GPUs quantise the weights, NVIDIA to 8 fractional bits);
    // - Auto: Hardware where this context's filtering of the formats in use measures exact (filtering_probe.h;
    //   llvmpipe's is for R16, R16_SNORM and the float formats, not for R8), Exact otherwise.
    enum class Filtering { Auto, Exact, Hardware };
    Filtering filtering = Filtering::Auto;
    // Gradients from a precomputed texture of the grid's central differences (8 fetches instead of 48, the same
    // values: see shaders/gradient.glsl), made once per volume when it needs at most this many bytes (12 per
    // voxel: 85 MiB for a 256x256x108 CT); larger volumes, or 0 here, compute gradients from the volume texture.
    std::size_t gradientTextureMaxBytes = std::size_t(512) << 20;
    // Pre-integrated classification (core/preintegration.h) of each sample's interval, composite mode with a 1D TF
    // only (ignored otherwise; stats extra "preintegrated" says which); the table is rebuilt only when the TF
    // revision, the step or the size changes.
    bool preintegration = false;
    int preintegrationSize = 256;
    // A volume past the 3D-texture limit or the GPU-memory budget goes into a brick pool (gl/brick_pool.h).
    gl::BrickingOptions bricking;
};

class RaymarchRenderer;
// Internal, for tests: the light volume the last shadowed frame read, back from its textures (the GPU sweep's or the
// CPU one's upload), at the light grid's dims.
namespace raymarch::testing {
LightVolume lightVolumeOf(RaymarchRenderer& renderer);
}  // namespace raymarch::testing

class RaymarchRenderer final : public Renderer {
public:
    // Takes the context it draws with; every GL object it makes dies before the context does.
    explicit RaymarchRenderer(std::unique_ptr<gl::GlContext> context, RaymarchOptions options = {});
    ~RaymarchRenderer() override;

    std::string_view name() const override { return "raymarch"; }
    // Throws gl::GlResourceError (exit code NoGl) when GL runs out of memory, UsageError when --gpu-memory holds no
    // brick (a volume past the texture limit or the budget is bricked, gl/brick_pool.h, not refused).
    Image render(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats& stats) override;

    const gl::GlContextInfo& contextInfo() const;
    std::string contextDescription() const { return contextInfo().describe(); }
    std::string describe() const override { return "raymarch on " + contextDescription(); }
    RaymarchOptions& options() { return options_; }
    const RaymarchOptions& options() const { return options_; }

private:
    friend LightVolume raymarch::testing::lightVolumeOf(RaymarchRenderer& renderer);
    struct Impl;
    std::unique_ptr<Impl> impl_;
    RaymarchOptions options_;
};

// Makes the context (createContext(backend)) and the renderer. Throws GlUnavailable when no context can be made.
std::unique_ptr<RaymarchRenderer> makeRaymarchRenderer(gl::GlBackend backend = gl::GlBackend::Auto,
                                                       RaymarchOptions options = {},
                                                       const gl::GlContextOptions& contextOptions = {});

}  // namespace volscope
