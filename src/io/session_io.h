// A session file (JSON) holds everything needed to make a picture again: the volume, the transfer function and
// shading, the camera, the lights and background, and the render settings.
//   { "volume": "path (relative to the session file)", "renderer": "reference",
//     "transferFunction": { ...a preset, see preset_io.h... },
//     "camera": {"target": [x,y,z], "front": [..], "up": [..], "azimuth": 0, "elevation": 0, "roll": 0,
//                "distance": mm, "zoom": 1, "projection": "orthographic|perspective", "fieldOfView": 30,
//                "orthoHeight": mm},
//     "lights": [{"direction": [x,y,z], "color": [r,g,b], "headlight": true}], "background": [r,g,b],
//     "render": {"width": 512, "height": 512, "mode": "composite", "step": 0.125, "earlyTermination": false,
//                "terminationAlpha": 0.99} }
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/render_settings.h"
#include "io/preset_io.h"

namespace volscope {

struct Session {
    std::filesystem::path volumePath;  // absolute once read
    std::string renderer;
    std::optional<Preset> preset;
    std::optional<Camera> camera;
    std::vector<Light> lights{Light{}};
    glm::dvec3 background{0.0};
    RenderSettings render;
};

Session readSession(const std::filesystem::path& path);
void writeSession(const Session& session, const std::filesystem::path& path);

std::string compositeModeName(CompositeMode mode);
std::optional<CompositeMode> parseCompositeMode(const std::string& name);

}  // namespace volscope
