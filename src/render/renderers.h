// Making a renderer by name, for the command line, the viewer and the benchmark.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/proxy_slices.h"
#include "render/fourier/fourier_renderer.h"
#include "render/gl/gl_context.h"
#include "render/renderer.h"
#include "render/splat/splat_renderer.h"

namespace volscope {

using gl::GlBackend;

struct RendererOptions {
    GlBackend gl = GlBackend::Auto;
    bool verbose = false;
    bool emptySpaceSkipping = true;  // raymarch: leap over bricks the TF makes empty
    bool jitter = false;             // raymarch: seeded jitter of ray starts (RenderSettings::seed)
    double opacityThreshold = 0.0;   // shearwarp: voxels of opacity at or below this are transparent (ShearWarpOptions)
    // slice (and raymarch: preintegration): see slicing_renderer.h. emptySpaceSkipping above also switches the
    // slicer's empty-brick skip; RenderSettings::earlyTermination its opaque-image skip (front to back only).
    bool preintegration = false;     // pre-integrated classification of 1D TFs (Engel, Kraus, Ertl 2001)
    bool backToFront = false;        // slice: blend back to front ("over") instead of front to back ("under")
    bool eightBitTarget = false;     // slice: RGBA8 instead of RGBA32F, only to measure what it costs
    std::optional<SliceProxy> sliceProxy;  // slice: CPU or vertex-shader proxy polygons (unset: SlicingOptions')
    SplatOptions splat;              // splat: kernel radius and sigma, sheet thickness
    FourierOptions fourier;          // fourier: spectrum resampling filter, zero padding
};

// The names makeRenderer() knows, with "auto" first: the fastest renderer this machine can run.
std::vector<std::string> rendererNames();

// "raymarch", "slice", "shearwarp", "splat", "fourier", "reference", or "auto": the GL ray-marcher where a GL context
// can be made, else the reference (said on stderr with options.verbose). Throws UsageError for an unknown name, GlUnavailable when a GL
// renderer is asked for by name and no context can be made.
std::unique_ptr<Renderer> makeRenderer(const std::string& name, const RendererOptions& options = {});

}  // namespace volscope
