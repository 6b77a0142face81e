// Mirrors opacityCorrection, premultiply and FrontToBack (core/optics.h): emission-absorption with the opacity of a
// segment `length` mm long, alpha' = 1 - (1 - alpha)^(length / unitDistance), and front-to-back "under"
// compositing of premultiplied colour (Porter & Duff 1984).

// GLSL has neither log1p nor expm1; these are Kahan's accurate forms from exp and log ("Further remarks on reducing
// truncation errors", 1965; Goldberg, "What every computer scientist should know about floating-point", 1991,
// theorem 4): they keep the relative precision of tiny arguments that 1 - (1 - alpha)^r would cancel away.
float log1pAccurate(float x) {
    float u = 1.0 + x;
    return u == 1.0 ? x : log(u) * (x / (u - 1.0));
}
float expm1Accurate(float x) {
    float u = exp(x);
    if (u == 1.0) return x;
    float um1 = u - 1.0;
    return um1 == -1.0 ? -1.0 : um1 * (x / log(u));
}

float opacityCorrection(float alpha, float segmentLength, float unitDistance) {
    if (alpha <= 0.0 || segmentLength <= 0.0) return 0.0;
    if (alpha >= 1.0) return 1.0;
    return -expm1Accurate((segmentLength / unitDistance) * log1pAccurate(-alpha));
}

vec4 premultiply(vec3 rgb, float correctedAlpha) { return vec4(rgb * correctedAlpha, correctedAlpha); }

struct FrontToBack {
    vec3 color;
    float alpha;
};

void add(inout FrontToBack acc, vec4 premultiplied) {
    float transmittance = 1.0 - acc.alpha;
    acc.color += transmittance * premultiplied.rgb;
    acc.alpha += transmittance * premultiplied.a;
}

// Clamped to [0, 1] as FrontToBack::over clamps (display-referred: highlights can pass 1).
vec3 over(FrontToBack acc, vec3 background) { return clamp(acc.color + (1.0 - acc.alpha) * background, 0.0, 1.0); }

// Mirrors rescaleSegment (core/preintegration.h): a pre-integrated entry for fromLength mm used over toLength mm.
vec4 rescaleSegment(vec4 entry, float fromLength, float toLength) {
    if (!(entry.a > 0.0) || !(toLength > 0.0)) return vec4(0.0);
    float alpha = opacityCorrection(entry.a, toLength, fromLength);
    return vec4(entry.rgb * (alpha / entry.a), alpha);
}

// Shades a premultiplied (pre-integrated) colour: lighting is linear in the colour, so shading the colour per unit
// opacity and premultiplying again is shading the segment's colour. Needs shading.glsl with VS_MAX_LIGHTS.
#ifdef VS_MAX_LIGHTS
vec4 shadePremultiplied(vec4 premultiplied, vec3 gradient, vec3 toEye) {
    if (!(premultiplied.a > 0.0)) return premultiplied;
    return vec4(shadeSample(premultiplied.rgb / premultiplied.a, gradient, toEye) * premultiplied.a, premultiplied.a);
}
#endif
