// The viewer's 2D slice view: axial, coronal or sagittal (core/slice_view.h, radiological orientation) with
// window/level presets and free adjustment by dragging, thick slabs, orientation labels, and a marker at the
// probed point. Clicking (press and release without moving) probes the point under the mouse.
#pragma once

#include <optional>
#include <string>

#include <glm/glm.hpp>

#include "core/image.h"
#include "core/slice_view.h"
#include "core/volume.h"

namespace volscope::app {

struct SliceViewState {
    SliceAxis axis = SliceAxis::Axial;
    int index = -1;  // -1: the middle slice, resolved on the first update
    WindowLevel windowLevel;
    double slabMm = 0.0;
    SlabMode slabMode = SlabMode::Mip;
    bool labels = true;
    std::optional<glm::dvec3> marker;  // world point drawn as a cross where it lies on this slice

    // Made by updateSliceImage() when dirty; the viewer uploads `image` when `revision` moves.
    bool dirty = true;
    SlicePlane plane;
    Image image;
    std::uint64_t revision = 0;
    // Where the image was drawn last frame, in window pixels.
    glm::dvec2 imageMin{0.0}, imageMax{0.0};
};

// The window the viewer starts with: the soft-tissue preset for CT (values below -100 present), else the range.
WindowLevel defaultWindowLevel(const Volume& volume);

// Recomputes plane and image when dirty.
void updateSliceImage(SliceViewState& state, const Volume& volume);

// The world point at the centre of image pixel coordinates (u, v) (continuous, 0 at the first pixel's centre).
glm::dvec3 sliceWorldPoint(const SlicePlane& plane, int index, glm::dvec2 pixel);
// The image pixel (u, v) of a world point and the slice index nearest to it.
glm::dvec2 slicePixelOf(const SlicePlane& plane, const glm::dvec3& world, int* index = nullptr);

struct SlicePanelResult {
    std::optional<glm::dvec3> probe;  // a click: the world point under the mouse
    bool interacting = false;         // window/level is being dragged
};

// Draws the controls and the image (from `texture`, an ImTextureID holding state.image) into the current window.
SlicePanelResult drawSlicePanel(SliceViewState& state, const Volume& volume, void* texture);

}  // namespace volscope::app
