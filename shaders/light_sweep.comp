// The ray-marcher's light volume swept on the GPU (src/render/gl/light_sweep.h): mirrors computeLightVolume
// (core/light_volume.cpp; Behrens & Ratering, "Adding Shadows to a Texture-Based Volume Renderer", VolVis 1998),
// which stays the definition and a test's reference. One dispatch per slice along the light's principal axis, away
// from the light, one invocation per voxel of the slice: its transmittance is the previous slice's (bilinear, 1 outside
// the slice's sides) at the point one slice toward the light, times that of the segment between them, sampled
// kLightVolumeSubsteps times through sampling.glsl (the page table when bricked) and classified and opacity corrected
// as the view ray's samples are (classify_and_shade.glsl). Positions are the light grid's, which may be coarser than
// the volume's (lightScale volume voxels per light voxel, light_sweep.h's cap); samples are taken in the volume's
// index space. Defines:
//   VS_LIGHT_SWEEP_BLUR   instead, one axis of the cone's blur over a slice (core/light_volume.cpp's blurAxis)
//   VS_LIGHT_IN_GRADIENT  the transmittance is the alpha of the RGBA32F gradient texture (gradient.glsl), its rgb kept
//   VS_TRANSLUCENCY       the forward-scattered light too (Kniss et al. 2003, core/optics.h), RGBA32F beside it
// and the classification's and sampling's (VS_TF_USES_GRADIENT, VS_TF_USES_SECOND_DERIVATIVE, VS_BRICKED,
// VS_HARDWARE_FILTERING) as raymarch.frag's.

layout(local_size_x = 8, local_size_y = 8) in;

#ifdef VS_LIGHT_SWEEP_BLUR
// blurAxis for one slice, from `source` into `destination` (both dims[u] x dims[v]): the 3-tap kernel
// [w/2, 1 - w, w/2] at offsets +-h, h = h0 + f read linearly between texels; beyond the slice's sides the light is
// whole (1). h0, f and w are coneBlurKernel's (core/light_volume.h), computed once in double, as the CPU sweep's.
layout(binding = 3, rgba32f) uniform readonly image2D source;
layout(binding = 4, rgba32f) uniform writeonly image2D destination;
uniform ivec2 sliceDims;
uniform ivec2 blurStep;  // (1, 0) along u, (0, 1) along v
uniform int blurH0;
uniform float blurF, blurW;

int idot(ivec2 a, ivec2 b) { return a.x * b.x + a.y * b.y; }  // GLSL's dot is for floats

vec3 at(ivec2 ij, int i) {
    int n = idot(sliceDims, blurStep);
    return i < 0 || i >= n ? vec3(1.0) : imageLoad(source, ij + (i - idot(ij, blurStep)) * blurStep).rgb;
}

void main() {
    ivec2 ij = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(ij, sliceDims))) return;
    int i = idot(ij, blurStep);
    vec3 plus = (1.0 - blurF) * at(ij, i + blurH0) + blurF * at(ij, i + blurH0 + 1);
    vec3 minus = (1.0 - blurF) * at(ij, i - blurH0) + blurF * at(ij, i - blurH0 - 1);
    imageStore(destination, ij, vec4((1.0 - blurW) * at(ij, i) + 0.5 * blurW * (plus + minus), 1.0));
}

#else
#include "sampling.glsl"
#include "gradient.glsl"
#include "classification.glsl"
#include "shading.glsl"
#include "compositing.glsl"
#include "classify_and_shade.glsl"

const int kLightVolumeSubsteps = 4;                // core/light_volume.h
const float kShadowTransmittanceCutoff = 1.0e-6;  // core/classify_and_shade.h

uniform vec3 boxMin;  // Scene::rayRegion's box, volume index space
uniform vec3 boxMax;
uniform ivec3 axisA, axisU, axisV;  // the principal axis and the slice's two, unit index vectors
uniform ivec2 sliceDims;            // the light grid's dims along u and v
uniform int slice;                  // this slice's index along a
uniform int previousSlice;          // the one before it, toward the light
uniform int sweepStep;              // how many slices were swept before it (0: the first, lit through the face)
uniform vec3 back;                  // one slice toward the light, light-grid units
uniform float segmentMm;            // its length
uniform vec3 lightScale;            // volume voxels per light voxel, per axis

#ifdef VS_LIGHT_IN_GRADIENT
layout(binding = 0, rgba32f) uniform coherent image3D transmittanceImage;
float storedTransmittance(ivec3 q) { return imageLoad(transmittanceImage, q).a; }
void storeTransmittance(ivec3 q, float t) {
    imageStore(transmittanceImage, q, vec4(imageLoad(transmittanceImage, q).rgb, t));
}
#else
layout(binding = 0, r32f) uniform coherent image3D transmittanceImage;
float storedTransmittance(ivec3 q) { return imageLoad(transmittanceImage, q).r; }
void storeTransmittance(ivec3 q, float t) { imageStore(transmittanceImage, q, vec4(t)); }
#endif
#ifdef VS_TRANSLUCENCY
layout(binding = 1, rgba32f) writeonly uniform image3D indirectImage;
layout(binding = 2, rgba32f) uniform image2D sliceImage;    // this slice's forward-scattered light, for the blur
layout(binding = 3, rgba32f) readonly uniform image2D blurredImage;  // the previous slice's, blurred over the cone
#endif

