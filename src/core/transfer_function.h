// Transfer functions: what colour and opacity a sample of a given value (and gradient magnitude) has.
//
// A 1D transfer function is piecewise-linear colour and opacity over the data value in data units (HU), with
// optional gradient-opacity points over gradient magnitude that scale its opacity, as in VTK and 3D Slicer.
// A 2D transfer function over (value, gradient magnitude) is a set of Kniss widgets (Kniss, Kindlmann, Hansen,
// "Multidimensional Transfer Functions for Interactive Volume Rendering", IEEE TVCG 2002).
//
// Both rasterise to one RGBA table (TfTable) that every renderer reads: the CPU renderers through
// TfTable::lookup, the GL renderers from a texture holding the same numbers (shaders/classification.glsl).
// Opacity is per unitDistance millimetres of material; see opacityCorrection() in core/optics.h.
#pragma once

#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace volscope {

struct ColorPoint {
    double value = 0.0;
    glm::dvec3 rgb{0.0};
};

struct ScalarPoint {
    double x = 0.0;  // data value, or gradient magnitude in data units per mm
    double y = 0.0;  // opacity
};

// A Kniss widget in the (value, gradient magnitude) domain.
struct TfWidget {
    enum class Shape { Triangle, Rectangle, Gaussian };
    Shape shape = Shape::Triangle;
    glm::dvec3 rgb{1.0};
    double opacity = 1.0;
    // Triangle (Kniss's boundary widget): apex at (center, 0); at gradient `height` it is `width` wide, its
    // centre moved by `shear`; opacity falls linearly from its centre line to its edges; zero below `gradientMin`.
    // Rectangle: value in [center - width/2, center + width/2], gradient in [gradientMin, height], constant.
    // Gaussian: centred at (center, gradientCenter), standard deviations width/2 and height/2.
    double center = 0.0;
    double width = 1.0;
    double height = 1.0;
    double shear = 0.0;
    double gradientMin = 0.0;
    double gradientCenter = 0.0;

    double opacityAt(double value, double gradientMagnitude) const;  // in [0, opacity]
};

struct TransferFunction {
    std::string name;
    std::vector<ColorPoint> colorPoints;          // sorted by value
    std::vector<ScalarPoint> opacityPoints;       // (value, alpha), sorted
    std::vector<ScalarPoint> gradientOpacityPoints;  // (|gradient|, factor); empty: no gradient opacity
    std::vector<TfWidget> widgets;                // non-empty: a 2D transfer function (the 1D points are ignored)
    // Thickness in mm of the slab whose opacity the TF states; 0 means the volume's smallest spacing.
    double unitDistance = 0.0;

    bool is2D() const { return !widgets.empty(); }
    bool usesGradient() const { return is2D() || !gradientOpacityPoints.empty(); }

    // Exact evaluation: colour (not premultiplied) and opacity per unitDistance.
    glm::dvec4 evaluate(double value, double gradientMagnitude) const;

    // Sorts points, clamps opacities and colours to [0,1]; throws UsageError naming `where` on NaN or empty colour.
    void validate(const std::string& where) const;
};

// Linear interpolation through sorted points, constant beyond the ends; 0 for no points.
double interpolatePoints(const std::vector<ScalarPoint>& points, double x);
glm::dvec3 interpolateColor(const std::vector<ColorPoint>& points, double value);

// The rasterised transfer function: valueCount x gradientCount RGBA entries, value fastest, colour not
// premultiplied, alpha per unitDistance. Entry (i, j) holds the TF at value valueMin + i * valueStep and
// gradient magnitude j * gradientStep (a 1D TF without gradient opacity has gradientCount == 1).
// lookup() interpolates linearly between entries, as a GL texture with LINEAR filtering and
// texcoord (index + 0.5) / count does.
struct TfTable {
    int valueCount = 0;
    int gradientCount = 1;
    double valueMin = 0.0;
    double valueMax = 1.0;
    double gradientMax = 0.0;
    double unitDistance = 1.0;  // mm, resolved from the volume when the TF said 0
    std::vector<glm::vec4> rgba;

    double valueStep() const { return (valueMax - valueMin) / (valueCount - 1); }
    double gradientStep() const { return gradientCount > 1 ? gradientMax / (gradientCount - 1) : 0.0; }
    glm::dvec4 lookup(double value, double gradientMagnitude) const;
    // Largest alpha over value in [lo, hi] (any gradient): empty-space skipping asks whether a region can be seen.
    double maxAlphaOver(double lo, double hi) const;
};

// Default resolution: 4096 value entries (about 1 HU per entry over a CT's range) by 128 gradient entries.
TfTable rasterize(const TransferFunction& tf, double valueMin, double valueMax, double gradientMax,
                  double unitDistance, int valueCount = 4096, int gradientCount = 128);

}  // namespace volscope
