// The viewer's clipping-plane control (3D Slicer's volume-rendering "Clipping", ParaView's plane widget): one plane
// through the volume's centre or the slice view's crosshair, its normal along the view direction or a patient axis,
// flipped on request and moved along its normal by an offset in mm. It edits Scene::clipPlanes (patient LPS mm; the
// half the normal points into is kept), which every renderer but fourier clips to.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/scene.h"

struct ImDrawList;

namespace volscope::app {

enum class ClipNormal { ViewDirection, LeftRight, AnteriorPosterior, InferiorSuperior };
enum class ClipAnchor { VolumeCentre, Crosshair };

struct ClipPlaneWidget {
    bool enabled = false;
    ClipNormal normal = ClipNormal::ViewDirection;
    ClipAnchor anchor = ClipAnchor::VolumeCentre;
    bool flip = false;
    double offsetMm = 0.0;  // along the (flipped) normal from the anchor
    // The view direction when the plane was last set: the plane stays put while the camera orbits, until a control
    // changes it (or "along view" is pressed again).
    glm::dvec3 viewDirection{0.0, 1.0, 0.0};
    std::optional<ClipPlane> own;  // the plane this widget put in the scene's list (replaceWidgetPlane)
};

// The plane the controls describe. `viewDirection` points from the eye into the scene, so that a plane along it keeps
// the far half, as cutting toward the viewer does; without a crosshair the anchor is the volume's centre.
ClipPlane clipPlaneFor(const ClipPlaneWidget& state, const glm::dvec3& volumeCentre,
                       const std::optional<glm::dvec3>& crosshair);

struct ClipPlaneEdit {
    bool changed = false;
    std::optional<ClipPlane> plane;  // the widget's plane (none when disabled)
};

// The scene's planes with the widget's own plane replaced by `next`: planes from --clip-plane or a session stay.
// `own` is the plane the widget last put there, updated. Returns false, changing nothing, when `next` would be a
// plane beyond kMaxClipPlanes.
bool replaceWidgetPlane(std::vector<ClipPlane>& planes, std::optional<ClipPlane>& own,
                        const std::optional<ClipPlane>& next);

// The widget follows the scene: when its own plane is no longer among the scene's (a replay's `set-option
// clip-plane`, a session or a new volume replaced the list), it is unticked and owns nothing.
void followScenePlanes(ClipPlaneWidget& state, const std::vector<ClipPlane>& planes);

// Draws the controls at the cursor. `extentMm` bounds the offset slider (+-extentMm). `noteControl` is called after
// each item with its name ("clip plane", "clip normal", "clip anchor", "clip flip", "clip offset").
ClipPlaneEdit drawClipPlaneWidget(ClipPlaneWidget& state, const glm::dvec3& volumeCentre,
                                  const std::optional<glm::dvec3>& crosshair, const glm::dvec3& viewDirection,
                                  double extentMm, const std::function<void(const std::string&)>& noteControl);

// Outlines where each of the scene's clip planes cuts the region rays see (the volume box or its crop), over the 3D
// view's image (top-left corner at window pixel `origin`, `size` pixels).
void drawClipPlaneOutlines(ImDrawList* drawList, glm::dvec2 origin, const Camera& camera, glm::ivec2 size,
                           const Scene& scene);

}  // namespace volscope::app
