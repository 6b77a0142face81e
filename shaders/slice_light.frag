// Half-angle slicing's light pass (slice_shadow.glsl; GPU Gems 2004 ch. 39.5.1): each plane, after it is drawn into
// the eye's image, is drawn into the light buffer, a float target seen from the light, where its opacity along the
// light's rays accumulates "under" (ONE_MINUS_DST_ALPHA, ONE): the buffer's alpha is then 1 - the light's
// transmittance through every plane drawn so far, with the same classification and opacity correction as the eye's
// samples (classifySample, opacityCorrection). Under VS_TRANSLUCENCY its rgb, which starts at 1, is the
// forward-scattered light's chromatic transmittance, I_i,k = blur_k(I_i,k-1) * T_i,k (Kniss, Premoze, Hansen & Ebert,
// Vis 2002, sec. 3; GPU Gems 2004 ch. 39.5): a batch of planes is blurred over Kniss et al.'s cone at once, from one
// light buffer into the other (slice_light_blur.frag), and its planes then multiply their indirectSegment
// (shading.glsl) into the blurred buffer by blending (ZERO, SRC_COLOR), the opacity "under" as without it.
// Defines as slice.frag.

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
// The planes of a group this plane stands for, itself and those after it: the light ray is sampled at the group's
// middle over the group's slab (the midpoint rule; slicing_renderer.cpp draws every lightGroupPlanes-th plane).
uniform float lightGroupPlanes;

void main() {
#ifdef VS_TRANSLUCENCY
    fragColor = vec4(1.0, 1.0, 1.0, 0.0);  // an invisible sample passes the light on as it came
#else
    fragColor = vec4(0.0);
#endif
    vec3 p = indexPosition + 0.5 * (lightGroupPlanes - 1.0) * lightSpacing * lightTravel;
    VoxelBlock block = blockAt(p);
    if (!block.resident) return;
    vec4 classified;
    vec3 gradient = vec3(0.0);
    bool haveGradient;
    if (!classifySample(sampleVolumeIn(block, p), p, classified, gradient, haveGradient)) return;
    LightSlab s = lightSlab(p, lightGroupPlanes * lightSpacing, 0.0);
    float slab = s.before + s.after;
    float alpha = opacityCorrection(classified.a, slab, unitDistance);
#ifdef VS_TRANSLUCENCY
    fragColor = vec4(indirectSegment(classified.rgb, alpha), alpha);
#else
    fragColor = vec4(0.0, 0.0, 0.0, alpha);
#endif
}
