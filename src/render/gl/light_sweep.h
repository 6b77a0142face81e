// The ray-marcher's light volume (core/light_volume.h, Behrens & Ratering 1998) swept on the GPU: one compute dispatch
// per slice along the light's principal axis, away from the light (shaders/light_sweep.comp), each reading the slice
// before and sampling the volume through the shared resources (one texture or the brick pool's page table), with the
// crop box and clip planes; with translucency, the forward-scattered light and two more dispatches per slice for the
// cone's blur. computeLightVolume on the CPU is the definition it mirrors (held against it in gl_test).
// Needs compute shaders (GL 4.3; canSweepLightVolume); the ray-marcher sweeps on the CPU where they are missing.
#pragma once

#include <cstddef>

#include <glm/glm.hpp>

#include "core/light_volume.h"
#include "core/scene.h"
#include "render/gl/gl_context.h"
#include "render/gl/gl_objects.h"
#include "render/gl/program_cache.h"
#include "render/gl/volume_resources.h"

namespace volscope::gl {

// The light grid of huge volumes is coarser than the volume (a 512x512x864 CT would otherwise take 864 MiB of R32F on
// top of its pool): at most about this many voxels, 64 MiB of R32F (docs/BENCHMARKS.md, "GPU light sweep", for the
// error this costs).
inline constexpr std::size_t kLightVolumeMaxVoxels = std::size_t(1) << 24;

// The volume's dims where it has at most maxVoxels voxels, else each reduced by the same factor (rounded up) so that
// the grid has at most maxVoxels.
glm::ivec3 lightVolumeDims(const glm::ivec3& volumeDims, std::size_t maxVoxels = kLightVolumeMaxVoxels);

// Whether this context runs compute shaders (a 4.5 context, the GLSL ProgramCache compiles for).
bool canSweepLightVolume(const ProgramCache& programs);

struct LightVolumeTextures {
    glm::ivec3 dims{0};  // the light grid's
    // R32F at `dims`; with inGradient, the gradient texture (uploadGridGradientsWithLight) with the light in alpha.
    Texture transmittance;
    Texture indirect;  // RGBA32F, rgb the forward-scattered light (translucent only)
};

// The gradient texture with a whole light in its alpha, for sweepLightVolume's inGradient: made once per volume, the
// sweep rewrites only its alpha.
Texture makeGradientsWithLight(const Volume& volume, const VolumeTextureFormat& format);

// Sweeps the light volume of `scene` for unit world-space `toLight` into `light`: its transmittance is made here at
// `dims` (R32F), or with inGradient is makeGradientsWithLight's texture already (dims the volume's, unbricked); its
// indirect is made here when translucent, else dropped. The resources must hold the scene's volume and TF (and its
// f'' when the TF uses it). hardwareFiltering: sample the volume and the TF through the texture unit, as the frame
// does where that measures exact (VolumeResources::hardwareFilteringIsExact). Leaves image units unbound; the program and texture bindings are the caller's StateGuard's.
void sweepLightVolume(ProgramCache& programs, const VolumeResources& resources, const Scene& scene,
                      const glm::dvec3& toLight, const glm::ivec3& dims, bool inGradient, bool translucent,
                      bool secondDerivative, bool hardwareFiltering, LightVolumeTextures& light);

// The textures read back (tests): transmittance from the red channel, or the alpha with inGradient; indirect when
// there is one.
LightVolume readLightVolume(const LightVolumeTextures& light, bool inGradient);

}  // namespace volscope::gl
