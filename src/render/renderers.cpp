#include "render/renderers.h"

#include <cstdio>

#include "core/error.h"
#include "render/gl/raymarch_renderer.h"
#include "render/gl/slicing_renderer.h"
#include "render/reference/reference_renderer.h"
#include "render/shearwarp/shear_warp_renderer.h"

namespace volscope {

std::vector<std::string> rendererNames() {
    return {"auto", "raymarch", "slice", "shearwarp", "splat", "fourier", "reference"};
}

namespace {

std::unique_ptr<Renderer> makeRaymarch(const RendererOptions& options) {
    RaymarchOptions raymarch;
    raymarch.emptySpaceSkipping = options.emptySpaceSkipping;
    raymarch.jitter = options.jitter;
    raymarch.preintegration = options.preintegration;
    return makeRaymarchRenderer(options.gl, raymarch);
}

std::unique_ptr<Renderer> makeSlicing(const RendererOptions& options) {
    SlicingOptions slicing;
    slicing.emptySpaceSkipping = options.emptySpaceSkipping;
    slicing.preintegration = options.preintegration;
    slicing.blendOrder = options.backToFront ? SlicingOptions::BlendOrder::BackToFront : SlicingOptions::BlendOrder::FrontToBack;
    slicing.floatTarget = !options.eightBitTarget;
    if (options.sliceProxy) slicing.proxy = *options.sliceProxy;
    return makeSlicingRenderer(options.gl, slicing);
}

}  // namespace

std::unique_ptr<Renderer> makeRenderer(const std::string& name, const RendererOptions& options) {
    if (name == "raymarch") return makeRaymarch(options);
    if (name == "slice") return makeSlicing(options);
    if (name == "auto") {
        try {
            return makeRaymarch(options);
        } catch (const GlUnavailable& e) {
            // The CPU reference is always there; slower, never wrong.
            if (options.verbose) std::fprintf(stderr, "volscope: %s; using the reference renderer\n", e.what());
            return std::make_unique<ReferenceRenderer>();
        }
    }
    if (name == "reference") return std::make_unique<ReferenceRenderer>();
    if (name == "shearwarp") {
        ShearWarpOptions shearWarp;
        shearWarp.transparentAlpha = options.opacityThreshold;
        return std::make_unique<ShearWarpRenderer>(shearWarp);
    }
    if (name == "splat") return std::make_unique<SplatRenderer>(options.splat);
    if (name == "fourier") return std::make_unique<FourierRenderer>(options.fourier);
    std::string known;
    for (const std::string& n : rendererNames()) known += (known.empty() ? "" : ", ") + n;
    throw UsageError("unknown renderer '" + name + "' (known: " + known + ")");
}

}  // namespace volscope
