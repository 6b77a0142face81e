// Making a renderer by name, for the command line, the viewer and the benchmark.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "render/fourier/fourier_renderer.h"
#include "render/gl/gl_context.h"
#include "render/gl/raymarch_renderer.h"
#include "render/gl/slicing_renderer.h"
#include "render/renderer.h"
#include "render/shearwarp/shear_warp_renderer.h"
#include "render/splat/splat_renderer.h"

namespace volscope {

using gl::GlBackend;

// What renderers are made with: the GL context's backend, and each renderer's own knobs as its constructor takes
// them (render_options.h's table sets them from the command line, sessions and the viewer).
struct RendererOptions {
    GlBackend gl = GlBackend::Auto;
    bool verbose = false;
    RaymarchOptions raymarch;
    SlicingOptions slicing;
    ShearWarpOptions shearWarp;
    SplatOptions splat;
    FourierOptions fourier;
};

// The names makeRenderer() knows, with "auto" first: the fastest renderer this machine can run.
std::vector<std::string> rendererNames();

// "raymarch", "slice", "shearwarp", "splat", "fourier", "reference", or "auto": the GL ray-marcher where a GL context
// can be made, else the reference (said on stderr with options.verbose). Throws UsageError for an unknown name, GlUnavailable when a GL
// renderer is asked for by name and no context can be made.
std::unique_ptr<Renderer> makeRenderer(const std::string& name, const RendererOptions& options = {});

}  // namespace volscope
