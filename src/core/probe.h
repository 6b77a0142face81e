// Dual-domain probing (Kniss, Kindlmann & Hansen 2002, section 3.2): what the transfer function sees at a point of
// the volume. A click in a slice view probes a world point; a click in the 3D view probes along the camera ray
// through that pixel up to where the accumulated opacity reaches a threshold, so that the TF editor can mark the
// (value, |gradient|, f'') of what the user is looking at, and place a widget there.
//
// Both use core's sampling and classification exactly as the reference renderer does (VoxelGrid::sample, gradient,
// secondDerivative; Scene::tfTable().lookup with the third axis when the TF has one; placeSamples/sampleAt with
// RenderSettings::stepMillimetres; opacityCorrection; FrontToBack), so a probe's accumulated alpha along a pixel's
// ray is the reference image's alpha at that pixel.
#pragma once

#include <vector>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/render_settings.h"
#include "core/scene.h"

namespace volscope {

struct ProbeSample {
    glm::dvec3 world{0.0};
    glm::dvec3 index{0.0};      // index-space position (voxel centres at integers)
    bool insideVolume = false;  // within the volume box [-0.5, n - 0.5] (values clamp to the edge outside it)
    double value = 0.0;         // data units
    glm::dvec3 gradient{0.0};   // world units (data units per mm)
    double gradientMagnitude = 0.0;
    double secondDerivative = 0.0;  // f'' = g^T H g / |g|^2, data units per mm^2
    glm::dvec4 classified{0.0};     // TF colour (not premultiplied) and alpha per unitDistance, third axis included
};

// The sample at a world point (always computed; values clamp to the edge outside the volume).
ProbeSample probePoint(const Scene& scene, const glm::dvec3& world);

struct RayProbe {
    bool hitVolume = false;  // the ray meets the volume box (or its crop) with at least one sample
    // Samples from the ray's entry up to and including the one at which the accumulated alpha first reaches the
    // threshold (all of the ray's samples when it never does). t of each is samples[i].world's ray parameter.
    std::vector<ProbeSample> samples;
    std::vector<double> t;                 // ray parameter (world mm) of each sample
    std::vector<double> accumulatedAlpha;  // after compositing each sample
    bool reachedThreshold = false;
    // The sample to mark in the TF domain: where the threshold was reached; when it never is, the sample that
    // added the most opacity (the most visible one); -1 when no sample had any opacity.
    int surfaceIndex = -1;
    const ProbeSample* surface() const { return surfaceIndex >= 0 ? &samples[std::size_t(surfaceIndex)] : nullptr; }
};

// Probes the ray through the centre of pixel (x, y) (Camera::rayThroughPixel, so fractional pixels are allowed) of
// a settings.width x settings.height image, with the reference's sample placement at settings' step.
// alphaThreshold in (0, 1]: where the ray "turns opaque".
RayProbe probeRay(const Scene& scene, const Camera& camera, const RenderSettings& settings, double x, double y,
                  double alphaThreshold = 0.95);

}  // namespace volscope
