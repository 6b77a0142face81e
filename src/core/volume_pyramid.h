// A resolution pyramid's next level: the volume halved on every axis by a 2x2x2 box filter (the mean of the voxels
// each coarse voxel covers), as the GL renderers' reduced-resolution fallback draws it when the bricks a frame
// needs do not fit the GPU-memory budget (render/gl/brick_pool.h; Weiler, Westermann, Hansen, Zimmerman & Ertl,
// "Level-of-Detail Volume Rendering via 3D Textures", VolVis 2000).
//
// Coarse voxel c covers fine voxels 2c and 2c + 1 on each axis, its centre at fine index 2c + 0.5: spacing doubles,
// the origin moves half a fine voxel along each axis, and the world box of an even axis stays the original's. On an
// odd axis the last coarse voxel holds fine voxel 2c alone, and the box reaches one fine voxel further. Means of stored values keep the storage type (integers rounded to
// nearest) and the value mapping, so every coarse value lies within the original's range.
#pragma once

#include "core/volume.h"

namespace volscope {

// Throws nothing; a 1-voxel axis stays 1.
Volume halveVolume(const Volume& volume);

}  // namespace volscope
