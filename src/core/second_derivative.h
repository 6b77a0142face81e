// The second directional derivative along the gradient, f'' = g^T H g / |g|^2, precomputed per voxel
// (Kindlmann & Durkin, "Semi-Automatic Generation of Transfer Functions for Direct Volume Rendering", VolVis 1998;
// Kniss, Kindlmann & Hansen, "Multidimensional Transfer Functions for Interactive Volume Rendering", TVCG 2002).
//
// Where f'' comes from, and why: the value at a voxel is VoxelGrid::gridSecondDerivative (central differences for
// g, second central differences for H, 19 voxels), and f'' between voxels is the trilinear interpolation of those
// per-voxel values (VoxelGrid::secondDerivative). The CPU reference evaluates that on the fly in double; renderers
// that classify per voxel (shear-warp) or sample a 3D texture (the GL ray-marcher, slicing) use this precomputed
// float volume of the same numbers: one trilinear fetch per sample instead of 8 x 19 voxel reads, 4 bytes per
// voxel. The boundary suggestion (core/boundary_suggestion.h) needs the per-voxel values anyway.
#pragma once

#include <vector>

#include "core/volume.h"

namespace volscope {

// gridSecondDerivative at every voxel, x fastest, as float (data units per mm^2). Uses all hardware threads.
std::vector<float> secondDerivativeVolume(const Volume& volume);

// Largest |f''| over the voxels (0 for a constant volume).
double maxAbsSecondDerivative(const std::vector<float>& secondDerivatives);

}  // namespace volscope
