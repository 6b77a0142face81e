// Mirrors VoxelGrid::gradient (core/voxel_grid.h): central differences of the trilinear field with one-voxel
// offsets along each index axis, divided by the spacing, turned into world axes by the volume's direction cosines.
// Needs sampling.glsl.
//
// VS_GRADIENT_TEXTURE: the same gradient from 8 fetches instead of 48. gradientTexture holds the grid's central
// differences per index axis (VoxelGrid::gridGradient before its rotation; made once per volume by
// uploadGridGradients in gl_textures.cpp). Where p +- 1 stays inside the voxel centres' range, (sample(p + e) -
// sample(p - e)) / 2s is exactly the trilinear interpolation of those differences (the two samples share their
// weights, one voxel apart). The grid differences clamp at the border as the samples do, so this also holds
// between the outermost voxel centres; only in the outer half-voxel shell (p < 0 or p > n - 1 on an axis), where
// the sample itself clamps, does the reference's difference shrink linearly, by p + 1 resp. n - p, along that axis.

uniform vec3 volumeSpacing;       // mm between voxel centres along i, j, k
uniform mat3 worldFromIndexAxes;  // VolumeGeometry::direction (orthonormal)
uniform sampler3D gradientTexture;

// VS_LIGHT_IN_GRADIENT: the texture's fourth channel is the ray-marcher's light volume (raymarch.frag), interpolated
// with the gradient in the same fetch and left in gradientLight for the sample gradientAt was called for.
#ifdef VS_LIGHT_IN_GRADIENT
#define VS_GRADIENT_TEXEL vec4
#define VS_GRADIENT_CHANNELS rgba
float gradientLight = 1.0;
#else
#define VS_GRADIENT_TEXEL vec3
#define VS_GRADIENT_CHANNELS rgb
#endif

// Mirrors gradientMagnitude (core/optics.h): |gradient| from the gradient scaled by its largest component, so that
// gradients of float32 data of ~1e30 (whose squares overflow float's 3.4e38) keep a finite length and a normal.
float gradientMagnitude(vec3 gradient) {
    float largest = max(max(abs(gradient.x), abs(gradient.y)), abs(gradient.z));
    return largest > 0.0 ? largest * length(gradient / largest) : 0.0;
}

vec3 gradientAt(vec3 p) {
#ifdef VS_GRADIENT_TEXTURE
    vec3 n = vec3(volumeDims);
#ifdef VS_HARDWARE_FILTERING
    VS_GRADIENT_TEXEL t = texture(gradientTexture, (p + 0.5) / n).VS_GRADIENT_CHANNELS;
#else
    vec3 q = clamp(p, vec3(0.0), n - 1.0);
    ivec3 base = min(ivec3(floor(q)), max(volumeDims - 2, ivec3(0)));
    vec3 f = q - vec3(base);
    ivec3 b1 = min(base + 1, volumeDims - 1);
    VS_GRADIENT_TEXEL c00 = mix(texelFetch(gradientTexture, base, 0).VS_GRADIENT_CHANNELS, texelFetch(gradientTexture, ivec3(b1.x, base.y, base.z), 0).VS_GRADIENT_CHANNELS, f.x);
    VS_GRADIENT_TEXEL c01 = mix(texelFetch(gradientTexture, ivec3(base.x, b1.y, base.z), 0).VS_GRADIENT_CHANNELS, texelFetch(gradientTexture, ivec3(b1.x, b1.y, base.z), 0).VS_GRADIENT_CHANNELS, f.x);
    VS_GRADIENT_TEXEL c10 = mix(texelFetch(gradientTexture, ivec3(base.x, base.y, b1.z), 0).VS_GRADIENT_CHANNELS, texelFetch(gradientTexture, ivec3(b1.x, base.y, b1.z), 0).VS_GRADIENT_CHANNELS, f.x);
    VS_GRADIENT_TEXEL c11 = mix(texelFetch(gradientTexture, ivec3(base.x, b1.y, b1.z), 0).VS_GRADIENT_CHANNELS, texelFetch(gradientTexture, b1, 0).VS_GRADIENT_CHANNELS, f.x);
    VS_GRADIENT_TEXEL t = mix(mix(c00, c01, f.y), mix(c10, c11, f.y), f.z);
#endif
    vec3 g = t.rgb;
#ifdef VS_LIGHT_IN_GRADIENT
    gradientLight = t.a;
#endif
    vec3 shell = mix(vec3(1.0), p + 1.0, lessThan(p, vec3(0.0)));
    shell = mix(shell, n - p, greaterThan(p, n - 1.0));
    return worldFromIndexAxes * (g * shell);
#else
    // The six neighbours from the block of p: a brick's apron holds them (src/render/gl/brick_pool.h). In a block of
    // a coarser level the step stays one level-0 voxel: the same operator on both sides of a level seam, and within
    // the coarse brick's apron (a step of one level-L voxel would need a wider one).
    VoxelBlock b = blockAt(p);
    vec3 g = vec3(sampleVolumeIn(b, p + vec3(1.0, 0.0, 0.0)) - sampleVolumeIn(b, p - vec3(1.0, 0.0, 0.0)),
                  sampleVolumeIn(b, p + vec3(0.0, 1.0, 0.0)) - sampleVolumeIn(b, p - vec3(0.0, 1.0, 0.0)),
                  sampleVolumeIn(b, p + vec3(0.0, 0.0, 1.0)) - sampleVolumeIn(b, p - vec3(0.0, 0.0, 1.0))) /
             (2.0 * volumeSpacing);
    return worldFromIndexAxes * g;
#endif
}

// Mirrors VoxelGrid::secondDerivative (core/voxel_grid.h): f'' = g^T H g / |g|^2 per voxel (gridSecondDerivative,
// precomputed into secondDerivativeTexture by uploadSecondDerivatives in gl_textures.cpp), interpolated trilinearly
// with the clamping of sampleVolume. Always from texelFetch: the R32F values need no filtering probe. Bricked, the
// texture is a pool of the volume pool's layout.
uniform sampler3D secondDerivativeTexture;

float secondDerivativeFetch(VoxelBlock b, ivec3 i) { return texelFetch(secondDerivativeTexture, i + b.offset, 0).r; }

float secondDerivativeAt(vec3 p) {
    VoxelBlock b = blockAt(p);
    ivec3 dims;  // a coarser level's block holds that level's f'' (brick_pool.h)
    vec3 q = clamp(levelPosition(b, p, dims), vec3(0.0), vec3(dims - 1));
    ivec3 base = min(ivec3(floor(q)), max(dims - 2, ivec3(0)));
    vec3 f = q - vec3(base);
    ivec3 b1 = min(base + 1, dims - 1);
    float c00 = mix(secondDerivativeFetch(b, base), secondDerivativeFetch(b, ivec3(b1.x, base.y, base.z)), f.x);
    float c01 = mix(secondDerivativeFetch(b, ivec3(base.x, b1.y, base.z)), secondDerivativeFetch(b, ivec3(b1.x, b1.y, base.z)), f.x);
    float c10 = mix(secondDerivativeFetch(b, ivec3(base.x, base.y, b1.z)), secondDerivativeFetch(b, ivec3(b1.x, base.y, b1.z)), f.x);
    float c11 = mix(secondDerivativeFetch(b, ivec3(base.x, b1.y, b1.z)), secondDerivativeFetch(b, b1), f.x);
    return mix(mix(c00, c01, f.y), mix(c10, c11, f.y), f.z);
}
