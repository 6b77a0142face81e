// Proxy polygons of view-aligned slicing (core/proxy_slices.h): xyz the index-space vertex, w the plane's index.
// The vertex only decides which pixels a plane covers; slice.frag puts the sample on the pixel's own ray.
layout(location = 0) in vec4 vertex;
uniform mat4 clipFromIndex;
flat out int planeIndex;

void main() {
    gl_Position = clipFromIndex * vec4(vertex.xyz, 1.0);
    planeIndex = int(vertex.w);
}
