#include "core/volume.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>

#include "core/error.h"
#include "core/voxel_grid.h"

namespace volscope {

std::string_view scalarTypeName(ScalarType type) {
    switch (type) {
        case ScalarType::UInt8: return "uint8";
        case ScalarType::Int16: return "int16";
        case ScalarType::UInt16: return "uint16";
        case ScalarType::Float32: return "float32";
    }
    return "unknown";
}

std::optional<ScalarType> parseScalarType(std::string_view name) {
    for (ScalarType t : {ScalarType::UInt8, ScalarType::Int16, ScalarType::UInt16, ScalarType::Float32})
        if (scalarTypeName(t) == name) return t;
    return std::nullopt;
}

std::size_t scalarSize(ScalarType type) {
    switch (type) {
        case ScalarType::UInt8: return 1;
        case ScalarType::Int16:
        case ScalarType::UInt16: return 2;
        case ScalarType::Float32: return 4;
    }
    return 0;
}

ScalarType scalarTypeOf(const VoxelStorage& voxels) {
    return static_cast<ScalarType>(voxels.index());
}

std::size_t voxelCountOf(const VoxelStorage& voxels) {
    return std::visit([](const auto& v) { return v.size(); }, voxels);
}

double VolumeGeometry::smallestSpacing() const {
    return std::min({spacing.x, spacing.y, spacing.z});
}

glm::dmat4 VolumeGeometry::worldFromIndex() const {
    glm::dmat4 m(1.0);
    for (int c = 0; c < 3; ++c) m[c] = glm::dvec4(direction[c] * spacing[c], 0.0);
    m[3] = glm::dvec4(origin, 1.0);
    return m;
}

glm::dmat4 VolumeGeometry::indexFromWorld() const {
    return glm::inverse(worldFromIndex());
}

glm::dvec3 VolumeGeometry::centerWorld() const {
    const glm::dvec3 centerIndex = 0.5 * (boxMinIndex() + boxMaxIndex());
    return glm::dvec3(worldFromIndex() * glm::dvec4(centerIndex, 1.0));
}

double VolumeGeometry::diagonalLength() const {
    return glm::length(glm::dvec3(dims) * spacing);
}

std::string validateGeometry(const VolumeGeometry& g) {
    for (int a = 0; a < 3; ++a) {
        if (g.dims[a] < 1 || g.dims[a] > kMaxDimension)
            return "dimension " + std::to_string(a) + " is " + std::to_string(g.dims[a]) + " (must be 1.." +
                   std::to_string(kMaxDimension) + ")";
        if (!std::isfinite(g.spacing[a]) || g.spacing[a] <= 0.0)
            return "spacing " + std::to_string(a) + " is " + std::to_string(g.spacing[a]) + " (must be > 0)";
        if (!std::isfinite(g.origin[a])) return "origin is not finite";
    }
    if (g.voxelCount() > kMaxVoxelCount)
        return "volume of " + std::to_string(g.dims.x) + "x" + std::to_string(g.dims.y) + "x" +
               std::to_string(g.dims.z) + " voxels is larger than volscope's limit of 2048^3";
    const glm::dmat3 gram = glm::transpose(g.direction) * g.direction;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
            if (std::abs(gram[c][r] - (r == c ? 1.0 : 0.0)) > 1e-4) return "direction cosines are not orthonormal";
    return {};
}

namespace {

template <class T>
ValueRange storedRange(const std::vector<T>& voxels) {
    ValueRange r{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
    for (T v : voxels) {
        const double d = static_cast<double>(v);
        if (!std::isfinite(d)) continue;
        r.min = std::min(r.min, d);
        r.max = std::max(r.max, d);
    }
    if (r.min > r.max) r = {0.0, 0.0};
    return r;
}

// Clamped in double before the conversion: a gradient magnitude beyond float's range is stored as inf, and a
// double outside int's range converted to int is undefined behaviour (found by fuzz_nifti: a large scl_slope).
int binOf(double x, double lo, double hi, int bins) {
    if (!(hi > lo)) return 0;
    const double b = (x - lo) / (hi - lo) * bins;
    if (!(b > 0.0)) return 0;  // also NaN (inf / inf)
    return b >= bins - 1 ? bins - 1 : static_cast<int>(b);
}

}  // namespace

struct Volume::StatsCache {
    std::once_flag once;
    VolumeStats stats;
};

Volume::Volume(VolumeGeometry geometry, VoxelStorage voxels, ValueMapping mapping)
    : geometry_(geometry), voxels_(std::move(voxels)), mapping_(mapping), stats_(std::make_shared<StatsCache>()) {
    if (const std::string problem = validateGeometry(geometry_); !problem.empty()) throw Error(problem);
    if (static_cast<std::int64_t>(voxelCountOf(voxels_)) != geometry_.voxelCount())
        throw Error("voxel count " + std::to_string(voxelCountOf(voxels_)) + " does not match dimensions");
    if (!std::isfinite(mapping_.slope) || !std::isfinite(mapping_.intercept) || mapping_.slope == 0.0)
        throw Error("value mapping must have a finite, non-zero slope");
    const ValueRange s = std::visit([](const auto& v) { return storedRange(v); }, voxels_);
    const double a = mapping_.apply(s.min), b = mapping_.apply(s.max);
    range_ = {std::min(a, b), std::max(a, b)};
}

double Volume::value(int i, int j, int k) const {
    return visitVoxelGrid(*this, [&](const auto& grid) { return grid.mapping.apply(grid.stored(i, j, k)); });
}

double Volume::sample(const glm::dvec3& p) const {
    return visitVoxelGrid(*this, [&](const auto& grid) { return grid.sample(p); });
}

const VolumeStats& Volume::stats() const {
    std::call_once(stats_->once, [this] {
        VolumeStats& s = stats_->stats;
        const ValueRange r = range_;
        const glm::ivec3 n = dims();
        visitVoxelGrid(*this, [&](const auto& grid) {
            // First pass: the largest gradient magnitude sets the joint histogram's upper edge.
            std::vector<float> magnitude(static_cast<std::size_t>(voxelCount()));
            double sum = 0.0;
            for (int k = 0; k < n.z; ++k)
                for (int j = 0; j < n.y; ++j)
                    for (int i = 0; i < n.x; ++i) {
                        const double m = glm::length(grid.gridGradient(i, j, k));
                        magnitude[index(i, j, k)] = static_cast<float>(m);
                        s.maxGradientMagnitude = std::max(s.maxGradientMagnitude, m);
                        sum += grid.mapping.apply(grid.stored(i, j, k));
                    }
            s.meanValue = sum / static_cast<double>(voxelCount());
            s.valueHistogram.assign(VolumeStats::kValueBins, 0);
            s.jointHistogram.assign(std::size_t(VolumeStats::kValueBins) * VolumeStats::kGradientBins, 0);
            for (int k = 0; k < n.z; ++k)
                for (int j = 0; j < n.y; ++j)
                    for (int i = 0; i < n.x; ++i) {
                        const double v = grid.mapping.apply(grid.stored(i, j, k));
                        const int vb = binOf(v, r.min, r.max, VolumeStats::kValueBins);
                        const int gb = binOf(magnitude[index(i, j, k)], 0.0, s.maxGradientMagnitude,
                                             VolumeStats::kGradientBins);
                        ++s.valueHistogram[vb];
                        ++s.jointHistogram[std::size_t(gb) * VolumeStats::kValueBins + vb];
                    }
        });
    });
    return stats_->stats;
}

std::size_t countNonFinite(const VoxelStorage& voxels) {
    if (const auto* f = std::get_if<std::vector<float>>(&voxels))
        return static_cast<std::size_t>(std::count_if(f->begin(), f->end(), [](float v) { return !std::isfinite(v); }));
    return 0;
}

std::size_t replaceNonFinite(VoxelStorage& voxels, float value) {
    std::size_t replaced = 0;
    if (auto* f = std::get_if<std::vector<float>>(&voxels))
        for (float& v : *f)
            if (!std::isfinite(v)) {
                v = value;
                ++replaced;
            }
    return replaced;
}

}  // namespace volscope
