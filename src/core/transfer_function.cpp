#include "core/transfer_function.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace volscope {

namespace {

// Linear interpolation through points sorted by key(p), constant beyond the ends.
template <class Point, class Key, class Value>
auto interpolateSorted(const std::vector<Point>& points, double x, Key key, Value value) {
    if (x <= key(points.front())) return value(points.front());
    if (x >= key(points.back())) return value(points.back());
    const auto upper =
        std::upper_bound(points.begin(), points.end(), x, [&](double v, const Point& p) { return v < key(p); });
    const Point& b = *upper;
    const Point& a = *(upper - 1);
    const double t = key(b) > key(a) ? (x - key(a)) / (key(b) - key(a)) : 1.0;
    return value(a) + (value(b) - value(a)) * t;
}

}  // namespace

double interpolatePoints(const std::vector<ScalarPoint>& points, double x) {
    if (points.empty()) return 0.0;
    return interpolateSorted(points, x, [](const ScalarPoint& p) { return p.x; },
                             [](const ScalarPoint& p) { return p.y; });
}

glm::dvec3 interpolateColor(const std::vector<ColorPoint>& points, double value) {
    if (points.empty()) return glm::dvec3(1.0);
    return interpolateSorted(points, value, [](const ColorPoint& p) { return p.value; },
                             [](const ColorPoint& p) { return p.rgb; });
}

double TfWidget::opacityAt(double value, double g) const {
    switch (shape) {
        case Shape::Triangle: {
            if (g < gradientMin || g > height || height <= 0.0) return 0.0;
            const double t = g / height;  // 0 at the apex, 1 at the top
            const double halfWidth = 0.5 * width * t;
            const double centerline = center + shear * t;
            if (halfWidth <= 0.0) return value == centerline ? opacity : 0.0;
            const double d = std::abs(value - centerline) / halfWidth;
            return d < 1.0 ? opacity * (1.0 - d) : 0.0;
        }
        case Shape::Rectangle:
            return (std::abs(value - center) <= 0.5 * width && g >= gradientMin && g <= height) ? opacity : 0.0;
        case Shape::Gaussian: {
            const double sv = std::max(0.5 * width, 1e-12), sg = std::max(0.5 * height, 1e-12);
            const double dv = (value - center) / sv, dg = (g - gradientCenter) / sg;
            return opacity * std::exp(-0.5 * (dv * dv + dg * dg));
        }
    }
    return 0.0;
}

glm::dvec4 TransferFunction::evaluate(double value, double g) const {
    if (is2D()) {
        // Widgets add their opacities (clamped to 1); the colour is their opacity-weighted mean.
        double alphaSum = 0.0;
        glm::dvec3 colorSum(0.0);
        for (const TfWidget& w : widgets) {
            const double a = w.opacityAt(value, g);
            alphaSum += a;
            colorSum += a * w.rgb;
        }
        if (alphaSum <= 0.0) return glm::dvec4(0.0);
        return glm::dvec4(colorSum / alphaSum, std::min(alphaSum, 1.0));
    }
    double alpha = interpolatePoints(opacityPoints, value);
    if (!gradientOpacityPoints.empty()) alpha *= interpolatePoints(gradientOpacityPoints, g);
    return glm::dvec4(interpolateColor(colorPoints, value), std::clamp(alpha, 0.0, 1.0));
}

void TransferFunction::validate(const std::string& where) const {
    auto finite = [](double v) { return std::isfinite(v); };
    for (const ColorPoint& p : colorPoints)
        if (!finite(p.value) || !finite(p.rgb.r) || !finite(p.rgb.g) || !finite(p.rgb.b))
            throw UsageError(where + ": colour point is not a finite number");
    for (const auto* list : {&opacityPoints, &gradientOpacityPoints})
        for (const ScalarPoint& p : *list)
            if (!finite(p.x) || !finite(p.y) || p.y < 0.0 || p.y > 1.0)
                throw UsageError(where + ": opacity point (" + std::to_string(p.x) + ", " + std::to_string(p.y) +
                                 ") must be finite with opacity in [0, 1]");
    auto sortedBy = [](const auto& v, auto key) {
        return std::is_sorted(v.begin(), v.end(), [&](const auto& a, const auto& b) { return key(a) < key(b); });
    };
    if (!sortedBy(colorPoints, [](const ColorPoint& p) { return p.value; }) ||
        !sortedBy(opacityPoints, [](const ScalarPoint& p) { return p.x; }) ||
        !sortedBy(gradientOpacityPoints, [](const ScalarPoint& p) { return p.x; }))
        throw UsageError(where + ": points must be sorted by value");
    if (!is2D() && opacityPoints.empty()) throw UsageError(where + ": transfer function has no opacity points");
    for (const TfWidget& w : widgets)
        if (!finite(w.center) || !finite(w.width) || !finite(w.height) || !(w.width >= 0) || !(w.height >= 0) ||
            !(w.opacity >= 0 && w.opacity <= 1))
            throw UsageError(where + ": widget has a non-finite or negative size, or opacity outside [0, 1]");
    if (!finite(unitDistance) || unitDistance < 0.0) throw UsageError(where + ": unitDistance must be >= 0");
}

