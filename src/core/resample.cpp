#include "core/resample.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/error.h"

namespace volscope {

namespace {

// Where one output index samples one input axis: the two neighbours and the weight of the second.
struct AxisTap {
    std::size_t i0 = 0, i1 = 0;
    double t = 0.0;
};

std::vector<AxisTap> axisTaps(int from, int to) {
    std::vector<AxisTap> taps(static_cast<std::size_t>(to));
    const double scale = double(from) / double(to);
    for (int i = 0; i < to; ++i) {
        // (i + 0.5) * n / m - 0.5, clamped to [0, n - 1] (resample.h).
        const double p = std::clamp((i + 0.5) * scale - 0.5, 0.0, double(from - 1));
        const int lo = std::min(static_cast<int>(std::floor(p)), std::max(from - 2, 0));
        AxisTap& tap = taps[std::size_t(i)];
        tap.i0 = std::size_t(lo);
        tap.i1 = std::size_t(std::min(lo + 1, from - 1));
        tap.t = p - lo;
    }
    return taps;
}

template <class T>
T storedFrom(double v) {
    if constexpr (std::is_integral_v<T>) {
        const double r = std::round(v);
        const double lo = double(std::numeric_limits<T>::lowest()), hi = double(std::numeric_limits<T>::max());
        return static_cast<T>(std::clamp(r, lo, hi));
    } else {
        return static_cast<T>(v);
    }
}

template <class T>
std::vector<T> resampleVoxels(const std::vector<T>& in, const glm::ivec3& from, const glm::ivec3& to) {
    const std::vector<AxisTap> tx = axisTaps(from.x, to.x), ty = axisTaps(from.y, to.y), tz = axisTaps(from.z, to.z);
    std::vector<T> out(std::size_t(to.x) * std::size_t(to.y) * std::size_t(to.z));
    const std::size_t rowIn = std::size_t(from.x), sliceIn = rowIn * std::size_t(from.y);
    const std::size_t rows = std::size_t(to.y) * std::size_t(to.z);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows), [&](const tbb::blocked_range<std::size_t>& range) {
        for (std::size_t row = range.begin(); row != range.end(); ++row) {
            const AxisTap& y = ty[row % std::size_t(to.y)];
            const AxisTap& z = tz[row / std::size_t(to.y)];
            const T* r00 = in.data() + z.i0 * sliceIn + y.i0 * rowIn;
            const T* r01 = in.data() + z.i0 * sliceIn + y.i1 * rowIn;
            const T* r10 = in.data() + z.i1 * sliceIn + y.i0 * rowIn;
            const T* r11 = in.data() + z.i1 * sliceIn + y.i1 * rowIn;
            T* o = out.data() + row * std::size_t(to.x);
            // The order of Volume::sample (x, then y, then z) with the same a + (b - a) t, so that a weight of 0
            // gives the input value exactly: the same size is a copy.
            auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
            for (int i = 0; i < to.x; ++i) {
                const AxisTap& x = tx[std::size_t(i)];
                const double c00 = lerp(double(r00[x.i0]), double(r00[x.i1]), x.t);
                const double c01 = lerp(double(r01[x.i0]), double(r01[x.i1]), x.t);
                const double c10 = lerp(double(r10[x.i0]), double(r10[x.i1]), x.t);
                const double c11 = lerp(double(r11[x.i0]), double(r11[x.i1]), x.t);
                o[i] = storedFrom<T>(lerp(lerp(c00, c01, y.t), lerp(c10, c11, y.t), z.t));
            }
        }
    });
    return out;
}

std::string dimsText(const glm::ivec3& d) {
    return std::to_string(d.x) + "x" + std::to_string(d.y) + "x" + std::to_string(d.z);
}

}  // namespace

VolumeGeometry resampledGeometry(const VolumeGeometry& geometry, const glm::ivec3& dims) {
    for (int a = 0; a < 3; ++a)
        if (dims[a] < 1 || dims[a] > kMaxDimension)
            throw UsageError("resample size " + dimsText(dims) + ": each axis must be 1.." +
                             std::to_string(kMaxDimension));
    if (std::int64_t{dims.x} * dims.y * dims.z > kMaxVoxelCount)
        throw UsageError("resample size " + dimsText(dims) + " is over the " + std::to_string(kMaxVoxelCount) +
                         " voxels volscope accepts");
    VolumeGeometry g = geometry;
    g.dims = dims;
    g.spacing = geometry.spacing * glm::dvec3(geometry.dims) / glm::dvec3(dims);
    // The box's corner, origin - direction * spacing / 2, stays where it was.
    g.origin = geometry.origin + geometry.direction * (0.5 * (g.spacing - geometry.spacing));
    return g;
}

Volume resampleTrilinear(const Volume& volume, const glm::ivec3& dims) {
    const VolumeGeometry geometry = resampledGeometry(volume.geometry(), dims);
    VoxelStorage voxels = std::visit(
        [&](const auto& in) -> VoxelStorage { return resampleVoxels(in, volume.dims(), dims); }, volume.voxels());
    Volume out(geometry, std::move(voxels), volume.valueMapping());
    out.description = volume.description;
    out.modality = volume.modality;
    out.notes = volume.notes;
    if (dims != volume.dims())
        out.notes.push_back("resampled trilinearly from " + dimsText(volume.dims()) + " to " + dimsText(dims));
    return out;
}

}  // namespace volscope
