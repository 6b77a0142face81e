// Trilinear resampling of a volume to another grid over the same box: the benchmark's larger and smaller CT heads
// (docs/BENCHMARKS.md, "Scaling") and `volscope convert --resample`.
//
// The box is volume.h's: the union of the voxel cells, [-0.5, n-0.5] in index space. A grid of m voxels over the box
// of n has spacing s * n / m, and its voxel i' samples the old grid at index (i' + 0.5) * n / m - 0.5 (scipy's
// `zoom(grid_mode=True)`, ITK's resampling with the physical extent kept), clamped to the edge as Volume::sample
// clamps. So world positions, the box and the orientation are kept; only the sampling density changes.
#pragma once

#include <glm/glm.hpp>

#include "core/volume.h"

namespace volscope {

// The geometry of `geometry`'s box sampled by a grid of `dims`: spacing scaled per axis, origin moved by half the
// change of spacing so that the box stays where it was, direction kept. Throws UsageError for dims outside
// 1..kMaxDimension or over kMaxVoxelCount voxels.
VolumeGeometry resampledGeometry(const VolumeGeometry& geometry, const glm::ivec3& dims);

// The volume resampled trilinearly to `dims` (resampledGeometry), in the same scalar type: integer types round to
// the nearest value (halves away from zero) and clamp to the type's range. The value mapping, description and
// modality are kept, and a note says from which grid it was resampled. The same size returns an exact copy.
// Runs on all cores (oneTBB), by rows of the output.
Volume resampleTrilinear(const Volume& volume, const glm::ivec3& dims);

}  // namespace volscope
