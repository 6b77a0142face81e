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
//
// The third axis (Kniss et al. 2002, section 4; Kindlmann & Durkin, "Semi-Automatic Generation of Transfer
// Functions for Direct Volume Rendering", VolVis 1998): a widget may weight its opacity by the second directional
// derivative along the gradient, f'' = g^T H g / |g|^2 (VoxelGrid::secondDerivative), so that at its top (high
// gradient) only samples near f'' = 0, the middle of a boundary, stay opaque, while at its bottom f'' does not
// matter. Only TFs with such a widget get the third axis (TfTable::emphasis); the others classify as before.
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
    // Boundary emphasis, the third axis: 0 (off) .. 1. The opacity is multiplied by
    //   1 - boundaryEmphasis * t * (1 - B(f'' / secondDerivativeWidth)),  B(x) = max(0, 1 - x^2)^2,
    // where t in [0, 1] is the widget's gradient position (gradientPosition()): 0 at its bottom, 1 at its top.
    // B is a compact biweight, so that beyond |f''| = secondDerivativeWidth the weight is exactly 1 - emphasis * t
    // and the table's f'' axis can end there without clamping error. secondDerivativeWidth is in data units per
    // mm^2 (HU / mm^2); suggestedSecondDerivativeWidth() gives a principled value.
    double boundaryEmphasis = 0.0;
    double secondDerivativeWidth = 1.0;

    double opacityAt(double value, double gradientMagnitude) const;  // in [0, opacity], no emphasis
    // With the third axis: opacityAt(value, g) * emphasisWeight(g, secondDerivative).
    double opacityAt(double value, double gradientMagnitude, double secondDerivative) const;
    bool usesEmphasis() const { return boundaryEmphasis > 0.0; }
    // t: triangle g / height; rectangle (g - gradientMin) / (height - gradientMin); Gaussian from one standard
    // deviation below gradientCenter (t = 0) to one above (t = 1); clamped to [0, 1].
    double gradientPosition(double gradientMagnitude) const;
    double emphasisWeight(double gradientMagnitude, double secondDerivative) const;  // in [0, 1], 1 at f'' = 0
};

// The f'' half-width that keeps a boundary's middle: for a step blurred by a Gaussian of sigmaMm (Kindlmann &
// Durkin 1998, section 4), f'' peaks at +-f'_max / (sigma sqrt(e)) one sigma either side of the middle, so this
// width fades a widget topped at |g| = f'_max = gradientAtTop to zero there.
double suggestedSecondDerivativeWidth(double gradientAtTop, double sigmaMm);

struct TransferFunction {
    std::string name;
    std::vector<ColorPoint> colorPoints;          // sorted by value
    std::vector<ScalarPoint> opacityPoints;       // (value, alpha), sorted
    std::vector<ScalarPoint> gradientOpacityPoints;  // (|gradient|, factor); empty: no gradient opacity
    // Non-empty: a 2D transfer function. The 1D points (with their gradient opacity) then add to the widgets as one
    // more layer: opacities add (clamped to 1), colours are the opacity-weighted mean (combineWidgets).
    std::vector<TfWidget> widgets;
    // Thickness in mm of the slab whose opacity the TF states; 0 means 1 mm (VTK's ScalarOpacityUnitDistance
    // default), whatever the volume's spacing (Scene::setTransferFunction).
    double unitDistance = 0.0;

    bool is2D() const { return !widgets.empty(); }
    bool usesGradient() const { return is2D() || !gradientOpacityPoints.empty(); }
    // Some widget has boundary emphasis: the TF has a third axis, f''.
    bool usesSecondDerivative() const;

    // Exact evaluation: colour (not premultiplied) and opacity per unitDistance. The two-argument form ignores
    // boundary emphasis, which equals the three-argument form at f'' = 0 and bounds it from above everywhere.
    glm::dvec4 evaluate(double value, double gradientMagnitude) const;
    glm::dvec4 evaluate(double value, double gradientMagnitude, double secondDerivative) const;
    // The 1D points alone (opacity times gradient opacity); zero when there are no opacity points.
    glm::dvec4 evaluate1D(double value, double gradientMagnitude) const;

