// Half-angle slicing's eye pass (slice_shadow.glsl; Kniss et al. 2002, GPU Gems 2004 ch. 39.5.1): the sample where
// the pixel's ray meets the plane, classified as slice.frag classifies it, its light attenuated by what the light
// buffer says the planes already drawn (all on the light's side of this one) leave of it, and by this plane's own
// slab between the sample and them, as core's lightTransmittance attenuates it along a shadow ray. Blended front to
// back or back to front, whichever way the planes run for the eye (slicing_renderer.cpp). Under VS_TRANSLUCENCY the
// light buffer's rgb is the forward-scattered light's transmittance, lit as core's shadeForwardScattered lights it.
// Defines as slice.frag.

#include "camera_ray.glsl"
#include "sampling.glsl"
#include "gradient.glsl"
#include "classification.glsl"
#include "shading.glsl"
#include "compositing.glsl"
#include "classify_and_shade.glsl"
#include "slice_box.glsl"
#include "slice_shadow.glsl"

uniform mat4 lightTexFromIndex;  // the light buffer's texture coordinates (xy) of an index-space point
uniform sampler2D lightBuffer;
// The first plane the light buffer does not hold yet: the planes are drawn into the eye's image a batch at a time
// before the light buffer takes them in (slicing_renderer.cpp says why); the planes of the batch between this one and
// the buffer attenuate the light here through one sample of the volume between them.
uniform int lightBufferPlane;

flat in int planeIndex;
in vec3 indexPosition;
layout(location = 0) out vec4 fragColor;

void main() {
    fragColor = vec4(0.0);
    vec3 o, d, dirView;
    fragmentRay(o, d, dirView);
    vec3 toEye = -(worldFromViewAxes * dirView);
    float tEntry, tExit;
    if (!intersectBoxBranchless(o, d, perspective ? 0.0 : -3.0e38, tEntry, tExit)) return;
    float rate = dot(depthGradient, d);  // depth mm per ray mm
    float spacing = sliceSpacing / abs(rate);
    float tPlane = (sliceFront + (float(planeIndex) + 0.5) * sliceSpacing - dot(depthGradient, o) - depthOffset) / rate;
    if (tPlane < tEntry || tPlane > tExit) return;
    // The slab of one spacing around the plane, with the chord's ends added to the first and last plane (slice.frag).
    float start = tPlane - spacing < tEntry ? tEntry : tPlane - 0.5 * spacing;
    float end = tPlane + spacing > tExit ? tExit : tPlane + 0.5 * spacing;
    vec3 p = o + tPlane * d;
    VoxelBlock block = blockAt(p);
    if (!block.resident) return;
    float value = sampleVolumeIn(block, p);
    vec4 classified;
    vec3 gradient = vec3(0.0);
    bool haveGradient;
    if (!classifySample(value, p, classified, gradient, haveGradient)) return;
    float alpha = opacityCorrection(classified.a, end - start, unitDistance);
    vec4 light = texture(lightBuffer, (lightTexFromIndex * vec4(p, 1.0)).xy);
    // This plane's slab toward the light, with this sample's material; then the batch's planes between it and the
    // light buffer, with the material of one sample at their middle (the midpoint rule over that stretch of the ray).
    LightSlab slab = lightSlab(p, lightSpacing, float(planeIndex - lightBufferPlane));
    float own = slab.before;
    float between = max(slab.ahead - own, 0.0);
    float slabAlpha = opacityCorrection(classified.a, own, unitDistance);
    float transmittance = (1.0 - light.a) * (1.0 - slabAlpha);
    vec3 rgb = classified.rgb;
    vec3 scattered = light.rgb * indirectSegment(rgb, slabAlpha);
    if (between > 0.0) {
        vec3 q = p - (own + 0.5 * between) * lightTravel;
        VoxelBlock blockBetween = blockAt(q);
        vec4 classifiedBetween;
        vec3 gradientBetween = vec3(0.0);
        bool haveGradientBetween;
        if (blockBetween.resident && classifySample(sampleVolumeIn(blockBetween, q), q, classifiedBetween,
                                                    gradientBetween, haveGradientBetween)) {
            float alphaBetween = opacityCorrection(classifiedBetween.a, between, unitDistance);
            transmittance *= 1.0 - alphaBetween;
            scattered *= indirectSegment(classifiedBetween.rgb, alphaBetween);
        }
    }
#ifdef VS_SHADE
    if (!haveGradient) gradient = gradientAt(p);
#ifdef VS_TRANSLUCENCY
    rgb = shadeSampleTranslucent(rgb, gradient, toEye, transmittance, scattered);
#else
    rgb = shadeSampleLit(rgb, gradient, toEye, transmittance);
#endif
#endif
    fragColor = premultiply(rgb, alpha);
}
