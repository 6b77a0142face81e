// The one interface every renderer implements: draw a Scene from a Camera into an Image.
// RenderSettings and RenderStats live in core/render_settings.h.
#pragma once

#include <string>
#include <string_view>

#include "core/camera.h"
#include "core/image.h"
#include "core/render_settings.h"
#include "core/scene.h"

namespace volscope {

class Renderer {
public:
    virtual ~Renderer() = default;
    virtual std::string_view name() const = 0;
    // One line for --verbose: the name, and for GL renderers the context they draw with.
    virtual std::string describe() const { return std::string(name()); }
    virtual Image render(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                         RenderStats& stats) = 0;
    // The same image, into `image`: a renderer may reuse its storage when the size matches (and then writes every
    // pixel), as an interactive caller or a benchmark wants every frame. By default, render() moved in.
    virtual void renderInto(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                            RenderStats& stats, Image& image) {
        image = render(scene, camera, settings, stats);
    }
};

}  // namespace volscope
