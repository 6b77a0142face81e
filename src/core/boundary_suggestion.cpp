#include "core/boundary_suggestion.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "core/error.h"
#include "core/voxel_grid.h"

namespace volscope {

namespace {

int binOf(double x, double lo, double hi, int bins) {
    if (!(hi > lo)) return 0;
    return std::clamp(static_cast<int>((x - lo) / (hi - lo) * bins), 0, bins - 1);
}

// Colours for the boundaries found, lowest value first: the first two read as skin and bone on a CT (air/skin and
// soft tissue/bone are its two strongest boundaries), the rest are told apart by hue.
constexpr glm::dvec3 kBoundaryColors[] = {{0.9, 0.65, 0.5}, {1.0, 0.96, 0.88}, {0.8, 0.25, 0.2},
                                          {0.3, 0.5, 0.9},  {0.4, 0.8, 0.4},   {0.9, 0.8, 0.3}};

void checkOptions(const BoundarySuggestionOptions& o) {
    if (o.valueBins < 2 || o.valueBins > 65536 || o.gradientBins < 1 || o.gradientBins > 4096 ||
        o.secondDerivativeBins < 1 || o.secondDerivativeBins > 4096)
        throw UsageError("boundary suggestion: bins must be 2..65536 values and 1..4096 for f' and f''");
    if (std::int64_t(o.valueBins) * o.gradientBins * o.secondDerivativeBins > (std::int64_t(1) << 26))
        throw UsageError("boundary suggestion: the histogram volume would exceed 2^26 bins");
    if (!(o.width >= 0.0) || !std::isfinite(o.width)) throw UsageError("boundary suggestion: width must be >= 0 mm");
    if (!(o.peak > 0.0 && o.peak <= 1.0)) throw UsageError("boundary suggestion: peak opacity must be in (0, 1]");
    if (!std::isfinite(o.offset)) throw UsageError("boundary suggestion: offset must be finite");
    if (!(o.gradientThresholdFraction < 1.0) || !std::isfinite(o.gradientThresholdFraction))
        throw UsageError("boundary suggestion: the gradient threshold must be a fraction below 1 (negative: automatic)");
    if (!(o.minBinFraction >= 0.0 && o.minBinFraction < 1.0))
        throw UsageError("boundary suggestion: the smallest bin fraction must be in [0, 1)");
}

}  // namespace

BoundarySuggestion suggestBoundaries(const Volume& volume, const BoundarySuggestionOptions& o) {
    checkOptions(o);
    const std::size_t n = static_cast<std::size_t>(volume.voxelCount());
    const glm::ivec3 dims = volume.dims();
    const ValueRange range = volume.range();

    // Per voxel: value, f' = |gradient|, f'' (the renderers' own derivatives, core/voxel_grid.h).
    std::vector<float> value(n), first(n), second(n);
    visitVoxelGrid(volume, [&](const auto& grid) {
        for (int k = 0; k < dims.z; ++k)
            for (int j = 0; j < dims.y; ++j)
                for (int i = 0; i < dims.x; ++i) {
                    const std::size_t v = volume.index(i, j, k);
                    value[v] = static_cast<float>(grid.mapping.apply(grid.stored(i, j, k)));
                    first[v] = static_cast<float>(glm::length(grid.gridGradient(i, j, k)));
                    second[v] = static_cast<float>(grid.gridSecondDerivative(i, j, k));
                }
    });

    BoundarySuggestion s;
    HistogramVolume& hv = s.histogram;
    hv.valueBins = o.valueBins;
    hv.gradientBins = o.gradientBins;
    hv.secondDerivativeBins = o.secondDerivativeBins;
    hv.valueMin = range.min;
    hv.valueMax = range.max > range.min ? range.max : range.min + 1.0;
    hv.gradientMax = n ? *std::max_element(first.begin(), first.end()) : 0.0;
    // The f'' axis ends at the 99.9th percentile of |f''|: a few noisy voxels would otherwise stretch it so far
    // that every boundary fell into the middle bins.
    {
        std::vector<float> magnitude(n);
        for (std::size_t v = 0; v < n; ++v) magnitude[v] = std::abs(second[v]);
        const std::size_t q = std::min(n - 1, static_cast<std::size_t>(0.999 * double(n)));
        std::nth_element(magnitude.begin(), magnitude.begin() + std::ptrdiff_t(q), magnitude.end());
        hv.secondDerivativeMax = magnitude[q];
    }
    hv.counts.assign(std::size_t(hv.valueBins) * hv.gradientBins * hv.secondDerivativeBins, 0);

    // g(v), h(v): exact means of f' and f'' over the voxels of each value bin (the histogram volume's bins would
    // round them to bin centres).
    std::vector<double> sumFirst(hv.valueBins, 0.0), sumSecond(hv.valueBins, 0.0);
    s.count.assign(hv.valueBins, 0);
    for (std::size_t v = 0; v < n; ++v) {
        const int vb = binOf(value[v], hv.valueMin, hv.valueMax, hv.valueBins);
        const int gb = binOf(first[v], 0.0, hv.gradientMax, hv.gradientBins);
        const int sb = binOf(second[v], -hv.secondDerivativeMax, hv.secondDerivativeMax, hv.secondDerivativeBins);
        ++hv.counts[(std::size_t(sb) * hv.gradientBins + gb) * hv.valueBins + vb];
        ++s.count[vb];
        sumFirst[vb] += first[v];
        sumSecond[vb] += second[v];
    }

    const double nan = std::numeric_limits<double>::quiet_NaN();
    const std::uint64_t minCount =
        std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::ceil(o.minBinFraction * double(n))));
    s.value.resize(hv.valueBins);
    s.g.assign(hv.valueBins, nan);
    s.h.assign(hv.valueBins, nan);
    double maxG = 0.0, maxH = -std::numeric_limits<double>::infinity(), minH = std::numeric_limits<double>::infinity();
    int mostCommon = 0;
    for (int b = 0; b < hv.valueBins; ++b) {
        s.value[b] = hv.valueBinCenter(b);
        if (s.count[b] > s.count[mostCommon]) mostCommon = b;
        if (s.count[b] < minCount) continue;
        s.g[b] = sumFirst[b] / double(s.count[b]);
        s.h[b] = sumSecond[b] / double(s.count[b]);
        maxG = std::max(maxG, s.g[b]);
        maxH = std::max(maxH, s.h[b]);
        minH = std::min(minH, s.h[b]);
    }
    // K&D eq. 9.
    s.sigma = (maxG > 0.0 && maxH > minH) ? 2.0 * maxG / (std::sqrt(std::numbers::e) * (maxH - minH)) : 0.0;
    s.gradientThreshold = o.gradientThresholdFraction >= 0.0 ? o.gradientThresholdFraction * maxG
                          : std::isnan(s.g[mostCommon])      ? 0.0
                                                             : s.g[mostCommon];

    // p(v) (K&D eq. 8, with g_thresh) and alpha(v) = b(p(v)).
    const double width = o.width > 0.0 ? o.width : s.sigma;
    s.p.assign(hv.valueBins, nan);
    s.alpha.assign(hv.valueBins, 0.0);
    for (int b = 0; b < hv.valueBins && s.sigma > 0.0 && width > 0.0; ++b) {
        if (std::isnan(s.g[b]) || !(s.g[b] > s.gradientThreshold)) continue;
        s.p[b] = -s.sigma * s.sigma * s.h[b] / (s.g[b] - s.gradientThreshold);
        s.alpha[b] = o.peak * std::max(0.0, 1.0 - std::abs(s.p[b] - o.offset) / width);
    }

    // Bins with too few voxels to say anything (empty ones included: a ball's voxels take discrete values) get
    // their opacity by linear interpolation between the nearest bins that do, so that a renderer sampling values
    // between them sees no holes.
    {
        int previous = -1;
        for (int b = 0; b <= hv.valueBins; ++b) {
            if (b < hv.valueBins && std::isnan(s.g[b])) continue;
            if (previous >= 0 && b < hv.valueBins)
                for (int m = previous + 1; m < b; ++m)
                    s.alpha[m] = s.alpha[previous] + (s.alpha[b] - s.alpha[previous]) * double(m - previous) / (b - previous);
            previous = b;
        }
    }

    // Boundaries: runs of bins with opacity.
    for (int b = 0; b < hv.valueBins;) {
        if (!(s.alpha[b] > 0.0)) {
            ++b;
            continue;
        }
        const int start = b;
        SuggestedBoundary boundary;
        int peak = -1;  // the largest alpha among bins with data (interpolated bins lie between those)
        for (; b < hv.valueBins && s.alpha[b] > 0.0; ++b)
            if (!std::isnan(s.g[b]) && (peak < 0 || s.alpha[b] > s.alpha[peak])) peak = b;
        if (peak < 0) peak = start;
        const double binWidth = (hv.valueMax - hv.valueMin) / hv.valueBins;
        boundary.valueLow = hv.valueMin + start * binWidth;
        boundary.valueHigh = hv.valueMin + b * binWidth;
        boundary.peakValue = s.value[peak];
        boundary.peakAlpha = s.alpha[peak];
        boundary.meanGradient = s.g[peak];
        s.boundaries.push_back(boundary);
    }

    TransferFunction& tf = s.transferFunction;
    tf.name = "suggested";
    for (int b = 0; b < hv.valueBins; ++b) tf.opacityPoints.push_back({s.value[b], s.alpha[b]});
    constexpr std::size_t kColors = sizeof(kBoundaryColors) / sizeof(kBoundaryColors[0]);
    for (std::size_t i = 0; i < s.boundaries.size(); ++i) {
        const glm::dvec3 rgb = kBoundaryColors[i % kColors];
        tf.colorPoints.push_back({s.boundaries[i].valueLow, rgb});
        tf.colorPoints.push_back({s.boundaries[i].valueHigh, rgb});
    }
    if (tf.colorPoints.empty()) tf.colorPoints.push_back({hv.valueMin, glm::dvec3(1.0)});
    return s;
}

}  // namespace volscope
