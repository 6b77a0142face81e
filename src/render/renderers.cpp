#include "render/renderers.h"

#include <cstdio>

#include "core/error.h"
#include "render/reference/reference_renderer.h"

namespace volscope {

std::vector<std::string> rendererNames() {
    return {"auto", "raymarch", "slice", "shearwarp", "splat", "fourier", "reference"};
}

std::unique_ptr<Renderer> makeRenderer(const std::string& name, const RendererOptions& options) {
    if (name == "raymarch") return makeRaymarchRenderer(options.gl, options.raymarch);
    if (name == "slice") return makeSlicingRenderer(options.gl, options.slicing);
    if (name == "auto") {
        try {
            return makeRaymarchRenderer(options.gl, options.raymarch);
        } catch (const GlUnavailable& e) {
            // The CPU reference is always there; slower, never wrong.
            if (options.verbose) std::fprintf(stderr, "volscope: %s; using the reference renderer\n", e.what());
            return std::make_unique<ReferenceRenderer>();
        }
    }
    if (name == "reference") return std::make_unique<ReferenceRenderer>();
    if (name == "shearwarp") return std::make_unique<ShearWarpRenderer>(options.shearWarp);
    if (name == "splat") return std::make_unique<SplatRenderer>(options.splat);
    if (name == "fourier") return std::make_unique<FourierRenderer>(options.fourier);
    std::string known;
    for (const std::string& n : rendererNames()) known += (known.empty() ? "" : ", ") + n;
    throw UsageError("unknown renderer '" + name + "' (known: " + known + ")");
}

}  // namespace volscope
