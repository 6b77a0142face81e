#include "app/tf_editor.h"

#include <algorithm>
#include <cmath>
#include <iterator>

#include <imgui.h>

namespace volscope::app {

namespace {

constexpr float kHandleRadius = 5.0f;  // pixels: how near the mouse must be to pick a point or a handle
constexpr float kCanvas1DHeight = 120.0f;
constexpr float kColorStripHeight = 18.0f;

ImVec2 toIm(glm::dvec2 p) { return ImVec2(float(p.x), float(p.y)); }
glm::dvec2 fromIm(ImVec2 p) { return {p.x, p.y}; }
ImU32 colorU32(const glm::dvec3& rgb, double alpha) {
    return ImGui::ColorConvertFloat4ToU32(ImVec4(float(rgb.r), float(rgb.g), float(rgb.b), float(alpha)));
}
bool near(glm::dvec2 a, glm::dvec2 b, double radius = kHandleRadius + 2.0) { return glm::length(a - b) <= radius; }

// The canvas an InvisibleButton just covered, with its domain.
DomainCanvas placeCanvas(const char* id, float height, double valueMin, double valueMax, double yMin, double yMax) {
    const ImVec2 origin = ImGui::GetCursorScreenPos();
    const float width = std::max(ImGui::GetContentRegionAvail().x, 50.0f);
    ImGui::InvisibleButton(id, ImVec2(width, height),
                           ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight);
    DomainCanvas c;
    c.minPixel = {origin.x, origin.y};
    c.maxPixel = {origin.x + width, origin.y + height};
    c.valueMin = valueMin;
    c.valueMax = valueMax > valueMin ? valueMax : valueMin + 1.0;
    c.yMin = yMin;
    c.yMax = yMax > yMin ? yMax : yMin + 1.0;
    return c;
}

// ---- 1D: opacity points over the value histogram, colour points below -----------------------------------------

bool edit1D(TransferFunction& tf, TfEditorState& s, const ValueRange& range, bool& interacting) {
    bool changed = false;
    ImGuiIO& io = ImGui::GetIO();
    ImDrawList* draw = ImGui::GetWindowDrawList();
    if (tf.is2D()) ImGui::TextDisabled("With the 2D widgets: these points add to them (opacities add).");

    s.canvas1D = placeCanvas("##opacity", kCanvas1DHeight, range.min, range.max, 0.0, 1.0);
    const DomainCanvas& c = s.canvas1D;
    const bool hovered = ImGui::IsItemHovered(), active = ImGui::IsItemActive();
    draw->AddRectFilled(toIm(c.minPixel), toIm(c.maxPixel), IM_COL32(20, 20, 24, 255));
    if (s.valueHistogramTexture)
        draw->AddImage(s.valueHistogramTexture, toIm(c.minPixel), toIm(c.maxPixel), ImVec2(0, 0), ImVec2(1, 1),
                       IM_COL32(110, 110, 130, 255));
    auto& points = tf.opacityPoints;
    for (std::size_t i = 0; i + 1 < points.size(); ++i)
        draw->AddLine(toIm(c.pixelAt(points[i].x, points[i].y)), toIm(c.pixelAt(points[i + 1].x, points[i + 1].y)),
                      IM_COL32(255, 255, 255, 230), 1.5f);
    for (std::size_t i = 0; i < points.size(); ++i)
        draw->AddCircleFilled(toIm(c.pixelAt(points[i].x, points[i].y)), kHandleRadius,
                              int(i) == s.selectedOpacityPoint ? IM_COL32(255, 200, 40, 255) : IM_COL32(240, 240, 240, 255));

    const glm::dvec2 mouse = fromIm(io.MousePos);
    auto pick = [&]() {
        for (std::size_t i = 0; i < points.size(); ++i)
            if (near(mouse, c.pixelAt(points[i].x, points[i].y))) return int(i);
        return -1;
    };
    if (hovered && ImGui::IsMouseClicked(ImGuiMouseButton_Left)) {
        int i = pick();
        if (i < 0) {  // a new point under the mouse, kept sorted
            const glm::dvec2 d = c.domainAt(mouse);
            ScalarPoint p{d.x, std::clamp(d.y, 0.0, 1.0)};
            auto at = std::upper_bound(points.begin(), points.end(), p.x,
                                       [](double v, const ScalarPoint& q) { return v < q.x; });
            i = int(std::distance(points.begin(), points.insert(at, p)));
            changed = true;
        }
        s.selectedOpacityPoint = i;
        s.drag = TfEditorState::Drag::OpacityPoint;
    }
    if (hovered && ImGui::IsMouseClicked(ImGuiMouseButton_Right)) {
        const int i = pick();
        if (i >= 0 && points.size() > 2) {
            points.erase(points.begin() + i);
            s.selectedOpacityPoint = -1;
            changed = true;
        }
    }
    if (active && s.drag == TfEditorState::Drag::OpacityPoint && s.selectedOpacityPoint >= 0 &&
        s.selectedOpacityPoint < int(points.size()) && ImGui::IsMouseDragging(ImGuiMouseButton_Left, 0.0f)) {
        const int i = s.selectedOpacityPoint;
        const glm::dvec2 d = c.domainAt(mouse);
        // A point stays between its neighbours, so the list stays sorted.
        const double lo = i > 0 ? points[i - 1].x : c.valueMin - 1e9;
        const double hi = i + 1 < int(points.size()) ? points[i + 1].x : c.valueMax + 1e9;
        points[i] = {std::clamp(d.x, lo, hi), std::clamp(d.y, 0.0, 1.0)};
        changed = interacting = true;
    }

    // The colour strip.
    const ImVec2 stripOrigin = ImGui::GetCursorScreenPos();
    const float stripWidth = float(c.maxPixel.x - c.minPixel.x);
    ImGui::InvisibleButton("##colors", ImVec2(stripWidth, kColorStripHeight),
                           ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight);
    const bool stripHovered = ImGui::IsItemHovered(), stripActive = ImGui::IsItemActive();
    auto& colors = tf.colorPoints;
    const int segments = 64;
    for (int k = 0; k < segments; ++k) {
        const double v0 = c.valueMin + (c.valueMax - c.valueMin) * k / segments;
        const double v1 = c.valueMin + (c.valueMax - c.valueMin) * (k + 1) / segments;
        const ImU32 a = colorU32(interpolateColor(colors, v0), 1.0), b = colorU32(interpolateColor(colors, v1), 1.0);
        draw->AddRectFilledMultiColor(ImVec2(stripOrigin.x + stripWidth * k / segments, stripOrigin.y),
                                      ImVec2(stripOrigin.x + stripWidth * (k + 1) / segments,
                                             stripOrigin.y + kColorStripHeight),
                                      a, b, b, a);
    }
    auto colorPixel = [&](double v) {
        return glm::dvec2(c.pixelAt(v, 0.0).x, stripOrigin.y + 0.5 * kColorStripHeight);
    };
    for (std::size_t i = 0; i < colors.size(); ++i) {
        const glm::dvec2 p = colorPixel(colors[i].value);
        draw->AddCircleFilled(toIm(p), kHandleRadius, colorU32(colors[i].rgb, 1.0));
        draw->AddCircle(toIm(p), kHandleRadius + 1, int(i) == s.selectedColorPoint ? IM_COL32(255, 200, 40, 255)
                                                                                 : IM_COL32(0, 0, 0, 255));
    }
    auto pickColor = [&]() {
        for (std::size_t i = 0; i < colors.size(); ++i)
            if (near(mouse, colorPixel(colors[i].value))) return int(i);
        return -1;
    };
    if (stripHovered && ImGui::IsMouseClicked(ImGuiMouseButton_Left)) {
        int i = pickColor();
        if (i < 0) {
            const double v = c.domainAt(mouse).x;
            ColorPoint p{v, interpolateColor(colors, v)};
            auto at = std::upper_bound(colors.begin(), colors.end(), v,
                                       [](double x, const ColorPoint& q) { return x < q.value; });
            i = int(std::distance(colors.begin(), colors.insert(at, p)));
            changed = true;
        }
        s.selectedColorPoint = i;
        s.drag = TfEditorState::Drag::ColorPoint;
    }
    if (stripHovered && ImGui::IsMouseClicked(ImGuiMouseButton_Right)) {
        const int i = pickColor();
        if (i >= 0 && colors.size() > 1) {
            colors.erase(colors.begin() + i);
            s.selectedColorPoint = -1;
            changed = true;
        }
    }
    if (stripActive && s.drag == TfEditorState::Drag::ColorPoint && s.selectedColorPoint >= 0 &&
        s.selectedColorPoint < int(colors.size()) && ImGui::IsMouseDragging(ImGuiMouseButton_Left, 0.0f)) {
        const int i = s.selectedColorPoint;
        const double lo = i > 0 ? colors[i - 1].value : c.valueMin - 1e9;
        const double hi = i + 1 < int(colors.size()) ? colors[i + 1].value : c.valueMax + 1e9;
        colors[i].value = std::clamp(c.domainAt(mouse).x, lo, hi);
        changed = interacting = true;
    }
    ImGui::TextDisabled("click: add point, drag: move, right-click: delete");

    if (s.selectedOpacityPoint >= 0 && s.selectedOpacityPoint < int(points.size())) {
        ScalarPoint& p = points[s.selectedOpacityPoint];
        float xy[2] = {float(p.x), float(p.y)};
        if (ImGui::DragFloat2("value, opacity", xy, 1.0f)) {
            const int i = s.selectedOpacityPoint;
            const double lo = i > 0 ? points[i - 1].x : -1e30, hi = i + 1 < int(points.size()) ? points[i + 1].x : 1e30;
            p = {std::clamp(double(xy[0]), lo, hi), std::clamp(double(xy[1]), 0.0, 1.0)};
            changed = true;
        }
    }
    if (s.selectedColorPoint >= 0 && s.selectedColorPoint < int(colors.size())) {
        ColorPoint& p = colors[s.selectedColorPoint];
        float rgb[3] = {float(p.rgb.r), float(p.rgb.g), float(p.rgb.b)};
        if (ImGui::ColorEdit3("point colour", rgb)) {
            p.rgb = {rgb[0], rgb[1], rgb[2]};
            changed = true;
        }
    }
    return changed;
}

// ---- 2D: Kniss widgets over the joint histogram -----------------------------------------------------------------

// The outline of a widget in pixels (triangle: apex, top-left, top-right; rectangle: four corners; Gaussian: an
// ellipse at one standard deviation).
std::vector<glm::dvec2> outline(const TfWidget& w, const DomainCanvas& c) {
    std::vector<glm::dvec2> p;
    switch (w.shape) {
        case TfWidget::Shape::Triangle:
            p = {c.pixelAt(w.center, 0.0), c.pixelAt(w.center + w.shear - 0.5 * w.width, w.height),
                 c.pixelAt(w.center + w.shear + 0.5 * w.width, w.height)};
            break;
        case TfWidget::Shape::Rectangle:
            p = {c.pixelAt(w.center - 0.5 * w.width, w.gradientMin), c.pixelAt(w.center - 0.5 * w.width, w.height),
                 c.pixelAt(w.center + 0.5 * w.width, w.height), c.pixelAt(w.center + 0.5 * w.width, w.gradientMin)};
            break;
        case TfWidget::Shape::Gaussian:
            for (int k = 0; k < 40; ++k) {
                const double t = 2.0 * M_PI * k / 40;
                p.push_back(c.pixelAt(w.center + 0.5 * w.width * std::cos(t),
                                      w.gradientCenter + 0.5 * w.height * std::sin(t)));
            }
            break;
    }
    return p;
}

bool insidePolygon(const std::vector<glm::dvec2>& poly, glm::dvec2 q) {
    bool inside = false;
    for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
        const glm::dvec2 a = poly[i], b = poly[j];
        if ((a.y > q.y) != (b.y > q.y) && q.x < (b.x - a.x) * (q.y - a.y) / (b.y - a.y) + a.x) inside = !inside;
    }
    return inside;
}

struct Handle {
    TfEditorState::Drag kind;
    glm::dvec2 domain;  // (value, gradient magnitude)
};

std::vector<Handle> handles(const TfWidget& w) {
    using D = TfEditorState::Drag;
    switch (w.shape) {
        case TfWidget::Shape::Triangle: {
            const double gMinCenter = w.height > 0 ? w.center + w.shear * w.gradientMin / w.height : w.center;
            return {{D::WidthHandle, {w.center + w.shear + 0.5 * w.width, w.height}},
                    {D::ShearHandle, {w.center + w.shear, w.height}},
                    {D::GradientMinHandle, {gMinCenter, w.gradientMin}}};
        }
        case TfWidget::Shape::Rectangle:
            return {{D::WidthHandle, {w.center + 0.5 * w.width, w.height}},
                    {D::GradientMinHandle, {w.center, w.gradientMin}}};
        case TfWidget::Shape::Gaussian:
            return {{D::WidthHandle, {w.center + 0.5 * w.width, w.gradientCenter}},
                    {D::HeightHandle, {w.center, w.gradientCenter + 0.5 * w.height}}};
    }
    return {};
}

// Moves a handle of `w` to the domain point d.
void dragHandle(TfWidget& w, TfEditorState::Drag kind, glm::dvec2 d) {
    using D = TfEditorState::Drag;
    const double g = std::max(d.y, 0.0);
    switch (kind) {
        case D::WidthHandle:
            if (w.shape == TfWidget::Shape::Gaussian) {
                w.width = 2.0 * std::abs(d.x - w.center);
            } else {
                const double axis = w.shape == TfWidget::Shape::Triangle ? w.center + w.shear : w.center;
                w.width = 2.0 * std::abs(d.x - axis);
                w.height = std::max(g, w.gradientMin);
            }
            break;
        case D::HeightHandle: w.height = 2.0 * std::abs(d.y - w.gradientCenter); break;
        case D::ShearHandle: w.shear = d.x - w.center; break;
        case D::GradientMinHandle: w.gradientMin = std::clamp(g, 0.0, w.height); break;
        default: break;
    }
}

void moveBody(TfWidget& w, double dv, double dg) {
    w.center += dv;
    switch (w.shape) {
        case TfWidget::Shape::Triangle: break;  // the apex stays at zero gradient: a boundary widget
        case TfWidget::Shape::Rectangle: {
            const double shift = std::max(dg, -w.gradientMin);
            w.gradientMin += shift;
            w.height += shift;
            break;
        }
        case TfWidget::Shape::Gaussian: w.gradientCenter = std::max(0.0, w.gradientCenter + dg); break;
    }
}

const char* shapeName(TfWidget::Shape s) {
    switch (s) {
        case TfWidget::Shape::Triangle: return "triangle";
        case TfWidget::Shape::Rectangle: return "rectangle";
        case TfWidget::Shape::Gaussian: return "gaussian";
    }
    return "?";
}

bool edit2D(TransferFunction& tf, TfEditorState& s, const ValueRange& range, const VolumeStats& stats,
            bool& interacting) {
    bool changed = false;
    ImGuiIO& io = ImGui::GetIO();
    ImDrawList* draw = ImGui::GetWindowDrawList();
    auto& widgets = tf.widgets;
    const double gradientMax = stats.maxGradientMagnitude > 0 ? stats.maxGradientMagnitude : 1.0;

    // Adding: at the probe marker when there is one, else the middle of the domain.
    const double addValue = s.marker ? s.marker->value : 0.5 * (range.min + range.max);
    const double addGradient = s.marker ? s.marker->gradientMagnitude : 0.25 * gradientMax;
    for (auto shape : {TfWidget::Shape::Triangle, TfWidget::Shape::Rectangle, TfWidget::Shape::Gaussian}) {
        if (shape != TfWidget::Shape::Triangle) ImGui::SameLine();
        const std::string label = std::string("+ ") + shapeName(shape);
        if (ImGui::Button(label.c_str())) {
            widgets.push_back(makeWidget(shape, addValue, addGradient, range, gradientMax));
            s.selectedWidgets = {int(widgets.size()) - 1};
            changed = true;
        }
    }
    ImGui::SameLine();
    const bool deleteKey = !io.WantTextInput && ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Delete), false);
    if ((ImGui::Button("delete") || deleteKey) && !s.selectedWidgets.empty()) {
        for (auto it = s.selectedWidgets.rbegin(); it != s.selectedWidgets.rend(); ++it)
            if (*it >= 0 && *it < int(widgets.size())) widgets.erase(widgets.begin() + *it);
        s.selectedWidgets.clear();
        changed = true;
    }

    s.canvas2D = placeCanvas("##domain", 200.0f, range.min, range.max, 0.0, gradientMax);
    const DomainCanvas& c = s.canvas2D;
    const bool hovered = ImGui::IsItemHovered(), active = ImGui::IsItemActive();
    draw->AddRectFilled(toIm(c.minPixel), toIm(c.maxPixel), IM_COL32(15, 15, 20, 255));
    if (s.jointHistogramTexture)
        draw->AddImage(s.jointHistogramTexture, toIm(c.minPixel), toIm(c.maxPixel), ImVec2(0, 0), ImVec2(1, 1),
                       IM_COL32(150, 150, 170, 255));
    draw->PushClipRect(toIm(c.minPixel), toIm(c.maxPixel), true);
    for (std::size_t i = 0; i < widgets.size(); ++i) {
        const TfWidget& w = widgets[i];
        std::vector<ImVec2> poly;
        for (glm::dvec2 p : outline(w, c)) poly.push_back(toIm(p));
        const bool selected = s.selectedWidgets.count(int(i)) > 0;
        draw->AddConvexPolyFilled(poly.data(), int(poly.size()), colorU32(w.rgb, 0.25 + 0.35 * w.opacity));
        draw->AddPolyline(poly.data(), int(poly.size()), selected ? IM_COL32(255, 200, 40, 255) : IM_COL32(230, 230, 230, 200),
                          ImDrawFlags_Closed, selected ? 2.0f : 1.0f);
        if (w.shape != TfWidget::Shape::Gaussian && w.gradientMin > 0) {
            const double lo = w.shape == TfWidget::Shape::Triangle ? w.center + w.shear * w.gradientMin / w.height - 0.5 * w.width * w.gradientMin / w.height : w.center - 0.5 * w.width;
            const double hi = w.shape == TfWidget::Shape::Triangle ? lo + w.width * w.gradientMin / w.height : w.center + 0.5 * w.width;
            draw->AddLine(toIm(c.pixelAt(lo, w.gradientMin)), toIm(c.pixelAt(hi, w.gradientMin)), IM_COL32(255, 120, 80, 220), 1.5f);
        }
        if (selected)
            for (const Handle& h : handles(w))
                draw->AddRectFilled(toIm(c.pixelAt(h.domain.x, h.domain.y) - glm::dvec2(kHandleRadius - 1)),
                                    toIm(c.pixelAt(h.domain.x, h.domain.y) + glm::dvec2(kHandleRadius - 1)),
                                    IM_COL32(255, 200, 40, 255));
    }
    if (s.marker) {
        const glm::dvec2 p = glm::clamp(c.pixelAt(s.marker->value, s.marker->gradientMagnitude), c.minPixel, c.maxPixel);
        draw->AddCircle(toIm(p), 6.0f, IM_COL32(255, 255, 0, 255), 16, 2.0f);
        draw->AddLine(toIm(p - glm::dvec2(10, 0)), toIm(p + glm::dvec2(10, 0)), IM_COL32(255, 255, 0, 255));
        draw->AddLine(toIm(p - glm::dvec2(0, 10)), toIm(p + glm::dvec2(0, 10)), IM_COL32(255, 255, 0, 255));
    }
    draw->PopClipRect();

    const glm::dvec2 mouse = fromIm(io.MousePos);
    if (hovered && ImGui::IsMouseClicked(ImGuiMouseButton_Left)) {
        s.drag = TfEditorState::Drag::None;
        s.dragWidget = -1;
        for (int i : s.selectedWidgets)  // handles of selected widgets first: they sit on the outlines
            if (i >= 0 && i < int(widgets.size()))
                for (const Handle& h : handles(widgets[i]))
                    if (s.drag == TfEditorState::Drag::None && near(mouse, c.pixelAt(h.domain.x, h.domain.y))) {
                        s.drag = h.kind;
                        s.dragWidget = i;
                    }
        if (s.drag == TfEditorState::Drag::None) {
            int hit = -1;
            for (int i = int(widgets.size()) - 1; i >= 0 && hit < 0; --i)  // the topmost (last drawn) first
                if (insidePolygon(outline(widgets[i], c), mouse)) hit = i;
            const bool add = io.KeyShift || io.KeyCtrl;
            if (hit >= 0) {
                if (add) s.selectedWidgets.insert(hit);
                else if (!s.selectedWidgets.count(hit)) s.selectedWidgets = {hit};
                s.drag = TfEditorState::Drag::Body;
                s.dragWidget = hit;
            } else if (!add) {
                s.selectedWidgets.clear();
            }
        }
    }
    if (active && s.drag != TfEditorState::Drag::None && ImGui::IsMouseDragging(ImGuiMouseButton_Left, 0.0f) &&
        (io.MouseDelta.x != 0 || io.MouseDelta.y != 0)) {
        if (s.drag == TfEditorState::Drag::Body) {
            const glm::dvec2 d0 = c.domainAt(mouse - fromIm(io.MouseDelta)), d1 = c.domainAt(mouse);
            for (int i : s.selectedWidgets)
                if (i >= 0 && i < int(widgets.size())) moveBody(widgets[i], d1.x - d0.x, d1.y - d0.y);
        } else if (s.dragWidget >= 0 && s.dragWidget < int(widgets.size())) {
            dragHandle(widgets[s.dragWidget], s.drag, c.domainAt(mouse));
        }
        changed = interacting = true;
    }
    if (!active && (s.drag == TfEditorState::Drag::Body || s.dragWidget >= 0)) {
        s.drag = TfEditorState::Drag::None;
        s.dragWidget = -1;
    }
    ImGui::TextDisabled("value across, |gradient| up (log histogram); click: select, shift: add, drag: move");

    // Properties of the selection: colour and opacity apply to every selected widget, geometry to the first.
    if (!s.selectedWidgets.empty() && *s.selectedWidgets.begin() < int(widgets.size())) {
        TfWidget& w = widgets[*s.selectedWidgets.begin()];
        ImGui::Text("%s widget %d%s", shapeName(w.shape), *s.selectedWidgets.begin(),
                    s.selectedWidgets.size() > 1 ? " (+ others selected)" : "");
        float rgb[3] = {float(w.rgb.r), float(w.rgb.g), float(w.rgb.b)};
        float opacity = float(w.opacity);
        const bool recolor = ImGui::ColorEdit3("colour", rgb);
        const bool reopacity = ImGui::SliderFloat("opacity", &opacity, 0.0f, 1.0f);
        if (recolor || reopacity) {
            for (int i : s.selectedWidgets) {
                if (i < 0 || i >= int(widgets.size())) continue;
                if (recolor) widgets[i].rgb = {rgb[0], rgb[1], rgb[2]};
                if (reopacity) widgets[i].opacity = opacity;
            }
            changed = true;
        }
        const float valueSpeed = float(std::max(range.width(), 1e-6) / 500.0);
        const float gradientSpeed = float(gradientMax / 500.0);
        auto field = [&](const char* label, double& v, float speed, double lo) {
            float f = float(v);
            if (ImGui::DragFloat(label, &f, speed)) {
                v = std::max(double(f), lo);
                changed = true;
            }
        };
        field("center", w.center, valueSpeed, -1e30);
        field("width", w.width, valueSpeed, 0.0);
        field(w.shape == TfWidget::Shape::Gaussian ? "height (2 sigma)" : "height (|gradient|)", w.height, gradientSpeed,
              0.0);
        if (w.shape == TfWidget::Shape::Triangle) field("shear", w.shear, valueSpeed, -1e30);
        if (w.shape != TfWidget::Shape::Gaussian) field("gradient cut-off", w.gradientMin, gradientSpeed, 0.0);
        if (w.shape == TfWidget::Shape::Gaussian) field("gradient centre", w.gradientCenter, gradientSpeed, 0.0);
        w.gradientMin = std::min(w.gradientMin, w.height);

        // The third axis (Kniss et al. 2002): toward the widget's top, opacity only near f'' = 0, the boundary's
        // middle; at its bottom, whatever f''.
        float emphasis = float(w.boundaryEmphasis);
        if (ImGui::SliderFloat("boundary emphasis", &emphasis, 0.0f, 1.0f)) {
            for (int i : s.selectedWidgets)
                if (i >= 0 && i < int(widgets.size())) widgets[i].boundaryEmphasis = emphasis;
            changed = true;
        }
        if (w.boundaryEmphasis > 0.0) {
            field("f'' width (per mm^2)", w.secondDerivativeWidth, float(std::max(w.secondDerivativeWidth, 1e-3) / 100.0),
                  1e-9);
            if (s.sigmaMm > 0.0) {
                ImGui::SameLine();
                if (ImGui::SmallButton("from sigma")) {
                    w.secondDerivativeWidth = suggestedSecondDerivativeWidth(w.height, s.sigmaMm);
                    changed = true;
                }
            }
        }
    }
    return changed;
}

}  // namespace

