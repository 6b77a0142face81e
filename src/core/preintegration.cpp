#include "core/preintegration.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <thread>
#include <vector>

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

namespace {

// The TF on a grid of kSubsegmentsPerEntry points per entry, as colour and extinction tau (per mm), and a table with
// its fields set and its entries zero.
struct FineTf {
    std::vector<glm::dvec3> rgb;
    std::vector<double> tau;
};

FineTf fineTf(const TfTable& table, const PreintegrationTable& out) {
    // tau = -log1p(-alpha) / unitDistance; alpha == 1 is opaque (tau = inf).
    const int fine = (out.size - 1) * kSubsegmentsPerEntry + 1;
    const double fineStep = (out.valueMax - out.valueMin) / (fine - 1);
    FineTf f;
    f.rgb.resize(static_cast<std::size_t>(fine));
    f.tau.resize(static_cast<std::size_t>(fine));
    for (int n = 0; n < fine; ++n) {
        const glm::dvec4 c = table.lookup(out.valueMin + n * fineStep, 0.0);
        f.rgb[std::size_t(n)] = glm::dvec3(c);
        f.tau[std::size_t(n)] = c.a >= 1.0 ? std::numeric_limits<double>::infinity()
                                           : -std::log1p(-std::max(c.a, 0.0)) / table.unitDistance;
    }
    return f;
}

PreintegrationTable emptyTable(const TfTable& table, double segmentLength, int size) {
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
    return out;
}

// The s_f == s_b limit: one point sample, alpha' = 1 - exp(-tau(s) L), colour c(s) alpha'.
glm::dvec4 pointSample(const FineTf& f, int fineIndex, double segmentLength) {
    const double t = f.tau[std::size_t(fineIndex)];
    const double alpha = std::isinf(t) ? 1.0 : -std::expm1(-t * segmentLength);
    return premultiply(f.rgb[std::size_t(fineIndex)], alpha);
}

// "Under" for premultiplied segments: `front` composited in front of `back` (associative, as FrontToBack::add).
glm::dvec4 under(const glm::dvec4& front, const glm::dvec4& back) {
    const double transmittance = 1.0 - front.a;
    return glm::dvec4(glm::dvec3(front) + transmittance * glm::dvec3(back), front.a + transmittance * back.a);
}

}  // namespace

