// The ray through a fragment, as Camera::rayThroughPixel builds rays (core/camera.cpp), carried into index space.
// Shared by the ray-marcher (raymarch.frag) and the slicing renderer (slice.frag), which reconstructs its sample
// positions on each proxy plane from this ray, so that both place samples on the same rays as the reference.

uniform mat4 indexFromView;
uniform mat3 worldFromViewAxes;  // rotation part of Camera::worldFromView(): world ray directions
uniform vec2 halfExtent;         // Camera::halfExtent(aspect)
uniform vec2 viewportSize;
uniform bool perspective;

// o + t d in index space, t in world mm along the unit world direction (d is not unit in index space); dirView is
// the unit view-space direction (dirView.z = -cos of the angle to the view axis).
void fragmentRay(out vec3 o, out vec3 d, out vec3 dirView) {
    // NDC of the pixel centre. gl_FragCoord.y counts from the bottom and the image is flipped on readback (row 0 at
    // the top), so ndcY = 1 - 2 (row + 0.5) / height = 2 gl_FragCoord.y / height - 1.
    vec2 ndc = 2.0 * gl_FragCoord.xy / viewportSize - 1.0;
    dirView = perspective ? normalize(vec3(ndc * halfExtent, -1.0)) : vec3(0.0, 0.0, -1.0);
    vec3 originView = perspective ? vec3(0.0) : vec3(ndc * halfExtent, 0.0);
    o = (indexFromView * vec4(originView, 1.0)).xyz;
    d = mat3(indexFromView) * dirView;
}
