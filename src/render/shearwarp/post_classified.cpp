#include "render/shearwarp/post_classified.h"

#include <algorithm>
#include <cmath>

#include "core/voxel_grid.h"
#include "render/shearwarp/parallel.h"
#include "render/shearwarp/rle_volume.h"
#include "render/shearwarp/value_projection.h"

namespace volscope::shearwarp {

void PostClassifiedSlices::reset() {
    volume_ = nullptr;
    runsTable_.clear();
}

void PostClassifiedSlices::build(const Volume& volume, const glm::ivec3& axes, int threads) {
    const glm::ivec3 full = volume.dims();
    const int ni = full[axes.x], nj = full[axes.y], nk = full[axes.z];
    stride_ = ni + 2;
    const int stride = stride_;
    sliceSize_ = std::size_t(stride) * (nj + 2);
    voxels_.resize(sliceSize_ * nk);
    forEachPaddedVoxel(volume, axes, threads, [&](const auto& grid, int k, int q, int p, const glm::ivec3& v) {
        const glm::vec3 g(grid.gridGradient(v.x, v.y, v.z));
        voxels_[sliceSize_ * k + std::size_t(q) * stride + p] =
            V4{g.x, g.y, g.z, static_cast<float>(grid.mapping.apply(grid.stored(v.x, v.y, v.z)))};
    });
    // Cell (p, q) of pair k spans padded voxels p, p + 1 of scanlines q, q + 1 of slices k and k + 1 (one slice: k
    // twice).
    cellsPerRow_ = ni + 1;
    cellRows_ = nj + 1;
    pairs_ = std::max(1, nk - 1);
    cellRange_.resize(std::size_t(pairs_) * cellRows_ * cellsPerRow_);
    parallelFor(threads, pairs_, 1, [&](int k, int) {
        const V4* a = voxels(k);
        const V4* b = voxels(std::min(k + 1, nk - 1));
        for (int q = 0; q < cellRows_; ++q) {
            glm::vec2* out = cellRange_.data() + rowIndex(k, q) * cellsPerRow_;
            for (int p = 0; p < cellsPerRow_; ++p) {
                const std::size_t e = std::size_t(q) * stride + p;
                const float v[8] = {a[e][3], a[e + 1][3], a[e + stride][3], a[e + stride + 1][3],
                                    b[e][3], b[e + 1][3], b[e + stride][3], b[e + stride + 1][3]};
                out[p] = glm::vec2(*std::min_element(v, v + 8), *std::max_element(v, v + 8));
            }
        }
    });
    volume_ = &volume;
    runsTable_.clear();
}

void PostClassifiedSlices::updateRuns(const TfTable& table, int threads) {
    if (!runsTable_.empty() && runsTable_ == table.rgba) return;
    // visible[e + 1] - visible[lo]: how many entries in [lo, e] have any opacity. A value range is invisible when
    // the entries lookup() interpolates between, over the whole range, are all zero (as TfTable::maxAlphaOver).
    const std::vector<float> maxAlpha = table.maxAlphaPerValue();
    std::vector<int> visible(maxAlpha.size() + 1, 0);
    for (std::size_t e = 0; e < maxAlpha.size(); ++e) visible[e + 1] = visible[e] + (maxAlpha[e] > 0.0f ? 1 : 0);
    const double last = table.valueCount - 1;
    const double toEntry = 1.0 / table.valueStep();
    auto canSee = [&](float lo, float hi) {
        const double xlo = std::clamp((lo - table.valueMin) * toEntry, 0.0, last);
        const double xhi = std::clamp((hi - table.valueMin) * toEntry, 0.0, last);
        if (!(xlo == xlo) || !(xhi == xhi)) return true;  // NaN: let the sample decide
        const int e0 = static_cast<int>(std::floor(xlo)), e1 = static_cast<int>(std::ceil(xhi));
        return visible[e1 + 1] - visible[e0] > 0;
    };
    std::vector<std::vector<std::int32_t>> pairRuns(pairs_);
    std::vector<std::vector<std::size_t>> pairCounts(pairs_);
    parallelFor(threads, pairs_, 1, [&](int k, int) {
        std::vector<std::int32_t>& runs = pairRuns[k];
        std::vector<std::size_t>& counts = pairCounts[k];
        counts.assign(cellRows_, 0);
        for (int q = 0; q < cellRows_; ++q) {
            const glm::vec2* range = cellRange_.data() + rowIndex(k, q) * cellsPerRow_;
            const std::size_t before = runs.size();
            for (int p = 0; p < cellsPerRow_;) {
                if (!canSee(range[p].x, range[p].y)) {
                    ++p;
                    continue;
                }
                const int begin = p;
                while (p < cellsPerRow_ && canSee(range[p].x, range[p].y)) ++p;
                runs.push_back(begin);
                runs.push_back(p);
            }
            counts[q] = runs.size() - before;
        }
    });
    runStart_.assign(std::size_t(pairs_) * cellRows_ + 1, 0);
    runs_.clear();
    std::size_t at = 0;
    for (int k = 0; k < pairs_; ++k) {
        for (int q = 0; q < cellRows_; ++q) {
            runStart_[rowIndex(k, q)] = at;
            at += pairCounts[k][q];
        }
        runs_.insert(runs_.end(), pairRuns[k].begin(), pairRuns[k].end());
    }
    runStart_.back() = at;
    runsTable_ = table.rgba;
    factor(table);
}

// The row of the largest opacity gives opacity(v), the column of its largest entry the gradient's factor; the table
// is a product when every entry is their product within kFactoredTolerance and every row has the same colours (which
// the interpolated colour reads even where the opacity is 0).
void PostClassifiedSlices::factor(const TfTable& table) {
    factoredValues_.clear();
    gradientFactors_.clear();
    const int nv = table.valueCount, ng = table.gradientCount;
    if (ng < 2 || table.usesSecondDerivative()) return;
    const glm::vec4* rgba = table.rgba.data();
    int bestRow = 0, bestValue = 0;
    for (int g = 0; g < ng; ++g)
        for (int v = 0; v < nv; ++v)
            if (rgba[std::size_t(g) * nv + v].a > rgba[std::size_t(bestRow) * nv + bestValue].a) {
                bestRow = g;
                bestValue = v;
            }
    const float peak = rgba[std::size_t(bestRow) * nv + bestValue].a;
    if (!(peak > 0.0f)) return;
    std::vector<glm::vec4> values(rgba + std::size_t(bestRow) * nv, rgba + std::size_t(bestRow + 1) * nv);
    std::vector<float> factors(ng);
    for (int g = 0; g < ng; ++g) {
        factors[g] = rgba[std::size_t(g) * nv + bestValue].a / peak;
        for (int v = 0; v < nv; ++v) {
            const glm::vec4& e = rgba[std::size_t(g) * nv + v];
            const bool product = std::abs(values[v].a * factors[g] - e.a) <= kFactoredTolerance;
            if (glm::vec3(e) != glm::vec3(values[v]) || !product) return;
        }
    }
    factoredValues_ = std::move(values);
    gradientFactors_ = std::move(factors);
}

bool floatCoordinatesSuffice(const TfTable& table, double maxGradient, double minGradient) {
    auto ordinary = [](double x) {
        x = std::abs(x);
        return x == 0.0 || (x >= 1e-18 && x <= 1e18);
    };
    return ordinary(table.valueMin) && ordinary(table.valueMax) && ordinary(table.valueStep()) &&
           ordinary(table.gradientStep()) && ordinary(maxGradient) && ordinary(minGradient);
}

}  // namespace volscope::shearwarp
