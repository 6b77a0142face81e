// Half-angle slicing's light pass (slice_shadow.glsl; GPU Gems 2004 ch. 39.5.1): each plane, after it is drawn into
// the eye's image, is drawn into the light buffer, a float target seen from the light, where its opacity along the
// light's rays accumulates "under" (ONE_MINUS_DST_ALPHA, ONE): the buffer's alpha is then 1 - the light's
// transmittance through every plane drawn so far, with the same classification and opacity correction as the eye's
// samples (classifySample, opacityCorrection). Defines as slice.frag.

#include "sampling.glsl"
#include "gradient.glsl"
#include "classification.glsl"
#include "shading.glsl"
#include "compositing.glsl"
#include "classify_and_shade.glsl"
#include "slice_box.glsl"
#include "slice_shadow.glsl"

flat in int planeIndex;
in vec3 indexPosition;
layout(location = 0) out vec4 fragColor;

void main() {
    fragColor = vec4(0.0);
    vec3 p = indexPosition;
    VoxelBlock block = blockAt(p);
    if (!block.resident) return;
    vec4 classified;
    vec3 gradient = vec3(0.0);
    bool haveGradient;
    if (!classifySample(sampleVolumeIn(block, p), p, classified, gradient, haveGradient)) return;
    float slab = lightSlabBefore(p) + lightSlabAfter(p);
    fragColor = vec4(0.0, 0.0, 0.0, opacityCorrection(classified.a, slab, unitDistance));
}
