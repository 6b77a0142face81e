#include "core/preintegration.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/optics.h"

namespace volscope {

namespace {

// Sub-segments per table entry of value change: the TF between table entries is resolved to a quarter entry.
constexpr int kSubsegmentsPerEntry = 4;

}  // namespace

glm::dvec4 PreintegrationTable::lookup(double sFront, double sBack) const {
    auto coordinate = [this](double s, int& i0, int& i1, double& f) {
        const double x = std::clamp(valueStep() > 0 ? (s - valueMin) / valueStep() : 0.0, 0.0, double(size - 1));
        i0 = std::min(static_cast<int>(x), size - 1);
        i1 = std::min(i0 + 1, size - 1);
        f = x - i0;
    };
    int f0, f1, b0, b1;
    double ff, bf;
    coordinate(sFront, f0, f1, ff);
    coordinate(sBack, b0, b1, bf);
    const glm::dvec4 a = entry(f0, b0) + (entry(f1, b0) - entry(f0, b0)) * ff;
    const glm::dvec4 b = entry(f0, b1) + (entry(f1, b1) - entry(f0, b1)) * ff;
    return a + (b - a) * bf;
}

PreintegrationTable preintegrate(const TfTable& table, double segmentLength, int size) {
    if (table.gradientCount != 1)
        throw UsageError("pre-integrated classification needs a 1D transfer function (this one has a gradient axis)");
    VS_CHECK_GT(size, 1);
    VS_CHECK_GT(segmentLength, 0.0);
    VS_CHECK_GT(table.unitDistance, 0.0);
    PreintegrationTable out;
    out.size = size;
    out.valueMin = table.valueMin;
    out.valueMax = table.valueMax;
    out.segmentLength = segmentLength;
    out.rgba.assign(std::size_t(size) * size, glm::dvec4(0.0));

    // The TF on a grid of kSubsegmentsPerEntry points per entry: colour and extinction tau (per mm), so that each
    // sub-segment costs one expm1. tau = -log1p(-alpha) / unitDistance; alpha == 1 is opaque (tau = inf).
    const int fine = (size - 1) * kSubsegmentsPerEntry + 1;
    const double fineStep = (out.valueMax - out.valueMin) / (fine - 1);
    std::vector<glm::dvec3> rgb(static_cast<std::size_t>(fine));
    std::vector<double> tau(static_cast<std::size_t>(fine));
    for (int n = 0; n < fine; ++n) {
        const glm::dvec4 c = table.lookup(out.valueMin + n * fineStep, 0.0);
        rgb[std::size_t(n)] = glm::dvec3(c);
        tau[std::size_t(n)] = c.a >= 1.0 ? std::numeric_limits<double>::infinity()
                                         : -std::log1p(-std::max(c.a, 0.0)) / table.unitDistance;
    }
    for (int back = 0; back < size; ++back)
        for (int front = 0; front < size; ++front) {
            // Positions on the fine grid of s_f and s_b; the sub-segments' midpoints lie between them.
            const double xf = double(front) * kSubsegmentsPerEntry, xb = double(back) * kSubsegmentsPerEntry;
            const int k = std::max(1, std::abs(back - front) * kSubsegmentsPerEntry);
            const double length = segmentLength / k;
            FrontToBack acc;
            for (int m = 0; m < k && acc.alpha < 1.0; ++m) {
                const double x = xf + (m + 0.5) * (xb - xf) / k;
                const int i0 = std::min(static_cast<int>(x), fine - 1), i1 = std::min(i0 + 1, fine - 1);
                const double f = x - i0;
                const double t = tau[std::size_t(i0)] + (tau[std::size_t(i1)] - tau[std::size_t(i0)]) * f;
                const glm::dvec3 c = rgb[std::size_t(i0)] + (rgb[std::size_t(i1)] - rgb[std::size_t(i0)]) * f;
                const double alpha = std::isinf(t) ? 1.0 : -std::expm1(-t * length);
                acc.add(premultiply(c, alpha));
            }
            out.rgba[std::size_t(back) * size + front] = glm::dvec4(acc.color, acc.alpha);
        }
    return out;
}

glm::dvec4 rescaleSegment(const glm::dvec4& entry, double fromLength, double toLength) {
    if (!(entry.a > 0.0) || !(toLength > 0.0)) return glm::dvec4(0.0);
    const double alpha = opacityCorrection(entry.a, toLength, fromLength);
    return glm::dvec4(glm::dvec3(entry) * (alpha / entry.a), alpha);
}

}  // namespace volscope
