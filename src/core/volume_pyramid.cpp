#include "core/volume_pyramid.h"

#include <cmath>
#include <type_traits>
#include <vector>

namespace volscope {

Volume halveVolume(const Volume& volume) {
    const VolumeGeometry& g = volume.geometry();
    const glm::ivec3 n = g.dims;
    VolumeGeometry coarse = g;
    coarse.dims = (n + 1) / 2;
    glm::dvec3 shift(0.0);
    for (int a = 0; a < 3; ++a) {
        // A 1-voxel axis keeps its voxel and spacing; others double, the centre half a fine voxel further.
        if (n[a] > 1) {
            coarse.spacing[a] = 2.0 * g.spacing[a];
            shift[a] = 0.5 * g.spacing[a];
        }
    }
    coarse.origin = g.origin + g.direction * shift;
    VoxelStorage voxels = std::visit(
        [&](const auto& fine) -> VoxelStorage {
            using T = typename std::decay_t<decltype(fine)>::value_type;
            const glm::ivec3 m = coarse.dims;
            std::vector<T> out(std::size_t(m.x) * m.y * m.z);
            std::size_t o = 0;
            for (int k = 0; k < m.z; ++k)
                for (int j = 0; j < m.y; ++j)
                    for (int i = 0; i < m.x; ++i, ++o) {
                        double sum = 0.0;
                        int count = 0;
                        for (int z = 2 * k; z < std::min(2 * k + 2, n.z); ++z)
                            for (int y = 2 * j; y < std::min(2 * j + 2, n.y); ++y)
                                for (int x = 2 * i; x < std::min(2 * i + 2, n.x); ++x) {
                                    sum += double(fine[volume.index(x, y, z)]);
                                    ++count;
                                }
                        const double mean = sum / count;
                        if constexpr (std::is_floating_point_v<T>)
                            out[o] = T(mean);
                        else
                            out[o] = T(std::lround(mean));
                    }
            return out;
        },
        volume.voxels());
    return Volume(coarse, std::move(voxels), volume.valueMapping());
}

}  // namespace volscope
