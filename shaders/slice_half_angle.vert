// Proxy polygons of half-angle slicing (slicing_renderer.cpp): as slice.vert, drawn once into the eye's image and once
// into the light buffer (clipFromIndex then being the light's), with the index-space point for the light's pass.
layout(location = 0) in vec4 vertex;
uniform mat4 clipFromIndex;
flat out int planeIndex;
out vec3 indexPosition;

void main() {
    gl_Position = clipFromIndex * vec4(vertex.xyz, 1.0);
    planeIndex = int(vertex.w);
    indexPosition = vertex.xyz;
}
