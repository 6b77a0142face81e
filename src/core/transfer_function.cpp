#include "core/transfer_function.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <tuple>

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

double TfWidget::gradientPosition(double g) const {
    double t = 0.0;
    switch (shape) {
        case Shape::Triangle: t = height > 0.0 ? g / height : 1.0; break;
        case Shape::Rectangle: t = height > gradientMin ? (g - gradientMin) / (height - gradientMin) : 1.0; break;
        case Shape::Gaussian: {
            const double sd = 0.5 * height;
            t = sd > 0.0 ? (g - (gradientCenter - sd)) / (2.0 * sd) : 1.0;
            break;
        }
    }
    return std::clamp(t, 0.0, 1.0);
}

double TfWidget::emphasisWeight(double g, double secondDerivative) const {
    if (!(boundaryEmphasis > 0.0)) return 1.0;
    const double x = secondDerivativeWidth > 0.0 ? secondDerivative / secondDerivativeWidth : 0.0;
    const double b = x * x < 1.0 ? (1.0 - x * x) * (1.0 - x * x) : 0.0;
    return 1.0 - boundaryEmphasis * gradientPosition(g) * (1.0 - b);
}

double TfWidget::opacityAt(double value, double g, double secondDerivative) const {
    const double a = opacityAt(value, g);
    return a > 0.0 ? a * emphasisWeight(g, secondDerivative) : 0.0;
}

double suggestedSecondDerivativeWidth(double gradientAtTop, double sigmaMm) {
    VS_CHECK_GT(sigmaMm, 0.0);
    return gradientAtTop / (sigmaMm * std::sqrt(std::numbers::e));
}

bool TransferFunction::usesSecondDerivative() const {
    return std::any_of(widgets.begin(), widgets.end(), [](const TfWidget& w) { return w.usesEmphasis(); });
}

namespace {

// Widgets add their opacities (clamped to 1); the colour is their opacity-weighted mean. The 1D points, where there
// are any, are one more layer added the same way (layer1D: their opacity, times the gradient opacity, and colour), so
// a widget placed over a 1D preset adds to it rather than replacing it; without 1D points the layer is zero.
template <class OpacityOf>
glm::dvec4 combineWidgets(const std::vector<TfWidget>& widgets, const glm::dvec4& layer1D, OpacityOf opacityOf) {
    double alphaSum = layer1D.a;
    glm::dvec3 colorSum = layer1D.a > 0.0 ? layer1D.a * glm::dvec3(layer1D) : glm::dvec3(0.0);
    for (const TfWidget& w : widgets) {
        const double a = opacityOf(w);
        alphaSum += a;
        colorSum += a * w.rgb;
    }
    if (alphaSum <= 0.0) return glm::dvec4(0.0);
    return glm::dvec4(colorSum / alphaSum, std::min(alphaSum, 1.0));
}

}  // namespace

glm::dvec4 TransferFunction::evaluate1D(double value, double g) const {
    double alpha = interpolatePoints(opacityPoints, value);
    if (!gradientOpacityPoints.empty()) alpha *= interpolatePoints(gradientOpacityPoints, g);
    return glm::dvec4(interpolateColor(colorPoints, value), std::clamp(alpha, 0.0, 1.0));
}

glm::dvec4 TransferFunction::evaluate(double value, double g, double secondDerivative) const {
    if (!is2D()) return evaluate(value, g);
    return combineWidgets(widgets, evaluate1D(value, g),
                          [&](const TfWidget& w) { return w.opacityAt(value, g, secondDerivative); });
}

