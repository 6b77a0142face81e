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

// Where a sample's voxels lie in the volume texture: voxel v at texel v + offset. One texture: offset 0, always
// resident. VS_BRICKED (src/render/gl/brick_pool.h): the slot of the brick of the sample's base voxel, through the
// page table; not resident when the brick was left out of the pool (the TF makes every sample in it transparent);
// `level` > 0 when the slot holds the region at that pyramid level (brick_pool.h, mixed levels).
struct VoxelBlock {
    ivec3 offset;
    bool resident;
    int level;
};

#ifdef VS_BRICKED
uniform isampler3D pageTable;  // per brick: the offset of its level's voxels in the pool (xyz), 0 or level + 1 (w)
uniform int poolBrickSize;     // BrickLayout::brickSize
uniform float inverseBrickSize;
uniform vec3 poolDims;         // texels
#endif

// The trilinear footprint's first voxel, as sampleVolume takes it: the base of the interpolation.
ivec3 baseVoxel(vec3 p) {
    vec3 q = clamp(p, vec3(0.0), vec3(volumeDims - 1));
    return min(ivec3(floor(q)), max(volumeDims - 2, ivec3(0)));
}

VoxelBlock blockAt(vec3 p) {
#ifdef VS_BRICKED
    // The brick of the base voxel by a float multiply (an integer division costs llvmpipe a scalar loop per lane),
    // put right where the product's rounding lands a brick's first voxel in the brick before.
    ivec3 base = baseVoxel(p);
    ivec3 brick = ivec3(vec3(base) * inverseBrickSize);
    brick -= ivec3(lessThan(base, brick * poolBrickSize));
    brick += ivec3(greaterThanEqual(base, (brick + 1) * poolBrickSize));
    ivec4 entry = texelFetch(pageTable, brick, 0);
    return VoxelBlock(entry.xyz, entry.w != 0, max(entry.w - 1, 0));
#else
    return VoxelBlock(ivec3(0), true, 0);
#endif
}

// The position p (level-0 index space) in the index space of its block's level, and that level's voxel counts:
// core/volume_pyramid.h's halving puts level L's voxel c at level-0 index 2^L c + (2^L - 1) / 2, each level
// (n + 1) / 2 voxels of the one before.
vec3 levelPosition(VoxelBlock b, vec3 p, out ivec3 dims) {
#ifdef VS_BRICKED
    if (b.level > 0) {
        dims = (volumeDims + ((1 << b.level) - 1)) >> b.level;
        return (p + 0.5) * (1.0 / float(1 << b.level)) - 0.5;
    }
#endif
    dims = volumeDims;
    return p;
}

float texelAt(VoxelBlock b, ivec3 i) { return texelFetch(volumeTexture, i + b.offset, 0).r; }

// Mirrors VoxelGrid::sample: trilinear interpolation at an index-space position, clamped to the edge, in shader
// units, from the block of p or, for a gradient's neighbours, of the sample they belong to (the apron holds them).
// Done by hand from texelFetch by default, because fixed-function filtering may quantise its weights (llvmpipe
// uses 8-bit fractions: an error of up to 1/512 of the difference between neighbouring voxels, ~2 HU at a
// 1000 HU bone edge). VS_HARDWARE_FILTERING uses the texture unit instead (faster on a GPU, for measuring).
// A block of a coarser level is read at p's place in that level (levelPosition).
float sampleVolumeIn(VoxelBlock b, vec3 p) {
#ifdef VS_HARDWARE_FILTERING
#ifdef VS_BRICKED
    // The pool has no edge where the volume has one: clamp here, the apron replicates the border voxels.
    ivec3 dims;
    vec3 q = clamp(levelPosition(b, p, dims), vec3(0.0), vec3(dims - 1));
    return valueSign * texture(volumeTexture, (q + vec3(b.offset) + 0.5) / poolDims).r;
#else
    // CLAMP_TO_EDGE at texcoord (index + 0.5) / n clamps exactly as VoxelGrid::sample does (core/volume.h).
    return valueSign * texture(volumeTexture, (p + 0.5) / vec3(volumeDims)).r;
#endif
#else
    ivec3 dims;
    vec3 q = clamp(levelPosition(b, p, dims), vec3(0.0), vec3(dims - 1));
    ivec3 base = min(ivec3(floor(q)), max(dims - 2, ivec3(0)));
    vec3 f = q - vec3(base);
    ivec3 b1 = min(base + 1, dims - 1);
    float c000 = texelAt(b, base);
    float c100 = texelAt(b, ivec3(b1.x, base.y, base.z));
    float c010 = texelAt(b, ivec3(base.x, b1.y, base.z));
    float c110 = texelAt(b, ivec3(b1.x, b1.y, base.z));
    float c001 = texelAt(b, ivec3(base.x, base.y, b1.z));
    float c101 = texelAt(b, ivec3(b1.x, base.y, b1.z));
    float c011 = texelAt(b, ivec3(base.x, b1.y, b1.z));
    float c111 = texelAt(b, b1);
    float c00 = mix(c000, c100, f.x), c01 = mix(c010, c110, f.x);
    float c10 = mix(c001, c101, f.x), c11 = mix(c011, c111, f.x);
    return valueSign * mix(mix(c00, c01, f.y), mix(c10, c11, f.y), f.z);
#endif
}

float sampleVolume(vec3 p) { return sampleVolumeIn(blockAt(p), p); }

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

// Mirrors RayRegion::intersect's clip planes (core/sampling.h): the half-spaces a.p + w >= 0 of index space
// (Scene::rayRegion, unit a) each cut the segment [tEntry, tExit]; false when nothing is left. With no planes the
// segment is untouched.
#define VS_MAX_CLIP_PLANES 6  // kMaxClipPlanes (core/scene.h)
uniform int clipPlaneCount;
uniform vec4 clipPlanes[VS_MAX_CLIP_PLANES];

bool clipToHalfSpaces(vec3 o, vec3 d, inout float tEntry, inout float tExit) {
    for (int i = 0; i < clipPlaneCount; ++i) {
        float s0 = dot(clipPlanes[i].xyz, o) + clipPlanes[i].w, s1 = dot(clipPlanes[i].xyz, d);
        if (s1 == 0.0) {
            if (s0 < 0.0) return false;
            continue;
        }
        float t = -s0 / s1;
        if (s1 > 0.0) tEntry = max(tEntry, t);
        else tExit = min(tExit, t);
    }
    return tExit > tEntry;
}

// Mirrors RayRegion::inHalfSpaces.
bool inHalfSpaces(vec3 p) {
    for (int i = 0; i < clipPlaneCount; ++i)
        if (dot(clipPlanes[i].xyz, p) + clipPlanes[i].w < 0.0) return false;
    return true;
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
