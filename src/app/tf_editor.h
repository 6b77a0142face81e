// The transfer-function editor: Dear ImGui widgets that edit the caller's TransferFunction and say what changed
// (as ImGui's own widgets do). The editor keeps only what a UI needs between frames (which widget is selected, what
// is being dragged, where its canvases were drawn); the transfer function itself lives in the Scene.
//
// - The 1D editor: opacity points over the value histogram (log scale) and colour points on a strip below it.
// - The 2D domain: data value across, gradient magnitude up, the joint histogram (log scale) behind, and Kniss's
//   widgets on top (Kniss, Kindlmann, Hansen, "Multidimensional Transfer Functions for Interactive Volume
//   Rendering", IEEE TVCG 2002): triangle (boundary widget), rectangle, 2D Gaussian. Click selects (Shift or Ctrl
//   adds to the selection), dragging the body moves every selected widget, handles resize; a probe marker shows
//   where a probed sample lies in the domain.
#pragma once

#include <optional>
#include <set>
#include <vector>

#include <glm/glm.hpp>

#include "core/transfer_function.h"
#include "core/volume.h"

namespace volscope::app {

// Where a canvas was drawn last frame, in window pixels, and the domain it shows: lets a replay script aim the
// mouse at a (value, gradient magnitude) point, and the viewer place its markers.
struct DomainCanvas {
    glm::dvec2 minPixel{0.0}, maxPixel{0.0};  // top-left and bottom-right corners
    double valueMin = 0.0, valueMax = 1.0;
    double yMin = 0.0, yMax = 1.0;  // gradient magnitude (2D) or opacity (1D), bottom to top
    bool valid() const { return maxPixel.x > minPixel.x && maxPixel.y > minPixel.y; }
    glm::dvec2 pixelAt(double value, double y) const;
    glm::dvec2 domainAt(glm::dvec2 pixel) const;  // (value, y)
};

// A sample marked in the TF domain (dual-domain interaction): value, gradient magnitude and f''.
struct DomainMarker {
    double value = 0.0;
    double gradientMagnitude = 0.0;
    double secondDerivative = 0.0;
};

struct TfEditorState {
    std::set<int> selectedWidgets;
    int selectedOpacityPoint = -1;
    int selectedColorPoint = -1;
    bool showSecondTab = false;  // which tab was last shown: false 1D, true 2D
    std::optional<DomainMarker> marker;
    double sigmaMm = 0.0;  // boundary width from the last Kindlmann & Durkin suggestion (0: none yet)
    DomainCanvas canvas1D, canvas2D;
    void* valueHistogramTexture = nullptr;  // ImTextureIDs the viewer made from the volume's histograms
    void* jointHistogramTexture = nullptr;

    // Drag in progress (between frames).
    enum class Drag { None, Body, WidthHandle, HeightHandle, ShearHandle, GradientMinHandle, OpacityPoint, ColorPoint };
    Drag drag = Drag::None;
    int dragWidget = -1;
};

struct TfEditorResult {
    bool changed = false;      // the transfer function was edited this frame
    bool interacting = false;  // a drag is in progress (the 3D view may render coarsely)
};

// Draws the editor into the current ImGui window and edits `tf` in place. `range` is the volume's value range and
// `stats` its histograms (the 2D domain's gradient axis runs to stats.maxGradientMagnitude).
TfEditorResult drawTransferFunctionEditor(TransferFunction& tf, TfEditorState& state, const ValueRange& range,
                                          const VolumeStats& stats);

// A new widget centred on (value, gradient magnitude), sized to a tenth of the domain; the triangle has its apex at
// zero gradient as Kniss's boundary widget does.
TfWidget makeWidget(TfWidget::Shape shape, double value, double gradientMagnitude, const ValueRange& range,
                    double gradientMax);

// The log-scaled histograms as 8-bit grey images for the editor's backgrounds: value histogram kValueBins x 1,
// joint histogram kValueBins x kGradientBins with row 0 the highest gradient (so it draws with gradient up).
std::vector<unsigned char> logHistogramImage(const std::vector<std::uint64_t>& counts, int width, int height);

}  // namespace volscope::app