float along(ivec3 axis, vec3 p) { return dot(vec3(axis), p); }  // p's coordinate on a unit axis

bool insideBox(vec3 x) {
    return all(greaterThanEqual(x, boxMin)) && all(lessThanEqual(x, boxMax)) && inHalfSpaces(x);
}

// computeLightVolume's `previous`: the bilinear footprint of p on the previous slice, clamped as it clamps; false
// outside the slice's sides (the light is whole there).
bool footprint(vec3 p, out ivec2 i0, out ivec2 i1, out vec2 f) {
    vec2 uv = vec2(along(axisU, p), along(axisV, p));
    if (any(lessThan(uv, vec2(-0.5))) || any(greaterThan(uv, vec2(sliceDims) - 0.5))) return false;
    vec2 x = clamp(uv, vec2(0.0), vec2(sliceDims - 1));
    i0 = min(ivec2(x), max(sliceDims - 2, ivec2(0)));
    i1 = min(i0 + 1, sliceDims - 1);
    f = x - vec2(i0);
    return true;
}

ivec3 voxel(int a, ivec2 uv) { return a * axisA + uv.x * axisU + uv.y * axisV; }

float previousTransmittance(int previousSlice, vec3 p) {
    ivec2 i0, i1;
    vec2 f;
    if (!footprint(p, i0, i1, f)) return 1.0;
    float t00 = storedTransmittance(voxel(previousSlice, i0)), t10 = storedTransmittance(voxel(previousSlice, ivec2(i1.x, i0.y)));
    float t01 = storedTransmittance(voxel(previousSlice, ivec2(i0.x, i1.y))), t11 = storedTransmittance(voxel(previousSlice, i1));
    return (1.0 - f.y) * ((1.0 - f.x) * t00 + f.x * t10) + f.y * ((1.0 - f.x) * t01 + f.x * t11);
}

#ifdef VS_TRANSLUCENCY
vec3 previousIndirect(vec3 p) {
    ivec2 i0, i1;
    vec2 f;
    if (!footprint(p, i0, i1, f)) return vec3(1.0);
    vec3 t00 = imageLoad(blurredImage, i0).rgb, t10 = imageLoad(blurredImage, ivec2(i1.x, i0.y)).rgb;
    vec3 t01 = imageLoad(blurredImage, ivec2(i0.x, i1.y)).rgb, t11 = imageLoad(blurredImage, i1).rgb;
    return (1.0 - f.y) * ((1.0 - f.x) * t00 + f.x * t10) + f.y * ((1.0 - f.x) * t01 + f.x * t11);
}
#endif

void main() {
    ivec2 ij = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(ij, sliceDims))) return;
    ivec3 q = voxel(slice, ij);
    vec3 p = vec3(q);
    // The first slice's segment reaches back to the box's face, half a voxel along a.
    float reach = sweepStep == 0 ? 0.5 : 1.0;
    float t = sweepStep == 0 ? 1.0 : previousTransmittance(previousSlice, p + back);
    vec3 scattered = vec3(1.0);
#ifdef VS_TRANSLUCENCY
    if (sweepStep > 0) scattered = previousIndirect(p + back);
#endif
    float segmentLength = reach * segmentMm / float(kLightVolumeSubsteps);
    for (int m = 0; m < kLightVolumeSubsteps; ++m) {
        bool lit = t > kShadowTransmittanceCutoff;
#ifdef VS_TRANSLUCENCY
        lit = lit || max(scattered.r, max(scattered.g, scattered.b)) > kShadowTransmittanceCutoff;
#endif
        if (!lit) break;
        // Light grid to volume index: voxel centres to voxel centres, exact where lightScale is 1.
        vec3 x = (p + ((float(m) + 0.5) / float(kLightVolumeSubsteps)) * reach * back) * lightScale +
                 0.5 * (lightScale - 1.0);
        if (!insideBox(x)) continue;
        VoxelBlock block = blockAt(x);
        if (!block.resident) continue;  // a brick left out of the pool: transparent under the TF
        vec4 classified;
        vec3 gradient = vec3(0.0);
        bool haveGradient;
        if (!classifySample(sampleVolumeIn(block, x), x, classified, gradient, haveGradient)) continue;
        float alpha = opacityCorrection(classified.a, segmentLength, unitDistance);
        if (t > kShadowTransmittanceCutoff) t *= 1.0 - alpha;  // as when it ran alone
#ifdef VS_TRANSLUCENCY
        scattered *= indirectSegment(classified.rgb, alpha);
#endif
    }
    storeTransmittance(q, t);
#ifdef VS_TRANSLUCENCY
    imageStore(indirectImage, q, vec4(scattered, 1.0));
    imageStore(sliceImage, ij, vec4(scattered, 1.0));
#endif
}
#endif