glm::dvec2 DomainCanvas::pixelAt(double value, double y) const {
    const double tx = (value - valueMin) / (valueMax - valueMin), ty = (y - yMin) / (yMax - yMin);
    return {minPixel.x + tx * (maxPixel.x - minPixel.x), maxPixel.y - ty * (maxPixel.y - minPixel.y)};
}

glm::dvec2 DomainCanvas::domainAt(glm::dvec2 pixel) const {
    const double tx = (pixel.x - minPixel.x) / (maxPixel.x - minPixel.x);
    const double ty = (maxPixel.y - pixel.y) / (maxPixel.y - minPixel.y);
    return {valueMin + tx * (valueMax - valueMin), yMin + ty * (yMax - yMin)};
}

TfWidget makeWidget(TfWidget::Shape shape, double value, double gradientMagnitude, const ValueRange& range,
                    double gradientMax) {
    TfWidget w;
    w.shape = shape;
    w.center = value;
    w.width = 0.1 * std::max(range.width(), 1e-6);
    w.opacity = 0.5;
    w.rgb = {0.95, 0.85, 0.7};
    switch (shape) {
        case TfWidget::Shape::Triangle: w.height = std::max(gradientMagnitude, 0.2 * gradientMax); break;
        case TfWidget::Shape::Rectangle:
            w.gradientMin = std::max(0.0, gradientMagnitude - 0.1 * gradientMax);
            w.height = gradientMagnitude + 0.1 * gradientMax;
            break;
        case TfWidget::Shape::Gaussian:
            w.gradientCenter = gradientMagnitude;
            w.height = 0.2 * gradientMax;
            break;
    }
    return w;
}

