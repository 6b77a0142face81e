#include "app/clip_plane_widget.h"

#include <algorithm>

#include <imgui.h>

#include "app/view_overlay.h"
#include "core/proxy_slices.h"

namespace volscope::app {

ClipPlane clipPlaneFor(const ClipPlaneWidget& state, const glm::dvec3& volumeCentre,
                       const std::optional<glm::dvec3>& crosshair) {
    glm::dvec3 n(0.0);
    switch (state.normal) {
        case ClipNormal::ViewDirection: n = glm::normalize(state.viewDirection); break;
        case ClipNormal::LeftRight: n = {1.0, 0.0, 0.0}; break;  // LPS: toward the patient's left
        case ClipNormal::AnteriorPosterior: n = {0.0, 1.0, 0.0}; break;  // toward posterior
        case ClipNormal::InferiorSuperior: n = {0.0, 0.0, 1.0}; break;  // toward superior
    }
    if (state.flip) n = -n;
    const glm::dvec3 anchor = state.anchor == ClipAnchor::Crosshair && crosshair ? *crosshair : volumeCentre;
    return ClipPlane{anchor + state.offsetMm * n, n};
}

ClipPlaneEdit drawClipPlaneWidget(ClipPlaneWidget& state, const glm::dvec3& volumeCentre,
                                  const std::optional<glm::dvec3>& crosshair, const glm::dvec3& viewDirection,
                                  double extentMm, const std::function<void(const std::string&)>& noteControl) {
    bool changed = false;
    changed |= ImGui::Checkbox("clip plane", &state.enabled);
    noteControl("clip plane");
    ImGui::BeginDisabled(!state.enabled);
    static const char* const kNormals[] = {"along view", "L-R (x)", "A-P (y)", "S-I (z)"};
    int normal = static_cast<int>(state.normal);
    ImGui::SameLine();
    ImGui::SetNextItemWidth(ImGui::CalcTextSize("along view").x + 2.0f * ImGui::GetFrameHeight());
    if (ImGui::Combo("##clip normal", &normal, kNormals, IM_ARRAYSIZE(kNormals))) {
        state.normal = static_cast<ClipNormal>(normal);
        changed = true;
    }
    noteControl("clip normal");
    if (ImGui::IsItemHovered(ImGuiHoveredFlags_AllowWhenDisabled))
        ImGui::SetTooltip("The plane's normal; the half it points into is kept (\"along view\": the far half)");
    // "Along view" takes the camera's direction when chosen or pressed again, not on every orbit.
    if (state.normal == ClipNormal::ViewDirection && (changed || ImGui::IsItemClicked())) {
        state.viewDirection = viewDirection;
        changed = true;
    }
    ImGui::SameLine();
    bool atCrosshair = state.anchor == ClipAnchor::Crosshair;
    if (ImGui::Checkbox("at crosshair", &atCrosshair)) {
        state.anchor = atCrosshair ? ClipAnchor::Crosshair : ClipAnchor::VolumeCentre;
        changed = true;
    }
    noteControl("clip anchor");
    if (ImGui::IsItemHovered(ImGuiHoveredFlags_AllowWhenDisabled))
        ImGui::SetTooltip(crosshair ? "Through the slice view's crosshair (else the volume's centre)"
                                    : "No crosshair yet (click the slice view): through the volume's centre");
    ImGui::SameLine();
    changed |= ImGui::Checkbox("flip", &state.flip);
    noteControl("clip flip");
    float offset = static_cast<float>(state.offsetMm);
    const float extent = static_cast<float>(extentMm);
    ImGui::SetNextItemWidth(-ImGui::CalcTextSize("offset mm").x - ImGui::GetStyle().ItemInnerSpacing.x);
    if (ImGui::SliderFloat("offset mm", &offset, -extent, extent, "%.1f")) {
        state.offsetMm = offset;
        changed = true;
    }
    noteControl("clip offset");
    ImGui::EndDisabled();

    ClipPlaneEdit edit;
    edit.changed = changed;
    if (state.enabled) edit.plane = clipPlaneFor(state, volumeCentre, crosshair);
    return edit;
}

bool replaceWidgetPlane(std::vector<ClipPlane>& planes, std::optional<ClipPlane>& own,
                        const std::optional<ClipPlane>& next) {
    std::vector<ClipPlane> out = planes;
    if (own) {
        const auto it = std::find(out.begin(), out.end(), *own);
        if (it != out.end()) out.erase(it);
    }
    if (next) {
        if (int(out.size()) >= kMaxClipPlanes) return false;
        out.push_back(*next);
    }
    planes = std::move(out);
    own = next;
    return true;
}

void followScenePlanes(ClipPlaneWidget& state, const std::vector<ClipPlane>& planes) {
    if (state.own && std::find(planes.begin(), planes.end(), *state.own) == planes.end()) {
        state.own.reset();
        state.enabled = false;
    }
}

void drawClipPlaneOutlines(ImDrawList* drawList, glm::dvec2 origin, const Camera& camera, glm::ivec2 size,
                           const Scene& scene) {
    const ImU32 colour = IM_COL32(64, 200, 255, 220);  // apart from the slice plane's yellow
    const RayRegion region = scene.rayRegion();
    const glm::dmat4 worldFromIndex = scene.volume().geometry().worldFromIndex();
    for (const glm::dvec4& h : region.halfSpaces) {
        // The plane a.p + w = 0 as intersectPlaneBox's depth function at depth 0.
        const SlicePolygon polygon =
            intersectPlaneBox(DepthFunction{glm::dvec3(h), h.w}, 0.0, region.boxMin, region.boxMax);
        for (int i = 0; i < polygon.count; ++i) {
            const glm::dvec3 a(worldFromIndex * glm::dvec4(polygon.vertices[i], 1.0));
            const glm::dvec3 b(worldFromIndex * glm::dvec4(polygon.vertices[(i + 1) % polygon.count], 1.0));
            const auto pa = imageFromWorld(camera, size, a), pb = imageFromWorld(camera, size, b);
            if (pa && pb)
                drawList->AddLine(ImVec2(float(origin.x + pa->x), float(origin.y + pa->y)),
                                  ImVec2(float(origin.x + pb->x), float(origin.y + pb->y)), colour, 1.5f);
        }
    }
}

}  // namespace volscope::app
