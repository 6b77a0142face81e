#include "core/orientation_marker.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/slice_view.h"

namespace volscope {

namespace {

void drawDisc(Image& image, double cx, double cy, double radius, const glm::dvec4& colour) {
    const int x0 = static_cast<int>(std::floor(cx - radius)), x1 = static_cast<int>(std::ceil(cx + radius));
    const int y0 = static_cast<int>(std::floor(cy - radius)), y1 = static_cast<int>(std::ceil(cy + radius));
    for (int y = std::max(y0, 0); y <= std::min(y1, image.height - 1); ++y)
        for (int x = std::max(x0, 0); x <= std::min(x1, image.width - 1); ++x)
            if ((x + 0.5 - cx) * (x + 0.5 - cx) + (y + 0.5 - cy) * (y + 0.5 - cy) <= radius * radius)
                image.at(x, y) = colour;
}

void drawLine(Image& image, glm::dvec2 a, glm::dvec2 b, double halfWidth, const glm::dvec4& colour) {
    const int steps = std::max(1, static_cast<int>(std::ceil(glm::length(b - a) * 2.0)));
    for (int s = 0; s <= steps; ++s) {
        const glm::dvec2 p = glm::mix(a, b, double(s) / steps);
        drawDisc(image, p.x, p.y, halfWidth, colour);
    }
}

}  // namespace

void drawOrientationMarker(Image& image, const Camera& camera) {
    const double size = std::min(image.width, image.height) / 7.0;  // axis length in pixels
    if (size < 6.0) return;  // too small to read
    const glm::dvec2 origin(1.3 * size, image.height - 1.3 * size);
    const glm::dmat3 viewFromWorld(camera.viewFromWorld());
    struct Axis {
        glm::dvec3 world;
        const char* letter;
        glm::dvec4 colour;
        glm::dvec3 view;
    };
    std::array<Axis, 3> axes{{{{1, 0, 0}, "L", {0.9, 0.25, 0.2, 1.0}, {}},
                              {{0, 1, 0}, "P", {0.3, 0.85, 0.3, 1.0}, {}},
                              {{0, 0, 1}, "S", {0.3, 0.5, 1.0, 1.0}, {}}}};
    for (Axis& a : axes) a.view = viewFromWorld * a.world;
    // Farther tips first (view space looks down -z), so the axis toward the viewer stays on top.
    std::sort(axes.begin(), axes.end(), [](const Axis& a, const Axis& b) { return a.view.z < b.view.z; });
    const int fontScale = std::max(1, static_cast<int>(size / 28.0));
    for (const Axis& a : axes) {
        const glm::dvec2 tip = origin + size * glm::dvec2(a.view.x, -a.view.y);  // image rows grow downward
        drawLine(image, origin, tip, std::max(1.0, size / 30.0), a.colour);
        // The letter just beyond the tip, centred on the axis direction.
        const glm::dvec2 direction = glm::length(tip - origin) > 1e-9 ? glm::normalize(tip - origin) : glm::dvec2(0);
        const glm::dvec2 label = tip + direction * (5.0 * fontScale) - glm::dvec2(2.5, 3.5) * double(fontScale);
        drawLabel(image, a.letter, static_cast<int>(std::lround(label.x)), static_cast<int>(std::lround(label.y)),
                  fontScale, a.colour);
    }
}

}  // namespace volscope