    // Sorts points, clamps opacities and colours to [0,1]; throws UsageError naming `where` on NaN or empty colour.
    void validate(const std::string& where) const;
};

// Linear interpolation through sorted points, constant beyond the ends; 0 for no points.
double interpolatePoints(const std::vector<ScalarPoint>& points, double x);
glm::dvec3 interpolateColor(const std::vector<ColorPoint>& points, double value);

// The third axis, rasterised (only for a TF with boundary emphasis): valueCount x gradientCount x
// secondDerivativeCount RGBA entries, value fastest, then gradient, then f''. It shares the value axis of the
// TfTable that holds it (the same entries, so that per-value bounds cover both); its gradient axis spans
// [0, gradientMax] with fewer entries, and its f'' axis [-secondDerivativeMax, secondDerivativeMax], where
// secondDerivativeMax is the largest secondDerivativeWidth of the emphasised widgets (beyond it every weight is
// constant, so clamping to the edge is exact). 4096 x 32 x 17 float RGBA entries are 36 MB.
struct EmphasisTable {
    int gradientCount = 0;  // 0: no third axis
    int secondDerivativeCount = 0;
    double secondDerivativeMax = 0.0;
    std::vector<glm::vec4> rgba;

    bool empty() const { return gradientCount == 0; }
    double secondDerivativeStep() const { return 2.0 * secondDerivativeMax / (secondDerivativeCount - 1); }
};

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
    double unitDistance = 1.0;  // mm, resolved by the scene when the TF said 0 (1 mm)
    std::vector<glm::vec4> rgba;

    double valueStep() const { return (valueMax - valueMin) / (valueCount - 1); }
    double gradientStep() const { return gradientCount > 1 ? gradientMax / (gradientCount - 1) : 0.0; }
    // The TF without boundary emphasis (rgba): what renderers without the third axis classify with.
    glm::dvec4 lookup(double value, double gradientMagnitude) const;
    // With the third axis when there is one (trilinear in the emphasis table, clamped to its edges, as
    // shaders/classification.glsl's lookupTfEmphasis); without one, lookup(value, gradientMagnitude).
    glm::dvec4 lookup(double value, double gradientMagnitude, double secondDerivative) const;
    // Largest alpha over value in [lo, hi] (any gradient, any f''): empty-space skipping asks whether a region can
    // be seen. Covers the emphasis table too.
    double maxAlphaOver(double lo, double hi) const;
    // Per value entry, the largest alpha over every gradient row (and every row of the emphasis table): a sample
    // whose two neighbouring value entries are 0 here is invisible whatever its gradient and f''.
    std::vector<float> maxAlphaPerValue() const;
    // Whether every entry's colour is grey (r = g = b), in both tables: then so is every colour lookup() gives.
    bool greyColours() const;

    EmphasisTable emphasis;  // empty unless the TF uses boundary emphasis
    bool usesSecondDerivative() const { return !emphasis.empty(); }
};

// Resolution of the emphasis table's gradient and f'' axes (an odd count puts an entry at f'' = 0).
inline constexpr int kEmphasisGradientCount = 32;
inline constexpr int kEmphasisSecondDerivativeCount = 17;

// Default resolution: 4096 value entries (about 1 HU per entry over a CT's range) by 128 gradient entries.
// A TF with boundary emphasis also gets its EmphasisTable (same value entries, kEmphasisGradientCount x
// kEmphasisSecondDerivativeCount), when gradientMax > 0.
TfTable rasterize(const TransferFunction& tf, double valueMin, double valueMax, double gradientMax,
                  double unitDistance, int valueCount = 4096, int gradientCount = 128);

}  // namespace volscope
