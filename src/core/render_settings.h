// How to render (image size, mode, sampling, skips) and what a render did. Plain data, shared by every renderer,
// the session file and the command line.
#pragma once

#include <atomic>
#include <cstdint>
#include <exception>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/optics.h"
#include "core/scene.h"

namespace volscope {

inline std::string compositeModeName(CompositeMode mode) {
    switch (mode) {
        case CompositeMode::Composite: return "composite";
        case CompositeMode::Mip: return "mip";
        case CompositeMode::MinIp: return "minip";
        case CompositeMode::Average: return "average";
    }
    return "composite";
}

inline std::optional<CompositeMode> parseCompositeMode(const std::string& name) {
    for (CompositeMode m : {CompositeMode::Composite, CompositeMode::Mip, CompositeMode::MinIp, CompositeMode::Average})
        if (compositeModeName(m) == name) return m;
    return std::nullopt;
}

struct RenderSettings {
    int width = 512;
    int height = 512;
    CompositeMode mode = CompositeMode::Composite;
    // Distance between samples along a ray as a fraction of the smallest voxel spacing (1/8: the reference's default).
    double stepVoxels = 0.125;
    bool earlyTermination = false;
    double terminationAlpha = 0.99;  // stop a ray once its accumulated opacity reaches this
    int threads = 0;                 // 0: all hardware threads
    std::uint64_t seed = 1;          // for jittered ray starts, where a renderer offers them
    // Volumetric shadows (composite mode with shading): each sample's light is attenuated by the material between it
    // and the light (core/classify_and_shade.h, lightTransmittance).
    bool shadows = false;
    Lighting lighting;  // light intensity, ambient and translucency (core/optics.h)
    // A colour bar and a scale bar drawn onto the finished image (core/legend.h); renderers themselves ignore it.
    bool legend = false;
    bool verbose = false;
    // Set by an interactive caller (the viewer's render thread), never saved: once it reads true, a CPU renderer
    // stops between tiles, bands or slices and throws RenderCancelled, so a new camera or TF need not wait for the
    // old frame. Null: the render runs to its end.
    const std::atomic<bool>* cancel = nullptr;
    // Set by an interactive caller for a frame shown while the view moves (the viewer's previews), never saved: a
    // renderer may draw it from what it prepared for an earlier view rather than prepare the exact one (shear-warp:
    // the run-length copy of the same principal axis in the other scanline order, ScanlineRule).
    bool preview = false;

    bool cancelled() const { return cancel && cancel->load(std::memory_order_relaxed); }
    void throwIfCancelled() const;

    double stepMillimetres(const Scene& scene) const {
        return stepVoxels * scene.volume().geometry().smallestSpacing();
    }
};

// A render stopped because its caller asked (RenderSettings::cancel): not an error, the image is discarded.
struct RenderCancelled : std::exception {
    const char* what() const noexcept override { return "render cancelled"; }
};

inline void RenderSettings::throwIfCancelled() const {
    if (cancelled()) throw RenderCancelled{};
}

// What a render did, for `render --stats` and the benchmark.
struct RenderStats {
    std::vector<std::pair<std::string, double>> stageMilliseconds;  // in the order the stages ran
    std::uint64_t raysCast = 0;
    std::uint64_t samplesTaken = 0;
    std::uint64_t samplesSkipped = 0;  // samples a renderer did not take because it knew they could not contribute
    std::map<std::string, double> extra;  // renderer-specific figures

    void addStage(std::string name, double milliseconds) { stageMilliseconds.emplace_back(std::move(name), milliseconds); }
    double totalMilliseconds() const {
        double t = 0;
        for (const auto& [name, ms] : stageMilliseconds) t += ms;
        return t;
    }
    // The extra figure `key`, or `otherwise` where this render did not report it.
    double extraOr(const std::string& key, double otherwise) const {
        const auto it = extra.find(key);
        return it == extra.end() ? otherwise : it->second;
    }
};

// Whether a stage prepares the scene (classification, upload, spectra, value ranges, splat lists, the light volume of
// shadows) rather than draws the view: paid again when the volume or the TF (or the light) changes, not when the
// camera moves.
inline bool isPreparationStage(std::string_view stage) {
    return stage == "classify" || stage == "upload" || stage == "spectrum" || stage == "ranges" || stage == "list" ||
           stage == "light";
}

}  // namespace volscope
