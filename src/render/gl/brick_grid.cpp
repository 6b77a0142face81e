#include "render/gl/brick_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/voxel_grid.h"

namespace volscope::gl {

BrickGrid computeBrickGrid(const Volume& volume, int brickSize) {
    VS_CHECK_GT(brickSize, 0);
    BrickGrid grid;
    grid.brickSize = brickSize;
    const glm::ivec3 dims = volume.dims();
    grid.count = (dims + brickSize - 1) / brickSize;
    const std::size_t n = std::size_t(grid.count.x) * grid.count.y * grid.count.z;
    grid.minValue.assign(n, std::numeric_limits<double>::infinity());
    grid.maxValue.assign(n, -std::numeric_limits<double>::infinity());
    // The scale of the shader's rounding, in data units: it works in shader units of order 1 (gl_textures.h), so a
    // value rounds by ~1e-7 of the volume's largest magnitude, however small or large that is.
    const double magnitude = std::max(std::abs(volume.range().min), std::abs(volume.range().max));
    visitVoxelGrid(volume, [&](const auto& voxels) {
        // Stored ranges first (per brick, over its voxels and the apron), mapped to data units at the end.
        std::vector<double> lo(n, std::numeric_limits<double>::infinity()), hi(n, -std::numeric_limits<double>::infinity());
        // Each voxel belongs to the bricks whose apron-extended range [b*s - 1, (b+1)*s] contains it: its own brick,
        // and the neighbour on each axis when it sits on the brick's first or last layer.
        // Voxel i (on one axis) is in the apron-extended range [b * s - 1, (b + 1) * s] of bricks
        // ceil((i - s) / s) .. floor((i + 1) / s): its own brick and, on a brick's first or last layer, a neighbour.
        auto bricksOf = [&](int i, int axis, int& b0, int& b1) {
            b0 = std::max(0, static_cast<int>(std::ceil(double(i - brickSize) / brickSize)));
            b1 = std::min(grid.count[axis] - 1, (i + 1) / brickSize);
        };
        for (int k = 0; k < dims.z; ++k) {
            int bz0, bz1;
            bricksOf(k, 2, bz0, bz1);
            for (int j = 0; j < dims.y; ++j) {
                int by0, by1;
                bricksOf(j, 1, by0, by1);
                for (int i = 0; i < dims.x; ++i) {
                    int bx0, bx1;
                    bricksOf(i, 0, bx0, bx1);
                    const double v = voxels.stored(i, j, k);
                    if (!std::isfinite(v)) continue;
                    for (int bz = bz0; bz <= bz1; ++bz)
                        for (int by = by0; by <= by1; ++by)
                            for (int bx = bx0; bx <= bx1; ++bx) {
                                const std::size_t b = grid.index(bx, by, bz);
                                lo[b] = std::min(lo[b], v);
                                hi[b] = std::max(hi[b], v);
                            }
                }
            }
        }
        for (std::size_t b = 0; b < n; ++b) {
            const double a = voxels.mapping.apply(lo[b]), c = voxels.mapping.apply(hi[b]);
            // Widened by 1e-5 of the magnitude: the shader's float interpolation and mapping round by a few ulps
            // (1e-7 relative each), and a sample a rounding beyond the range must still find its TF entries inside.
            const double margin = 1e-5 * std::max({magnitude, std::abs(a), std::abs(c)});
            grid.minValue[b] = std::min(a, c) - margin;
            grid.maxValue[b] = std::max(a, c) + margin;
        }
    });
    return grid;
}

BrickGrid coarsenBrickGrid(const BrickGrid& fine, int factor) {
    VS_CHECK_GT(factor, 0);
    BrickGrid grid;
    grid.brickSize = fine.brickSize * factor;
    grid.count = (fine.count + factor - 1) / factor;
    const std::size_t n = std::size_t(grid.count.x) * grid.count.y * grid.count.z;
    grid.minValue.assign(n, std::numeric_limits<double>::infinity());
    grid.maxValue.assign(n, -std::numeric_limits<double>::infinity());
    for (int z = 0; z < fine.count.z; ++z)
        for (int y = 0; y < fine.count.y; ++y)
            for (int x = 0; x < fine.count.x; ++x) {
                const std::size_t f = fine.index(x, y, z), c = grid.index(x / factor, y / factor, z / factor);
                grid.minValue[c] = std::min(grid.minValue[c], fine.minValue[f]);
                grid.maxValue[c] = std::max(grid.maxValue[c], fine.maxValue[f]);
            }
    return grid;
}

std::vector<std::uint8_t> brickOccupancy(const BrickGrid& grid, const TfTable& table) {
    std::vector<std::uint8_t> occupancy(grid.brickCount());
    for (std::size_t b = 0; b < occupancy.size(); ++b)
        occupancy[b] = table.maxAlphaOver(grid.minValue[b], grid.maxValue[b]) > 0.0 ? 1 : 0;
    return occupancy;
}

}  // namespace volscope::gl
