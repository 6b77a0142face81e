// The brick grid for empty-space skipping: the volume cut into bricks of brickSize^3 voxels, each with the range of
// data values a sample inside it can take, computed once per volume; combined with the current TF table into an
// occupancy map (recomputed only when the TF changes) that tells the ray-marcher which bricks to leap over.
//
// Brick b covers the index-space box [b * brickSize - 0.5, (b + 1) * brickSize - 0.5) on each axis. A trilinear
// sample at p reads voxels floor(p) and floor(p) + 1 (clamped to the grid), so a sample anywhere in that box, or up
// to half a voxel beyond it, reads voxels b * brickSize - 1 .. (b + 1) * brickSize: the brick's range is taken over
// those (its one-voxel apron), and a sample's value, a convex combination of them, lies inside it.
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "core/transfer_function.h"
#include "core/volume.h"

namespace volscope::gl {

struct BrickGrid {
    int brickSize = 8;  // 8^3 voxels: a 256x256x108 CT has 32x32x14 bricks, small enough to upload per TF change
    glm::ivec3 count{0};
    std::vector<double> minValue, maxValue;  // data units, per brick, x fastest

    std::size_t index(int bx, int by, int bz) const { return (std::size_t(bz) * count.y + by) * count.x + bx; }
    std::size_t brickCount() const { return minValue.size(); }
};

BrickGrid computeBrickGrid(const Volume& volume, int brickSize = 8);

// The grid of bricks `factor` times larger (brickSize * factor) from this one: each range the union of the ranges of
// the bricks it covers, whose aprons cover its apron (b * s - 1 .. (b + 1) * s), with no pass over the voxels.
BrickGrid coarsenBrickGrid(const BrickGrid& grid, int factor);

// 1 where some sample in the brick can have alpha > 0 under `table` (TfTable::maxAlphaOver its value range),
// 0 where none can.
std::vector<std::uint8_t> brickOccupancy(const BrickGrid& grid, const TfTable& table);

}  // namespace volscope::gl
