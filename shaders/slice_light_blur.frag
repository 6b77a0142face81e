// Half-angle slicing's cone blur under translucency (slice_light.frag): the forward-scattered light's transmittance
// (the light buffer's rgb) as the planes before left it, blurred over Kniss et al.'s cone (core/optics.h,
// kForwardScatterConeDegrees) for a batch of planes at once, from one light buffer into the other, every texel; the
// batch's planes then multiply themselves in. The light's opacity (alpha) is copied.

uniform sampler2D previousLight;  // the light buffer before this batch, the same size as this one
// The variance the batch's planes add, texels^2: the light that left the first plane has spread over a disc of
// radius d tan(theta) after d mm, so plane k (d_k = (k + 1/2) lightSpacing) adds tan^2(theta) (d_k^2 - d_k-1^2) =
// 2 k (tan(theta) lightSpacing / texel)^2; slicing_renderer.cpp sums it over the batch.
uniform float blurVariance;
layout(location = 0) out vec4 fragColor;

// Below one texel^2 the texel's four neighbours (read at their centres, no interpolation) get that weight; above it,
// eight taps on a ring of radius sqrt(variance) (a ring's 2D variance is its radius squared). The per-batch radius
// follows the spacing and the cone's angle as Kniss et al.'s disc does, grown with depth so that the sum is the cone's
// whatever the spacing.
vec3 coneBlur(vec2 uv, vec3 centre) {
    vec2 texel = 1.0 / vec2(textureSize(previousLight, 0));
    if (blurVariance <= 1.0) {
        vec3 ring = texture(previousLight, uv + vec2(texel.x, 0.0)).rgb +
                    texture(previousLight, uv - vec2(texel.x, 0.0)).rgb +
                    texture(previousLight, uv + vec2(0.0, texel.y)).rgb +
                    texture(previousLight, uv - vec2(0.0, texel.y)).rgb;
        return mix(centre, 0.25 * ring, blurVariance);
    }
    float r = sqrt(blurVariance);
    vec3 ring = vec3(0.0);
    for (int i = 0; i < 8; ++i) {
        float phi = 0.78539816 * float(i);  // pi / 4
        ring += texture(previousLight, uv + r * texel * vec2(cos(phi), sin(phi))).rgb;
    }
    return 0.125 * ring;
}

void main() {
    vec2 uv = gl_FragCoord.xy / vec2(textureSize(previousLight, 0));  // this texel's centre in the buffer before
    vec4 before = texture(previousLight, uv);
    fragColor = vec4(coneBlur(uv, before.rgb), before.a);
}
