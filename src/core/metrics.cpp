// Image error metrics. SSIM after Wang, Bovik, Sheikh, Simoncelli, "Image Quality Assessment: From Error
// Visibility to Structural Similarity", IEEE TIP 2004: an 11x11 Gaussian window with sigma 1.5, K1 = 0.01,
// K2 = 0.03, dynamic range 1, on Rec. 709 luminance, averaged over the windows that fit inside the image.
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/image.h"

namespace volscope {

namespace {

double luminance(const glm::dvec4& p) {
    return 0.2126 * p.r + 0.7152 * p.g + 0.0722 * p.b;
}

double meanSsim(const Image& a, const Image& b) {
    constexpr int kRadius = 5;  // 11x11 window
    constexpr double kSigma = 1.5, kC1 = 0.01 * 0.01, kC2 = 0.03 * 0.03;
    if (a.width < 2 * kRadius + 1 || a.height < 2 * kRadius + 1) {
        // Too small for a window: one window over the whole image.
        double ma = 0, mb = 0;
        const double n = double(a.pixels.size());
        for (std::size_t i = 0; i < a.pixels.size(); ++i) ma += luminance(a.pixels[i]), mb += luminance(b.pixels[i]);
        ma /= n, mb /= n;
        double va = 0, vb = 0, cov = 0;
        for (std::size_t i = 0; i < a.pixels.size(); ++i) {
            const double da = luminance(a.pixels[i]) - ma, db = luminance(b.pixels[i]) - mb;
            va += da * da, vb += db * db, cov += da * db;
        }
        va /= n, vb /= n, cov /= n;
        return ((2 * ma * mb + kC1) * (2 * cov + kC2)) / ((ma * ma + mb * mb + kC1) * (va + vb + kC2));
    }
    double weights[2 * kRadius + 1];
    double sum = 0;
    for (int i = -kRadius; i <= kRadius; ++i) sum += weights[i + kRadius] = std::exp(-0.5 * i * i / (kSigma * kSigma));
    for (double& w : weights) w /= sum;

    std::vector<double> la(a.pixels.size()), lb(b.pixels.size());
    for (std::size_t i = 0; i < la.size(); ++i) la[i] = luminance(a.pixels[i]), lb[i] = luminance(b.pixels[i]);
    // Separable Gaussian filtering of x, y, x^2, y^2, xy: horizontal pass, then vertical.
    const int w = a.width, h = a.height;
    auto filter = [&](auto value) {
        std::vector<double> horizontal(std::size_t(w) * h, 0.0), out(std::size_t(w) * h, 0.0);
        for (int y = 0; y < h; ++y)
            for (int x = kRadius; x < w - kRadius; ++x) {
                double s = 0;
                for (int d = -kRadius; d <= kRadius; ++d) s += weights[d + kRadius] * value(std::size_t(y) * w + x + d);
                horizontal[std::size_t(y) * w + x] = s;
            }
        for (int y = kRadius; y < h - kRadius; ++y)
            for (int x = kRadius; x < w - kRadius; ++x) {
                double s = 0;
                for (int d = -kRadius; d <= kRadius; ++d) s += weights[d + kRadius] * horizontal[std::size_t(y + d) * w + x];
                out[std::size_t(y) * w + x] = s;
            }
        return out;
    };
    const auto muA = filter([&](std::size_t i) { return la[i]; });
    const auto muB = filter([&](std::size_t i) { return lb[i]; });
    const auto aa = filter([&](std::size_t i) { return la[i] * la[i]; });
    const auto bb = filter([&](std::size_t i) { return lb[i] * lb[i]; });
    const auto ab = filter([&](std::size_t i) { return la[i] * lb[i]; });
    double total = 0;
    long long count = 0;
    for (int y = kRadius; y < h - kRadius; ++y)
        for (int x = kRadius; x < w - kRadius; ++x) {
            const std::size_t i = std::size_t(y) * w + x;
            const double ma = muA[i], mb = muB[i];
            const double va = aa[i] - ma * ma, vb = bb[i] - mb * mb, cov = ab[i] - ma * mb;
            total += ((2 * ma * mb + kC1) * (2 * cov + kC2)) / ((ma * ma + mb * mb + kC1) * (va + vb + kC2));
            ++count;
        }
    return total / double(count);
}

}  // namespace

ImageDifference compareImages(const Image& a, const Image& b, double tolerance) {
    if (a.width != b.width || a.height != b.height)
        throw Error("images differ in size: " + std::to_string(a.width) + "x" + std::to_string(a.height) + " vs " +
                        std::to_string(b.width) + "x" + std::to_string(b.height),
                    ExitCode::BadInput);
    if (a.empty()) throw Error("cannot compare empty images", ExitCode::BadInput);
    ImageDifference d;
    double sumSquares = 0;
    for (std::size_t i = 0; i < a.pixels.size(); ++i) {
        double worst = 0;
        for (int c = 0; c < 3; ++c) {
            const double e = std::abs(a.pixels[i][c] - b.pixels[i][c]);
            sumSquares += e * e;
            worst = std::max(worst, e);
        }
        d.maxAbs = std::max(d.maxAbs, worst);
        if (worst > tolerance) ++d.pixelsOverTolerance;
    }
    d.rmse = std::sqrt(sumSquares / (3.0 * double(a.pixels.size())));
    d.psnr = d.rmse > 0 ? -20.0 * std::log10(d.rmse) : std::numeric_limits<double>::infinity();
    d.ssim = meanSsim(a, b);
    return d;
}

bool allFiniteInUnitRange(const Image& image) {
    return std::all_of(image.pixels.begin(), image.pixels.end(), [](const glm::dvec4& p) {
        for (int c = 0; c < 4; ++c)
            if (!std::isfinite(p[c]) || p[c] < 0.0 || p[c] > 1.0) return false;
        return true;
    });
}

}  // namespace volscope
