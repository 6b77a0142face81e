// Mirrors VoxelGrid::gradient (core/voxel_grid.h): central differences of the trilinear field with one-voxel
// offsets along each index axis, divided by the spacing, turned into world axes by the volume's direction cosines.
// Needs sampling.glsl.

uniform vec3 volumeSpacing;      // mm between voxel centres along i, j, k
uniform mat3 worldFromIndexAxes;  // VolumeGeometry::direction (orthonormal)

vec3 gradientAt(vec3 p) {
    vec3 g = vec3(sampleVolume(p + vec3(1.0, 0.0, 0.0)) - sampleVolume(p - vec3(1.0, 0.0, 0.0)),
                  sampleVolume(p + vec3(0.0, 1.0, 0.0)) - sampleVolume(p - vec3(0.0, 1.0, 0.0)),
                  sampleVolume(p + vec3(0.0, 0.0, 1.0)) - sampleVolume(p - vec3(0.0, 0.0, 1.0))) /
             (2.0 * volumeSpacing);
    return worldFromIndexAxes * g;
}
