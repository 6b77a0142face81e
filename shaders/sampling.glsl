// Volume access and sample placement. Mirrors core/voxel_grid.h (VoxelGrid::sample) and core/sampling.h
// (intersectBox, placeSamples, sampleAt): the same clamping, the same lattice, the same last partial interval.
//
// The volume texture holds the stored voxels in a normalised or float format. Values here are in shader units,
// valueSign * texel, never in data units (HU): data = valueUnit * value + dataOffset (VolumeTextureFormat in
// src/render/gl/gl_textures.h), and every uniform compared with a value is given in shader units. The mapping is
// linear, so interpolating texels and mapping after equals interpolating mapped values.

uniform sampler3D volumeTexture;
uniform ivec3 volumeDims;
uniform float valueSign;  // VolumeTextureFormat::valueSign: +-1, so that a larger value is a larger data value

float texelAt(ivec3 i) { return texelFetch(volumeTexture, i, 0).r; }

// Mirrors VoxelGrid::sample: trilinear interpolation at an index-space position, clamped to the edge, in shader
// units.
// Done by hand from texelFetch by default, because fixed-function filtering may quantise its weights (llvmpipe
// uses 8-bit fractions: an error of up to 1/512 of the difference between neighbouring voxels, ~2 HU at a
// 1000 HU bone edge). VS_HARDWARE_FILTERING uses the texture unit instead (faster on a GPU, for measuring).
float sampleVolume(vec3 p) {
#ifdef VS_HARDWARE_FILTERING
    // CLAMP_TO_EDGE at texcoord (index + 0.5) / n clamps exactly as VoxelGrid::sample does (core/volume.h).
    return valueSign * texture(volumeTexture, (p + 0.5) / vec3(volumeDims)).r;
#else
    vec3 q = clamp(p, vec3(0.0), vec3(volumeDims - 1));
    ivec3 base = min(ivec3(floor(q)), max(volumeDims - 2, ivec3(0)));
    vec3 f = q - vec3(base);
    ivec3 b1 = min(base + 1, volumeDims - 1);
    float c000 = texelAt(base);
    float c100 = texelAt(ivec3(b1.x, base.y, base.z));
    float c010 = texelAt(ivec3(base.x, b1.y, base.z));
    float c110 = texelAt(ivec3(b1.x, b1.y, base.z));
    float c001 = texelAt(ivec3(base.x, base.y, b1.z));
    float c101 = texelAt(ivec3(b1.x, base.y, b1.z));
    float c011 = texelAt(ivec3(base.x, b1.y, b1.z));
    float c111 = texelAt(b1);
    float c00 = mix(c000, c100, f.x), c01 = mix(c010, c110, f.x);
    float c10 = mix(c001, c101, f.x), c11 = mix(c011, c111, f.x);
    return valueSign * mix(mix(c00, c01, f.y), mix(c10, c11, f.y), f.z);
#endif
}

// Mirrors intersectBox (Kay & Kajiya 1986): the segment of o + t d inside [boxMin, boxMax], clipped to t >= tMin.
// Returns false when the ray misses.
bool intersectBox(vec3 o, vec3 d, vec3 boxMin, vec3 boxMax, float tMin, out float tEntry, out float tExit) {
    float t0 = tMin, t1 = 3.0e38;  // 3e38: float's "infinity" that stays finite in arithmetic
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) {
            if (o[a] < boxMin[a] || o[a] > boxMax[a]) return false;
            continue;
        }
        float tNear = (boxMin[a] - o[a]) / d[a], tFar = (boxMax[a] - o[a]) / d[a];
        t0 = max(t0, min(tNear, tFar));
        t1 = min(t1, max(tNear, tFar));
    }
    tEntry = t0;
    tExit = t1;
    return t1 > t0;
}

// Mirrors kRemainderEpsilon, scaled to float: lengths here carry ~1e-7 relative rounding, so a remainder below
// 1e-6 of a step is rounding, not geometry (the sample it would add has an opacity of that order).
const float kRemainderEpsilon = 1.0e-6;

// Mirrors placeSamples: sample i at tEntry + (i + 0.5) step for i < fullSteps, then one in the middle of the
// remainder when there is one. Returns the sample count.
int placeSamples(float segmentLength, float step, out int fullSteps, out float remainder) {
    fullSteps = 0;
    remainder = 0.0;
    if (!(segmentLength > 0.0) || !(step > 0.0)) return 0;
    fullSteps = int(floor(segmentLength / step + kRemainderEpsilon));
    float rest = segmentLength - float(fullSteps) * step;
    remainder = rest > kRemainderEpsilon * step ? rest : 0.0;
    return fullSteps + (remainder > 0.0 ? 1 : 0);
}

// Mirrors sampleAt, relative to tEntry: the sample's offset along the segment and the length it stands for.
// `jitter` in [0, 1) replaces the 0.5 of the centred lattice (VS_JITTER); 0.5 is the reference's placement.
vec2 sampleAt(int i, int fullSteps, float remainder, float step, float jitter) {
    if (i < fullSteps) return vec2((float(i) + jitter) * step, step);
    return vec2(float(fullSteps) * step + jitter * remainder, remainder);
}