std::vector<unsigned char> logHistogramImage(const std::vector<std::uint64_t>& counts, int width, int height) {
    std::vector<unsigned char> out(std::size_t(width) * height, 0);
    if (counts.size() != out.size()) return out;
    const std::uint64_t peak = *std::max_element(counts.begin(), counts.end());
    if (peak == 0) return out;
    // log(1 + n) so that a single voxel shows and the air peak does not swamp the rest.
    const double scale = 255.0 / std::log1p(double(peak));
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
            out[std::size_t(height - 1 - y) * width + x] =
                static_cast<unsigned char>(std::lround(scale * std::log1p(double(counts[std::size_t(y) * width + x]))));
    return out;
}

TfEditorResult drawTransferFunctionEditor(TransferFunction& tf, TfEditorState& state, const ValueRange& range,
                                          const VolumeStats& stats) {
    TfEditorResult result;
    if (ImGui::BeginTabBar("##tf")) {
        // A 2D TF opens on the 2D tab the first time, so the widgets are what one sees.
        const ImGuiTabItemFlags open2D = (tf.is2D() && !state.showSecondTab) ? ImGuiTabItemFlags_SetSelected : 0;
        if (ImGui::BeginTabItem("1D: value")) {
            result.changed |= edit1D(tf, state, range, result.interacting);
            ImGui::EndTabItem();
        }
        if (ImGui::BeginTabItem("2D: value x |gradient|", nullptr, open2D)) {
            state.showSecondTab = true;
            result.changed |= edit2D(tf, state, range, stats, result.interacting);
            ImGui::EndTabItem();
        }
        ImGui::EndTabBar();
    }
    return result;
}

}  // namespace volscope::app