PreintegrationTable preintegrateReference(const TfTable& table, double segmentLength, int size) {
    PreintegrationTable out = emptyTable(table, segmentLength, size);
    const FineTf fineTable = fineTf(table, out);
    const std::vector<glm::dvec3>& rgb = fineTable.rgb;
    const std::vector<double>& tau = fineTable.tau;
    const int fine = int(tau.size());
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

PreintegrationTable preintegrate(const TfTable& table, double segmentLength, int size, int threads) {
    PreintegrationTable out = emptyTable(table, segmentLength, size);
    const FineTf f = fineTf(table, out);
    // Fine cells c = [c, c + 1] of the fine grid, and their midpoints' colour and extinction (the TF is linear
    // between fine points, so the midpoint is the mean; an opaque end makes the cell opaque).
    const int cells = (size - 1) * kSubsegmentsPerEntry;
    std::vector<glm::dvec3> cellRgb(static_cast<std::size_t>(cells));
    std::vector<double> cellTau(static_cast<std::size_t>(cells));
    for (int c = 0; c < cells; ++c) {
        const double t0 = f.tau[std::size_t(c)], t1 = f.tau[std::size_t(c) + 1];
        cellTau[std::size_t(c)] = std::isinf(t0) || std::isinf(t1) ? std::numeric_limits<double>::infinity()
                                                                    : t0 + (t1 - t0) * 0.5;
        cellRgb[std::size_t(c)] = f.rgb[std::size_t(c)] + (f.rgb[std::size_t(c) + 1] - f.rgb[std::size_t(c)]) * 0.5;
    }
    for (int i = 0; i < size; ++i)
        out.rgba[std::size_t(i) * size + i] = pointSample(f, i * kSubsegmentsPerEntry, segmentLength);

    // One value gap delta = |b - f| at a time: its K = 4 delta sub-segments all have the length L / K, so every cell
    // has one premultiplied sample for this gap, and entry (f, f +- delta) is the "under" composite of the K cells
    // between the two values: a window of K consecutive cells. Windows of a fixed length are composited from blocks
    // of K cells (the block-based sliding-window aggregation): a window that starts inside a block is the suffix of
    // that block in front of the prefix of the next, both accumulated once per block. O(cells) per gap and O(N^2)
    // for the table, where compositing each window afresh was O(N^3); every step is an "under" of segments (no
    // subtraction, no exp of a sum), so it stays within double rounding of the sequential composite
    // (preintegrateReference, tests/slicing_test.cpp).
    auto gap = [&](int delta, std::vector<glm::dvec4>& sample, std::vector<glm::dvec4>& suffix,
                   std::vector<glm::dvec4>& prefix) {
        const int k = delta * kSubsegmentsPerEntry;
        const double length = segmentLength / k;
        for (int c = 0; c < cells; ++c) {
            const double t = cellTau[std::size_t(c)];
            const double alpha = std::isinf(t) ? 1.0 : -std::expm1(-t * length);
            sample[std::size_t(c)] = premultiply(cellRgb[std::size_t(c)], alpha);
        }
        // Front to back (s_f < s_b) the cells in increasing order; back to front the same cells reversed.
        for (int reversed = 0; reversed < 2; ++reversed) {
            auto cell = [&](int i) -> const glm::dvec4& {
                return sample[std::size_t(reversed ? cells - 1 - i : i)];
            };
            for (int blockStart = 0; blockStart < cells; blockStart += k) {
                const int blockEnd = std::min(cells, blockStart + k);
                prefix[std::size_t(blockStart)] = cell(blockStart);
                for (int i = blockStart + 1; i < blockEnd; ++i)
                    prefix[std::size_t(i)] = under(prefix[std::size_t(i) - 1], cell(i));
                suffix[std::size_t(blockEnd) - 1] = cell(blockEnd - 1);
                for (int i = blockEnd - 2; i >= blockStart; --i)
                    suffix[std::size_t(i)] = under(cell(i), suffix[std::size_t(i) + 1]);
            }
            for (int start = 0; start + k <= cells; start += kSubsegmentsPerEntry) {
                const glm::dvec4 window = start % k == 0 ? suffix[std::size_t(start)]
                                                         : under(suffix[std::size_t(start)],
                                                                 prefix[std::size_t(start + k - 1)]);
                // The window from cell `start` (in this direction's order) covers entries a -> a + delta.
                const int a = start / kSubsegmentsPerEntry;
                const int front = reversed ? size - 1 - a : a, back = reversed ? front - delta : front + delta;
                out.rgba[std::size_t(back) * size + front] = window;
            }
        }
    };
    // Gaps are independent and write disjoint entries: the result does not depend on the thread count. A worker per 32
    // gaps at most: a 64-entry table took longer on two threads than on one (docs/BENCHMARKS.md, "Pre-integration").
    const int hardware = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    const int workers = std::clamp(threads > 0 ? threads : hardware, 1, std::max(1, (size - 1) / 32));
    std::atomic<int> next{1};
    auto work = [&] {
        std::vector<glm::dvec4> sample(static_cast<std::size_t>(cells)), suffix(sample.size()), prefix(sample.size());
        for (int delta = next.fetch_add(1); delta < size; delta = next.fetch_add(1)) gap(delta, sample, suffix, prefix);
    };
    std::vector<std::thread> pool;
    for (int w = 1; w < workers; ++w) pool.emplace_back(work);
    work();
    for (std::thread& t : pool) t.join();
    return out;
}

glm::dvec4 rescaleSegment(const glm::dvec4& entry, double fromLength, double toLength) {
    if (!(entry.a > 0.0) || !(toLength > 0.0)) return glm::dvec4(0.0);
    const double alpha = opacityCorrection(entry.a, toLength, fromLength);
    return glm::dvec4(glm::dvec3(entry) * (alpha / entry.a), alpha);
}

}  // namespace volscope
