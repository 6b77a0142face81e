#include "render/quality_levels.h"

#include <set>

#include "core/error.h"
#include "render/render_options.h"

namespace volscope {

std::string_view qualityLevelName(QualityLevel level) {
    switch (level) {
        case QualityLevel::Draft: return "draft";
        case QualityLevel::Normal: return "normal";
        case QualityLevel::High: return "high";
    }
    return "normal";
}

std::optional<QualityLevel> parseQualityLevel(std::string_view name) {
    for (QualityLevel level : kQualityLevels)
        if (qualityLevelName(level) == name) return level;
    return std::nullopt;
}

namespace {

using enum QualityLevel;

// The table. Each value is from the bench's front (docs/BENCHMARKS.md, "Quality levels", with the commands and
// figures); the bench fails when a measured level breaks its promise.
std::vector<QualityEntry> makeQualityTable() {
    // Draft for the ray casters: one-voxel steps (normal takes 1/8) and early termination at 0.95. Half-voxel
    // steps, the first choice, fell short of kDraftSpeedup on the 64^3 and 128^3 phantoms, whose frames carry fixed
    // costs (docs/BENCHMARKS.md, "Quality levels (issue 29)").
    const std::vector<QualityKnob> draftRays = {{"step", "1"}, {"early-termination", "on"},
                                                {"termination-alpha", "0.95"}};
    return {
        {"raymarch", Draft, draftRays, 0.0, kDraftSpeedup},
        {"raymarch", Normal, {}},
        // Normal's 1/8-voxel step is already on the front within kHighRmse (the reference's own sampling but in
        // float): high keeps it.
        {"raymarch", High, {}, kHighRmse},
        {"slice", Draft, draftRays, 0.0, 3.0,
         "4x on the CT head; on the 64^3 Marschner-Lobb the opaque-pixel marks of early termination cost about what "
         "the coarser spacing saves on a translucent scene (3.8x measured)"},
        {"slice", Normal, {}},
        {"slice", High, {}, kHighRmse},
        {"reference", Draft, draftRays, 0.0, kDraftSpeedup},
        {"reference", Normal, {}},
        {"reference", High, {}, kHighRmse},
        {"shearwarp", Draft, {{"early-termination", "on"}, {"termination-alpha", "0.95"}}, 0.0, 0.0,
         "one sample per voxel slice is the method's least work; early termination at 0.95 saves little"},
        {"shearwarp", Normal, {}},
        // Shear-warp deluxe: post-classified, 8 samples a voxel slice (the reference's eighth of a voxel), the
        // intermediate image on the final one's pixels (matched sampling 1; on the bench's views about the up axis
        // the warp then blends nothing). Four samples a slice left Shepp-Logan's edges and ct-u8-ramp at
        // 0.0051-0.0053 (docs/BENCHMARKS.md, "Quality high for shear-warp at eight samples a slice").
        {"shearwarp", High, {{"post-classified", "on"}, {"intermediate-slices", "8"}, {"matched-sampling", "1"}},
         kHighRmse},
        {"splat", Draft, {{"splat-radius", "1"}, {"splat-sheet", "1"}}, 0.0, 0.0,
         "the footprints' cost is per voxel: a smaller kernel and thicker sheets save 2.1-2.6x"},
        {"splat", Normal, {}},
        {"splat", High, {{"splat-sheet", "0.25"}}, 0.0, 0.0,
         "a Gaussian reconstruction blurs the trilinear reference: 0.004 on ct-bone, 0.011 on Marschner-Lobb"},
        {"fourier", Draft, {{"fourier-filter", "linear"}}, 0.0, 0.0,
         "the linear filter halves the spectrum's slice, 2-2.6x; the inverse FFT stays"},
        {"fourier", Normal, {}},
        // Padding 2 measured no better (ct-bone 0.0068 against 0.0069) and worse on Marschner-Lobb (0.061 against
        // 0.018): high keeps the defaults.
        {"fourier", High, {}, 0.0, 0.0,
         "the resampled spectrum's error (0.007-0.018 at the defaults) is the method's; no knob measured lowers it"},
    };
}

}  // namespace

std::span<const QualityEntry> qualityTable() {
    static const std::vector<QualityEntry> table = makeQualityTable();
    return table;
}

const QualityEntry* findQualityEntry(std::string_view renderer, QualityLevel level) {
    for (const QualityEntry& e : qualityTable())
        if (e.renderer == renderer && e.level == level) return &e;
    return nullptr;
}

std::optional<double> typicalRmse(std::string_view renderer, QualityLevel level) {
    // RMSE over RGB against the reference at normal (step 1/8): ct-bone on the CT head (/work/data/head.nrrd, the
    // head of data/Cranium.inv3), azimuth 45, 256x256, docs/BENCHMARKS.md "The viewer fast by default" with its
    // command (the ray renderers' draft remeasured at one-voxel steps, the same command; shear-warp's high at eight
    // samples a slice, "Quality high for shear-warp at eight samples a slice"); fourier from the bench's ct-bone scene in
    // average mode (its only one; "Current figures").
    struct Measured {
        std::string_view renderer;
        double draft, normal, high;
    };
    static constexpr Measured kMeasured[] = {
        {"raymarch", 0.0116, 0.000002, 0.000002}, {"slice", 0.0094, 0.0014, 0.0014},
        {"reference", 0.0116, 0.0, 0.0},          {"shearwarp", 0.0162, 0.0156, 0.0018},
        {"splat", 0.0116, 0.0057, 0.0041},        {"fourier", 0.0674, 0.0069, 0.0069},
    };
    for (const Measured& m : kMeasured)
        if (m.renderer == renderer) return level == QualityLevel::Draft ? m.draft : level == QualityLevel::High ? m.high : m.normal;
    return std::nullopt;
}

void applyQualityLevel(RenderConfig& config, QualityLevel level) {
    static const RenderConfig defaults;
    std::set<std::string> named;
    for (const QualityEntry& e : qualityTable())
        for (const QualityKnob& k : e.knobs) named.insert(k.option);
    for (const std::string& name : named) {
        const RenderOption* o = findRenderOption(name);
        VS_CHECK(o != nullptr && "a quality level names an option the table does not have");
        o->set(config, o->get(defaults));
    }
    for (const QualityEntry& e : qualityTable())
        if (e.level == level)
            for (const QualityKnob& k : e.knobs) setOption(config, *findRenderOption(k.option), k.value);
    config.quality = level;
}

}  // namespace volscope
