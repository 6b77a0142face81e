// Making a renderer by name, for the command line, the viewer and the benchmark.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "render/renderer.h"

namespace volscope {

enum class GlBackend { Auto, Egl, OsMesa };

struct RendererOptions {
    GlBackend gl = GlBackend::Auto;
    bool verbose = false;
};

// The names makeRenderer() knows, with "auto" first: the fastest renderer this machine can run.
std::vector<std::string> rendererNames();

// "reference", ... or "auto". Throws UsageError for an unknown name, GlUnavailable when a GL renderer is asked for
// and no context can be made.
std::unique_ptr<Renderer> makeRenderer(const std::string& name, const RendererOptions& options = {});

}  // namespace volscope