glm::dvec4 TransferFunction::evaluate(double value, double g) const {
    if (is2D()) return combineWidgets(widgets, evaluate1D(value, g), [&](const TfWidget& w) { return w.opacityAt(value, g); });
    return evaluate1D(value, g);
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
    for (const TfWidget& w : widgets)
        if (!(w.boundaryEmphasis >= 0 && w.boundaryEmphasis <= 1) || !finite(w.secondDerivativeWidth) ||
            (w.usesEmphasis() && !(w.secondDerivativeWidth > 0)))
            throw UsageError(where + ": widget's boundaryEmphasis must be in [0, 1] and its secondDerivativeWidth > 0");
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

glm::dvec4 TfTable::lookup(double value, double g, double secondDerivative) const {
    if (emphasis.empty()) return lookup(value, g);
    // Mirrors lookupTfEmphasis in shaders/classification.glsl: trilinear between the entries, each coordinate
    // clamped to its axis (the f'' axis ends where every widget's weight has become constant).
    struct Axis {
        int i0, i1;  // the entries either side
        double f;    // and the weight of i1
    };
    auto coordinate = [](double x, int count) {
        x = std::clamp(x, 0.0, double(count - 1));
        const int i0 = std::min(static_cast<int>(x), count - 1);
        return Axis{i0, std::min(i0 + 1, count - 1), x - i0};
    };
    const EmphasisTable& e = emphasis;
    const double gStep = gradientMax / (e.gradientCount - 1);
    const Axis v = coordinate(valueStep() > 0 ? (value - valueMin) / valueStep() : 0.0, valueCount);
    const Axis gr = coordinate(gStep > 0 ? g / gStep : 0.0, e.gradientCount);
    const Axis s =
        coordinate((secondDerivative + e.secondDerivativeMax) / e.secondDerivativeStep(), e.secondDerivativeCount);
    auto entry = [&](int i, int j, int k) {
        return glm::dvec4(e.rgba[(std::size_t(k) * e.gradientCount + j) * valueCount + i]);
    };
    auto bilinear = [&](int k) {
        const glm::dvec4 a = entry(v.i0, gr.i0, k) + (entry(v.i1, gr.i0, k) - entry(v.i0, gr.i0, k)) * v.f;
        const glm::dvec4 b = entry(v.i0, gr.i1, k) + (entry(v.i1, gr.i1, k) - entry(v.i0, gr.i1, k)) * v.f;
        return a + (b - a) * gr.f;
    };
    const glm::dvec4 a = bilinear(s.i0), b = bilinear(s.i1);
    return a + (b - a) * s.f;
}

std::vector<float> TfTable::maxAlphaPerValue() const {
    std::vector<float> m(std::size_t(valueCount), 0.0f);
    auto cover = [&](const std::vector<glm::vec4>& entries) {
        for (std::size_t e = 0; e < entries.size(); ++e)
            m[e % std::size_t(valueCount)] = std::max(m[e % std::size_t(valueCount)], entries[e].a);
    };
    cover(rgba);
    cover(emphasis.rgba);
    return m;
}

bool TfTable::greyColours() const {
    auto grey = [](const std::vector<glm::vec4>& entries) {
        return std::all_of(entries.begin(), entries.end(), [](const glm::vec4& e) { return e.r == e.g && e.g == e.b; });
    };
    return grey(rgba) && grey(emphasis.rgba);
}

double TfTable::maxAlphaOver(double lo, double hi) const {
    auto maxOf = [](const std::vector<glm::vec4>& entries, int count, int i0, int i1) {
        double m = 0.0;
        for (std::size_t row = 0; row * count < entries.size(); ++row)
            for (int i = i0; i <= i1; ++i) m = std::max(m, double(entries[row * count + i].a));
        return m;
    };
    if (valueCount <= 1 || !(valueStep() > 0))
        return std::max(maxOf(rgba, valueCount, 0, valueCount - 1), maxOf(emphasis.rgba, valueCount, 0, valueCount - 1));
    // Entries whose linear-interpolation support touches [lo, hi]; the emphasis table shares the value entries.
    // Clamped before the conversion: a range far wider than the table (1e-5 around denormal values) is no int.
    const auto entry = [this](double x) { return static_cast<int>(std::clamp(x, 0.0, double(valueCount - 1))); };
    const int i0 = entry(std::floor((lo - valueMin) / valueStep()));
    const int i1 = entry(std::ceil((hi - valueMin) / valueStep()));
    return std::max(maxOf(rgba, valueCount, i0, i1), maxOf(emphasis.rgba, valueCount, i0, i1));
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
    if (tf.usesSecondDerivative() && table.gradientCount > 1) {
        EmphasisTable& e = table.emphasis;
        e.gradientCount = kEmphasisGradientCount;
        e.secondDerivativeCount = kEmphasisSecondDerivativeCount;
        for (const TfWidget& w : tf.widgets)
            if (w.usesEmphasis()) e.secondDerivativeMax = std::max(e.secondDerivativeMax, w.secondDerivativeWidth);
        e.rgba.resize(std::size_t(table.valueCount) * e.gradientCount * e.secondDerivativeCount);
        const double gStep = table.gradientMax / (e.gradientCount - 1);
        // evaluate(v, g, f'') factored: each widget's opacity at (v, g) once, times its weight at (g, f'') per f''
        // entry, combined as combineWidgets does (the same products and sums, so the same numbers, 17 times cheaper).
        const std::size_t widgetCount = tf.widgets.size();
        std::vector<double> weight(widgetCount * e.secondDerivativeCount), opacity(widgetCount);
        for (int j = 0; j < e.gradientCount; ++j) {
            const double g = j * gStep;
            for (std::size_t w = 0; w < widgetCount; ++w)
                for (int k = 0; k < e.secondDerivativeCount; ++k)
                    weight[w * e.secondDerivativeCount + k] =
                        tf.widgets[w].emphasisWeight(g, -e.secondDerivativeMax + k * e.secondDerivativeStep());
            for (int i = 0; i < table.valueCount; ++i) {
                const double v = valueMin + i * table.valueStep();
                for (std::size_t w = 0; w < widgetCount; ++w) opacity[w] = tf.widgets[w].opacityAt(v, g);
                const glm::dvec4 layer1D = tf.evaluate1D(v, g);  // the 1D points have no f'' weight
                for (int k = 0; k < e.secondDerivativeCount; ++k) {
                    double alphaSum = layer1D.a;
                    glm::dvec3 colorSum = layer1D.a > 0.0 ? layer1D.a * glm::dvec3(layer1D) : glm::dvec3(0.0);
                    for (std::size_t w = 0; w < widgetCount; ++w) {
                        const double a = opacity[w] > 0.0 ? opacity[w] * weight[w * e.secondDerivativeCount + k] : 0.0;
                        alphaSum += a;
                        colorSum += a * tf.widgets[w].rgb;
                    }
                    e.rgba[(std::size_t(k) * e.gradientCount + j) * table.valueCount + i] =
                        alphaSum > 0.0 ? glm::vec4(glm::dvec4(colorSum / alphaSum, std::min(alphaSum, 1.0)))
                                       : glm::vec4(0.0f);
                }
            }
        }
    }
    return table;
}

}  // namespace volscope
