// `volscope suggest-tf`: a transfer function from Kindlmann & Durkin's boundary model (core/boundary_suggestion.h),
// written atomically as a volscope TF preset; one JSON line on stdout says what was found.
#include <cstdio>

#include <nlohmann/json.hpp>

#include "cli/commands.h"
#include "core/boundary_suggestion.h"
#include "core/error.h"
#include "io/atomic_write.h"
#include "io/preset_io.h"

namespace volscope::cli {

void runSuggestTf(const SuggestTfOptions& o) {
    BoundarySuggestionOptions options;
    options.valueBins = o.bins;
    options.width = o.width;
    options.peak = o.peak;
    options.offset = o.offset;
    options.gradientThresholdFraction = o.gradientThreshold;
    if (o.output.extension() != ".json") throw UsageError("--output must be a .json file, got '" + o.output.string() + "'");
    checkWritableDestination(o.output);

    const Volume volume = readVolumeShowingProgress(o.input.path, o.input.read);
    const BoundarySuggestion s = suggestBoundaries(volume, options);
    Preset preset;
    preset.transferFunction = s.transferFunction;
    preset.description = "Kindlmann & Durkin boundaries of " + o.input.path.filename().string() +
                         ": sigma " + std::to_string(s.sigma) + " mm";
    writePresetFile(preset, o.output);

    nlohmann::json summary = {{"sigma_mm", s.sigma}, {"gradient_threshold", s.gradientThreshold},
                              {"boundaries", nlohmann::json::array()}};
    for (const SuggestedBoundary& b : s.boundaries)
        summary["boundaries"].push_back({{"low", b.valueLow}, {"high", b.valueHigh}, {"peak_value", b.peakValue},
                                         {"peak_alpha", b.peakAlpha}, {"mean_gradient", b.meanGradient}});
    std::printf("%s\n", summary.dump().c_str());
}

}  // namespace volscope::cli
