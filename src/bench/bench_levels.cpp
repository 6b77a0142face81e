// The quality levels' check (render/quality_levels.h): each renderer's sweep runs its three levels, and every
// (scene, view) where all three ran is held to the table's promises.
#include <cstdio>

#include "bench/bench.h"
#include "render/render_options.h"

namespace volscope::bench {

namespace {

// A speed promise is checked where normal's frame takes at least this long: below it a frame's fixed costs (the
// warp, thread start, a GL round trip) dominate, which no level changes (the bench's tiny test runs are there).
constexpr double kMinCheckedNormalMs = 50.0;

}  // namespace

std::string qualityVariantName(QualityLevel level) { return "quality=" + std::string(qualityLevelName(level)); }

void addQualityVariants(std::vector<RendererSweep>& sweeps) {
    for (RendererSweep& sweep : sweeps)
        for (QualityLevel level : kQualityLevels) {
            if (!findQualityEntry(sweep.renderer, level)) continue;
            sweep.variants.push_back({qualityVariantName(level), [level](Knobs& k) {
                                          RenderConfig c;
                                          c.settings = k.settings;
                                          c.options = k.options;
                                          applyQualityLevel(c, level);
                                          k.settings = c.settings;
                                          k.options = c.options;
                                      },
                                      true});
        }
}

std::vector<std::string> checkQualityLevels(const BenchResults& results, std::string& table) {
    std::vector<std::string> broken;
    char line[512];
    table = "| scene | view | renderer | level | RMSE | ms | normal / level | VTK fixed-point / level (its RMSE) | "
            "promise | kept |\n|---|---|---|---|---|---|---|---|---|---|\n";
    auto find = [&](const Measurement& like, QualityLevel level) -> const Measurement* {
        for (const Measurement& m : results.measurements)
            if (!m.peer && m.scene == like.scene && m.view == like.view && m.renderer == like.renderer &&
                m.settings == qualityVariantName(level))
                return &m;
        return nullptr;
    };
    // The peer of issue 29's comparison, in the same cell (with --peers): its frame over the level's, and its error,
    // which no setting of it brings under 0.029 on the CT head (docs/BENCHMARKS.md, "Shear-warp deluxe on the final
    // image's pixels").
    auto vtkFixedPoint = [&](const Measurement& like) -> const Measurement* {
        for (const Measurement& m : results.measurements)
            if (m.peer && m.renderer == "vtk-fixedpoint" && m.scene == like.scene && m.view == like.view) return &m;
        return nullptr;
    };
    for (const Measurement& normal : results.measurements) {
        if (normal.peer || normal.settings != qualityVariantName(QualityLevel::Normal)) continue;
        for (QualityLevel level : kQualityLevels) {
            const Measurement* m = find(normal, level);
            const QualityEntry* e = findQualityEntry(normal.renderer, level);
            if (!m || !e) continue;
            const double speedup = m->medianMs > 0.0 ? normal.medianMs / m->medianMs : 0.0;
            std::string promise = "-";
            bool kept = true;
            if (e->maxRmse > 0.0) {
                std::snprintf(line, sizeof line, "RMSE <= %g", e->maxRmse);
                promise = line;
                kept = m->rmse <= e->maxRmse;
            } else if (e->minSpeedup > 0.0) {
                std::snprintf(line, sizeof line, ">= %gx faster", e->minSpeedup);
                promise = line;
                if (normal.medianMs >= kMinCheckedNormalMs) kept = speedup >= e->minSpeedup;
                else promise += " (not checked: normal under 50 ms)";
            }
            if (!e->unmet.empty()) promise += " (" + std::string(qualityLevelName(level)) + "'s usual promise not made)";
            std::string peer = "-";
            if (const Measurement* vtk = vtkFixedPoint(normal); vtk && m->medianMs > 0.0) {
                std::snprintf(line, sizeof line, "%.2f (%.3g)", vtk->medianMs / m->medianMs, vtk->rmse);
                peer = line;
            }
            std::snprintf(line, sizeof line, "| %s | %s | %s | %s | %.5f | %.2f | %.2f | %s | %s | %s |\n",
                          normal.scene.c_str(), normal.view.c_str(), normal.renderer.c_str(),
                          std::string(qualityLevelName(level)).c_str(), m->rmse, m->medianMs, speedup, peer.c_str(),
                          promise.c_str(), kept ? "yes" : "NO");
            table += line;
            if (!kept) {
                std::snprintf(line, sizeof line,
                              "quality level %s of %s broke its promise (%s) on %s %s: RMSE %.5f, %.2fx faster than "
                              "normal",
                              std::string(qualityLevelName(level)).c_str(), normal.renderer.c_str(), promise.c_str(),
                              normal.scene.c_str(), normal.view.c_str(), m->rmse, speedup);
                broken.push_back(line);
            }
        }
    }
    return broken;
}

}  // namespace volscope::bench
