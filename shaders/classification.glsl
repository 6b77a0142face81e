// Classification through the rasterised transfer function. Mirrors TfTable::lookup (core/transfer_function.cpp):
// the table is an RGBA32F texture of valueCount x gradientCount texels, value fastest, colour not premultiplied,
// alpha per unitDistance; lookup interpolates linearly between entries with the coordinate clamped to the table.
// Values, gradient magnitudes and f'' arrive in shader units (sampling.glsl); setTfUniforms maps the table's axes
// into the same units.

uniform sampler2D tfTexture;
uniform ivec2 tfCount;      // valueCount, gradientCount
uniform float tfValueMin;
uniform float tfInvValueStep;     // 1 / TfTable::valueStep()
uniform float tfInvGradientStep;  // 1 / TfTable::gradientStep(), 0 for a 1D table

vec4 tfEntry(int i, int j) { return texelFetch(tfTexture, ivec2(i, j), 0); }

// The `coordinate` lambda of TfTable::lookup: entry index and fraction, clamped to [0, count - 1].
void tfCoordinate(float x, int count, out int i0, out int i1, out float f) {
    x = clamp(x, 0.0, float(count - 1));
    i0 = min(int(x), count - 1);
    i1 = min(i0 + 1, count - 1);
    f = x - float(i0);
}

vec4 lookupTf(float value, float gradientMagnitude) {
    float x = (value - tfValueMin) * tfInvValueStep;
#ifdef VS_HARDWARE_FILTERING
    // LINEAR filtering at texcoord (index + 0.5) / count is the same interpolation, with the hardware's weights.
    float y = gradientMagnitude * tfInvGradientStep;
    return texture(tfTexture, (clamp(vec2(x, y), vec2(0.0), vec2(tfCount - 1)) + 0.5) / vec2(tfCount));
#else
    int vi0, vi1;
    float vf;
    tfCoordinate(x, tfCount.x, vi0, vi1, vf);
    vec4 row0 = mix(tfEntry(vi0, 0), tfEntry(vi1, 0), vf);
    if (tfCount.y == 1) return row0;
    int gi0, gi1;
    float gf;
    tfCoordinate(gradientMagnitude * tfInvGradientStep, tfCount.y, gi0, gi1, gf);
    vec4 a = mix(tfEntry(vi0, gi0), tfEntry(vi1, gi0), vf);
    vec4 b = mix(tfEntry(vi0, gi1), tfEntry(vi1, gi1), vf);
    return mix(a, b, gf);
#endif
}

// The third axis (boundary emphasis): mirrors TfTable::lookup(value, g, f'') (core/transfer_function.cpp), trilinear
// between the entries of the emphasis table with each coordinate clamped to its axis. The table is a 2D texture of
// tfCount.x x (tfEmphasisCount.x * tfEmphasisCount.y) texels, row j + tfEmphasisCount.x * k for gradient entry j and
// f'' entry k; always interpolated here from texelFetch (the f'' axis has no hardware-filtering counterpart in a
// 2D texture). It shares the value axis (tfValueMin, tfInvValueStep) with tfTexture.
uniform sampler2D tfEmphasisTexture;
uniform ivec2 tfEmphasisCount;           // EmphasisTable::gradientCount, secondDerivativeCount
uniform float tfEmphasisInvGradientStep;  // (gradientCount - 1) / TfTable::gradientMax
uniform float tfSecondDerivativeMax;      // EmphasisTable::secondDerivativeMax
uniform float tfInvSecondDerivativeStep;  // 1 / EmphasisTable::secondDerivativeStep()

vec4 tfEmphasisEntry(int i, int j, int k) { return texelFetch(tfEmphasisTexture, ivec2(i, j + tfEmphasisCount.x * k), 0); }

vec4 lookupTfEmphasis(float value, float gradientMagnitude, float secondDerivative) {
    int vi0, vi1, gi0, gi1, si0, si1;
    float vf, gf, sf;
    tfCoordinate((value - tfValueMin) * tfInvValueStep, tfCount.x, vi0, vi1, vf);
    tfCoordinate(gradientMagnitude * tfEmphasisInvGradientStep, tfEmphasisCount.x, gi0, gi1, gf);
    tfCoordinate((secondDerivative + tfSecondDerivativeMax) * tfInvSecondDerivativeStep, tfEmphasisCount.y, si0, si1, sf);
    vec4 a0 = mix(mix(tfEmphasisEntry(vi0, gi0, si0), tfEmphasisEntry(vi1, gi0, si0), vf),
                  mix(tfEmphasisEntry(vi0, gi1, si0), tfEmphasisEntry(vi1, gi1, si0), vf), gf);
    vec4 a1 = mix(mix(tfEmphasisEntry(vi0, gi0, si1), tfEmphasisEntry(vi1, gi0, si1), vf),
                  mix(tfEmphasisEntry(vi0, gi1, si1), tfEmphasisEntry(vi1, gi1, si1), vf), gf);
    return mix(a0, a1, sf);
}

// Mirrors ReferenceRenderer's mayBeVisible (src/render/reference/reference_renderer.cpp): false only when the
// entries lookupTf() interpolates between have zero alpha at every gradient magnitude, so that the sample is
// invisible whatever its gradient and needs none. tfMaxAlphaTexture: valueCount x 1, R32F, the largest alpha of
// each value entry over the gradient rows and the emphasis table's rows (TfTable::maxAlphaPerValue).
uniform sampler2D tfMaxAlphaTexture;
bool mayBeVisible(float value) {
    float x = (value - tfValueMin) * tfInvValueStep;
    float last = float(tfCount.x - 1);
    int i0 = int(clamp(floor(x), 0.0, last)), i1 = int(clamp(ceil(x), 0.0, last));
    return texelFetch(tfMaxAlphaTexture, ivec2(i0, 0), 0).r > 0.0 || texelFetch(tfMaxAlphaTexture, ivec2(i1, 0), 0).r > 0.0;
}

// Pre-integrated classification of a segment whose value goes from sFront to sBack (Engel, Kraus, Ertl 2001).
// Mirrors PreintegrationTable::lookup (core/preintegration.h): a size x size RGBA32F texture, s_f fastest, of
// premultiplied colour and opacity over PreintegrationTable::segmentLength, read bilinearly with the coordinates
// clamped to the table.
uniform sampler2D preintegrationTexture;
uniform int preintegrationSize;
uniform float preintegrationValueMin;
uniform float preintegrationInvValueStep;  // 1 / PreintegrationTable::valueStep()

vec4 preintegrationEntry(int f, int b) { return texelFetch(preintegrationTexture, ivec2(f, b), 0); }

vec4 lookupPreintegrated(float sFront, float sBack) {
    vec2 x = clamp((vec2(sFront, sBack) - preintegrationValueMin) * preintegrationInvValueStep, vec2(0.0),
                   vec2(float(preintegrationSize - 1)));
#ifdef VS_HARDWARE_FILTERING
    return texture(preintegrationTexture, (x + 0.5) / float(preintegrationSize));
#else
    ivec2 i0 = min(ivec2(x), ivec2(preintegrationSize - 1));
    ivec2 i1 = min(i0 + 1, ivec2(preintegrationSize - 1));
    vec2 f = x - vec2(i0);
    vec4 a = mix(preintegrationEntry(i0.x, i0.y), preintegrationEntry(i1.x, i0.y), f.x);
    vec4 b = mix(preintegrationEntry(i0.x, i1.y), preintegrationEntry(i1.x, i1.y), f.x);
    return mix(a, b, f.y);
#endif
}