glm::dvec4 TfTable::lookup(double value, double g) const {
    auto coordinate = [](double x, int count) {
        x = std::clamp(x, 0.0, double(count - 1));
        const int i0 = std::min(static_cast<int>(x), count - 1);
        return std::pair{i0, x - i0};
    };
    // Not a structured binding: the lambda below captures them, which clang before 16 refuses.
    const std::pair<int, double> v = coordinate(valueStep() > 0 ? (value - valueMin) / valueStep() : 0.0, valueCount);
    const int vi = v.first;
    const double vf = v.second;
    const int vi1 = std::min(vi + 1, valueCount - 1);
    auto row = [&](int gj) {
        const glm::dvec4 a(rgba[std::size_t(gj) * valueCount + vi]);
        const glm::dvec4 b(rgba[std::size_t(gj) * valueCount + vi1]);
        return a + (b - a) * vf;
    };
    if (gradientCount == 1) return row(0);
    const auto [gi, gf] = coordinate(gradientStep() > 0 ? g / gradientStep() : 0.0, gradientCount);
    const int gi1 = std::min(gi + 1, gradientCount - 1);
    const glm::dvec4 a = row(gi), b = row(gi1);
    return a + (b - a) * gf;
}

double TfTable::maxAlphaOver(double lo, double hi) const {
    if (valueCount <= 1 || !(valueStep() > 0)) {
        double m = 0.0;
        for (const glm::vec4& e : rgba) m = std::max(m, double(e.a));
        return m;
    }
    // Entries whose linear-interpolation support touches [lo, hi].
    const int i0 = std::clamp(static_cast<int>(std::floor((lo - valueMin) / valueStep())), 0, valueCount - 1);
    const int i1 = std::clamp(static_cast<int>(std::ceil((hi - valueMin) / valueStep())), 0, valueCount - 1);
    double m = 0.0;
    for (int j = 0; j < gradientCount; ++j)
        for (int i = i0; i <= i1; ++i) m = std::max(m, double(rgba[std::size_t(j) * valueCount + i].a));
    return m;
}

TfTable rasterize(const TransferFunction& tf, double valueMin, double valueMax, double gradientMax,
                  double unitDistance, int valueCount, int gradientCount) {
    VS_CHECK_GT(valueCount, 1);
    VS_CHECK_GT(unitDistance, 0.0);
    if (!(valueMax > valueMin)) {  // a constant volume: give the table a width so that lookups are defined
        valueMin -= 0.5;
        valueMax += 0.5;
    }
    TfTable table;
    table.valueCount = valueCount;
    table.gradientCount = tf.usesGradient() && gradientMax > 0.0 ? std::max(gradientCount, 2) : 1;
    table.valueMin = valueMin;
    table.valueMax = valueMax;
    table.gradientMax = table.gradientCount > 1 ? gradientMax : 0.0;
    table.unitDistance = unitDistance;
    table.rgba.resize(std::size_t(table.valueCount) * table.gradientCount);
    for (int j = 0; j < table.gradientCount; ++j)
        for (int i = 0; i < table.valueCount; ++i) {
            const double v = valueMin + i * table.valueStep();
            const double g = j * table.gradientStep();
            table.rgba[std::size_t(j) * table.valueCount + i] = glm::vec4(tf.evaluate(v, g));
        }
    return table;
}

}  // namespace volscope
