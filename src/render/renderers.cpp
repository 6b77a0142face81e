#include "render/renderers.h"

#include "core/error.h"
#include "render/reference/reference_renderer.h"
#include "render/shearwarp/shear_warp_renderer.h"

namespace volscope {

std::vector<std::string> rendererNames() {
    return {"auto", "reference", "shearwarp"};
}

std::unique_ptr<Renderer> makeRenderer(const std::string& name, const RendererOptions& /*options*/) {
    // Until a GL renderer lands, the reference is also the fastest renderer there is.
    if (name == "auto" || name == "reference") return std::make_unique<ReferenceRenderer>();
    if (name == "shearwarp") return std::make_unique<ShearWarpRenderer>();
    std::string known;
    for (const std::string& n : rendererNames()) known += (known.empty() ? "" : ", ") + n;
    throw UsageError("unknown renderer '" + name + "' (known: " + known + ")");
}

}  // namespace volscope
