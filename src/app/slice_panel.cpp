#include "app/slice_panel.h"

#include <algorithm>
#include <cmath>

#include <imgui.h>

namespace volscope::app {

WindowLevel defaultWindowLevel(const Volume& volume) {
    const ValueRange r = volume.range();
    if (volume.modality == "CT" || (r.min < -500.0 && r.max > 500.0)) return *windowPreset("soft-tissue");
    return {std::max(r.width(), 1e-12), 0.5 * (r.min + r.max)};
}

void updateSliceImage(SliceViewState& s, const Volume& volume) {
    if (!s.dirty) return;
    s.plane = slicePlane(volume.geometry(), s.axis);
    if (s.index < 0 || s.index >= s.plane.sliceCount) s.index = std::clamp(s.index < 0 ? s.plane.sliceCount / 2 : s.index, 0, s.plane.sliceCount - 1);
    s.image = renderSliceImage(extractSlice(volume, s.plane, s.index, s.slabMm, s.slabMode), s.plane, s.windowLevel,
                               s.labels);
    s.dirty = false;
    ++s.revision;
}

glm::dvec3 sliceWorldPoint(const SlicePlane& p, int index, glm::dvec2 pixel) {
    return p.worldOrigin + p.right * (pixel.x * p.pixelMm) + p.down * (pixel.y * p.pixelMm) +
           p.normal * (index * p.normalStepMm);
}

glm::dvec2 slicePixelOf(const SlicePlane& p, const glm::dvec3& world, int* index) {
    const glm::dvec3 d = world - p.worldOrigin;
    if (index) *index = int(std::lround(glm::dot(d, p.normal) / p.normalStepMm));
    return {glm::dot(d, p.right) / p.pixelMm, glm::dot(d, p.down) / p.pixelMm};
}

SlicePanelResult drawSlicePanel(SliceViewState& s, const Volume& volume, void* texture) {
    SlicePanelResult result;
    ImGuiIO& io = ImGui::GetIO();
    int axis = int(s.axis);
    ImGui::SetNextItemWidth(110);
    if (ImGui::Combo("##axis", &axis, "axial\0coronal\0sagittal\0")) {
        s.axis = SliceAxis(axis);
        s.index = -1;
        s.dirty = true;
    }
    ImGui::SameLine();
    ImGui::SetNextItemWidth(-1);
    if (ImGui::SliderInt("##index", &s.index, 0, std::max(s.plane.sliceCount - 1, 0), "slice %d")) s.dirty = true;
    for (const std::string& name : windowPresetNames()) {
        if (name != windowPresetNames().front()) ImGui::SameLine();
        if (ImGui::SmallButton(name.c_str())) {
            s.windowLevel = *windowPreset(name);
            s.dirty = true;
        }
    }
    ImGui::Text("W %.0f L %.0f", s.windowLevel.window, s.windowLevel.level);
    ImGui::SameLine();
    float slab = float(s.slabMm);
    ImGui::SetNextItemWidth(70);
    if (ImGui::DragFloat("slab mm", &slab, 0.5f, 0.0f, 200.0f, "%.1f")) {
        s.slabMm = std::max(0.0f, slab);
        s.dirty = true;
    }
    ImGui::SameLine();
    int mode = int(s.slabMode);
    ImGui::SetNextItemWidth(80);
    if (ImGui::Combo("##slab", &mode, "MIP\0MinIP\0average\0")) {
        s.slabMode = SlabMode(mode);
        s.dirty = true;
    }
    ImGui::SameLine();
    if (ImGui::Checkbox("labels", &s.labels)) s.dirty = true;

    if (s.image.empty() || !texture) return result;
    // The image keeps its square pixels, as large as the panel allows.
    const ImVec2 avail = ImGui::GetContentRegionAvail();
    const double scale = std::max(1e-3, std::min(double(avail.x) / s.image.width, double(avail.y - 4) / s.image.height));
    const ImVec2 size(float(s.image.width * scale), float(s.image.height * scale));
    const ImVec2 origin = ImGui::GetCursorScreenPos();
    ImGui::ImageButton(texture, size, ImVec2(0, 0), ImVec2(1, 1), 0);
    s.imageMin = {origin.x, origin.y};
    s.imageMax = {origin.x + size.x, origin.y + size.y};
    const auto pixelOfMouse = [&] {
        return glm::dvec2((io.MousePos.x - origin.x) / scale - 0.5, (io.MousePos.y - origin.y) / scale - 0.5);
    };
    // Drag: horizontal widens the window, vertical raises the level (as 3D Slicer and most workstations do), by a
    // thousandth of the volume's range per pixel.
    if (ImGui::IsItemActive() && ImGui::IsMouseDragging(ImGuiMouseButton_Left, 2.0f) &&
        (io.MouseDelta.x != 0 || io.MouseDelta.y != 0)) {
        const double perPixel = std::max(volume.range().width(), 1.0) / 1000.0;
        s.windowLevel.window = std::max(1e-6, s.windowLevel.window + io.MouseDelta.x * perPixel);
        s.windowLevel.level -= io.MouseDelta.y * perPixel;
        s.dirty = true;
        result.interacting = true;
    }
    if (ImGui::IsItemDeactivated() && io.MouseDragMaxDistanceSqr[0] < 4.0f * 4.0f)
        result.probe = sliceWorldPoint(s.plane, s.index, pixelOfMouse());
    if (ImGui::IsItemHovered() && io.MouseWheel != 0) {
        s.index = std::clamp(s.index + (io.MouseWheel > 0 ? 1 : -1), 0, s.plane.sliceCount - 1);
        s.dirty = true;
    }
    if (s.marker) {
        int markerIndex = 0;
        const glm::dvec2 p = slicePixelOf(s.plane, *s.marker, &markerIndex);
        if (markerIndex == s.index) {
            const ImVec2 c(float(origin.x + (p.x + 0.5) * scale), float(origin.y + (p.y + 0.5) * scale));
            ImDrawList* draw = ImGui::GetWindowDrawList();
            draw->AddLine(ImVec2(c.x - 8, c.y), ImVec2(c.x + 8, c.y), IM_COL32(0, 255, 255, 255), 1.5f);
            draw->AddLine(ImVec2(c.x, c.y - 8), ImVec2(c.x, c.y + 8), IM_COL32(0, 255, 255, 255), 1.5f);
        }
    }
    return result;
}

}  // namespace volscope::app
