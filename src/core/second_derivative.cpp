#include "core/second_derivative.h"

#include <algorithm>
#include <cmath>
#include <thread>

#include "core/voxel_grid.h"

namespace volscope {

std::vector<float> secondDerivativeVolume(const Volume& volume) {
    std::vector<float> out(static_cast<std::size_t>(volume.voxelCount()));
    const glm::ivec3 n = volume.dims();
    visitVoxelGrid(volume, [&](const auto& grid) {
        // Slabs of k planes per thread; each voxel depends only on its neighbours, so the result does not depend
        // on the thread count.
        const int threadCount = std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, n.z);
        auto work = [&](int first, int last) {
            for (int k = first; k < last; ++k)
                for (int j = 0; j < n.y; ++j)
                    for (int i = 0; i < n.x; ++i)
                        out[volume.index(i, j, k)] = static_cast<float>(grid.gridSecondDerivative(i, j, k));
        };
        std::vector<std::thread> threads;
        for (int t = 1; t < threadCount; ++t) threads.emplace_back(work, n.z * t / threadCount, n.z * (t + 1) / threadCount);
        work(0, n.z / threadCount);
        for (std::thread& t : threads) t.join();
    });
    return out;
}

double maxAbsSecondDerivative(const std::vector<float>& secondDerivatives) {
    double m = 0.0;
    for (float v : secondDerivatives) m = std::max(m, double(std::abs(v)));
    return m;
}

}  // namespace volscope
