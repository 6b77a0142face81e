// The light's transmittance at every voxel, for renderers that look shadows up instead of casting a shadow ray per
// sample (the GL ray-marcher): Behrens & Ratering, "Adding Shadows to a Texture-Based Volume Renderer", IEEE VolVis
// 1998. The grid is swept slice by slice along the light's principal axis (the index axis its direction of travel
// follows most), away from the light: a voxel's transmittance is that of the point one slice nearer the light
// (bilinear on the previous slice; 1 where that point is outside the box: the light came in through a side), times
// the transmittance over the segment between them, sampled kLightVolumeSubsteps times and classified and opacity
// corrected as core/classify_and_shade.h's lightTransmittance does for a shadow ray. Only the crop box
// (Scene::indexBox) casts shadows, as for the reference's shadow rays.
// With the forward-scattered light (translucency: Kniss et al. 2003, core/optics.h), each voxel also carries its
// chromatic transmittance: the previous slice's, blurred over the cone (the slice's variance grows as the slicer's
// light buffer's does, shaders/slice_light.frag's coneBlur, so that the light's spread is d tan(theta) after d mm),
// times the segment's indirectSegment per substep. The cone's section is taken in the slice's plane, not across the
// light (their difference is the cosine of the light's angle to the principal axis, at least 1/sqrt(3)).
// The GL ray-marcher sweeps the same light volume on the GPU: shaders/light_sweep.comp mirrors computeLightVolume and
// blurAxis (src/render/gl/light_sweep.h), and gl_test holds the two against each other; this is the definition.
#pragma once

#include <vector>

#include <glm/glm.hpp>

#include "core/scene.h"

namespace volscope {

// Samples per slice-to-slice segment: a segment is 1 to sqrt(3) voxels long, and at 4 samples a voxel the light
// volume's error against the reference's shadow rays on the CT head is below the ray-marcher's own
// (docs/BENCHMARKS.md, "Shadows").
inline constexpr int kLightVolumeSubsteps = 4;

struct LightVolume {
    glm::ivec3 dims{0};
    std::vector<float> transmittance;  // at the volume's voxel centres, x fastest
    std::vector<glm::vec3> indirect;   // the forward-scattered light's, likewise (only when asked for)
};

// The sweep's slicing for light travelling `travel` grid index units per mm: the principal axis a (the index axis the
// travel follows most) and the slice's axes u, v after it; one slice toward the light, `back` (grid units, +-1
// along a), segmentMm long; whether the sweep goes up a. Shared by the CPU sweep and the GPU one (gl/light_sweep.h).
struct LightSweepAxes {
    int a = 0, u = 1, v = 2;
    glm::dvec3 back{0.0};
    double segmentMm = 0.0;
    bool increasing = true;
};
LightSweepAxes lightSweepAxes(const glm::dvec3& travel);

// The cone's blur of one slice's forward-scattered light along one of its axes (Kniss et al. 2003): the 3-tap kernel
// [w/2, 1 - w, w/2] at offsets +-h voxels, h = max(1, sqrt(variance)) = h0 + f and w = variance / h^2, whose
// variance is `varianceVoxels` voxels^2; a fractional h reads linearly between voxels. Shared by both sweeps.
struct ConeBlurKernel {
    int h0 = 1;
    double f = 0.0, w = 0.0;
};
ConeBlurKernel coneBlurKernel(double varianceVoxels);
// The variance the cone adds, mm^2 along each of a slice's axes, from sweep step `step` to the next: the cone's at
// d = (step + 3/2) segments from the box's face less this one's, tan^2(theta) 2 (step + 1) segment^2 over the disc,
// half of it along each axis.
double coneBlurVarianceMm2(int step, double segmentMm);

// toLight: unit, world space, toward the light. forwardScattered: fill `indirect` too; transmittance is the same
// either way, bit for bit.
LightVolume computeLightVolume(const Scene& scene, const glm::dvec3& toLight, bool forwardScattered = false);

}  // namespace volscope
