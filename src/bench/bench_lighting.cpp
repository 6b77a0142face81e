// `volscope bench --section lighting`: volumetric shadows and translucency (issue 28) on the CT head, each GL
// renderer against the shadowed reference (core/classify_and_shade.h, a shadow ray per sample in double precision):
// - the slicer's half-angle slicing (Kniss et al. 2002) over light-buffer sizes and steps (slice spacing), the
//   ray-marcher's light volume (Behrens & Ratering 1998) over steps and near shadow rays: frame time against RMSE;
// - the cost of shadows: unshadowed and shadowed frames of the same renderer in alternating rounds, the ratio of
//   each round's medians, and the median of those ratios (the machine's load drifts between rounds, not within);
// - the latency of a camera move with the light fixed and of a light move, with the stages that ran (the
//   ray-marcher's "light" stage is its light volume's sweep: it must run on a light move, never on a camera move);
// - translucency (Kniss et al. 2003's forward-scattered light, blurred over its cone) in the slicer and the
//   ray-marcher against the translucent reference.
// Records (harness.h, volscope-bench/1) in OUTPUT/lighting.jsonl; a Markdown table on stdout.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <tuple>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include "bench/bench.h"
#include "bench/bench_sections.h"
#include "bench/harness.h"
#include "core/error.h"
#include "core/image.h"
#include "render/renderer.h"
#include "render/renderers.h"

namespace volscope::bench {

namespace {

struct LightingConfig {
    std::filesystem::path ctPath, output = "bench_out";
    std::vector<std::string> presets = {"ct-bone", "ct-skin"};
    int size = 96;
    int frames = 3;
    int rounds = 3;
    std::vector<double> toLight = {1.0, -1.0, 1.0};  // patient LPS: the patient's upper left front
    std::vector<int> lightBuffers = {128, 256, 384, 512, 1024};  // 384: the slicer's default (SlicingOptions)
    std::vector<double> steps = {0.5, 0.25, 0.125};
    std::vector<int> nearShadows = {0, 2};
    double translucency = 0.5;
    // What to measure: "error" (the sweeps against the reference), "cost" (shadows' cost and the two latencies),
    // "translucency"; the reference is rendered only for "error" and "translucency".
    std::vector<std::string> parts = {"error", "cost", "translucency"};
    bool wants(const std::string& part) const { return std::find(parts.begin(), parts.end(), part) != parts.end(); }
    std::vector<std::string> renderers = {"slice", "raymarch"};  // the GL renderers that cost and translucency time
    gl::GlBackend gl = gl::GlBackend::Auto;
};

// 0.125, 0.5: the shortest text that reads back as the number.
std::string formatStep(double v) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%g", v);
    return buffer;
}

struct Timed {
    Image image;
    double medianMs = 0, minMs = 0;
    int frames = 0;
    RenderStats lastStats;
};

// One warm-up frame (uploads, the light volume), then `frames` timed frames of an unchanged scene and camera.
Timed timeRenderer(Renderer& renderer, const Scene& scene, const Camera& camera, const RenderSettings& settings,
                   int frames, const std::string& id) {
    Timed t;
    RenderStats warm;
    renderer.renderInto(scene, camera, settings, warm, t.image);
    const FrameTimes times = timeFrames(id, frames, [&] {
        t.lastStats = {};
        renderer.renderInto(scene, camera, settings, t.lastStats, t.image);
    });
    t.medianMs = times.medianMs;
    t.minMs = times.minMs;
    t.frames = int(times.frameMs.size());
    return t;
}

double oneFrameMs(Renderer& renderer, const Scene& scene, const Camera& camera, const RenderSettings& settings,
                  RenderStats& stats, Image& image) {
    const auto start = std::chrono::steady_clock::now();
    renderer.renderInto(scene, camera, settings, stats, image);
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

std::string stagesText(const RenderStats& stats) {
    std::string s;
    char buffer[96];
    for (const auto& [name, ms] : stats.stageMilliseconds) {
        std::snprintf(buffer, sizeof buffer, "%s%s %.0f ms", s.empty() ? "" : ", ", name.c_str(), ms);
        s += buffer;
    }
    return s;
}

void setError(Record& r, const ImageDifference& d) {
    r.hasError = true;
    r.rmse = d.rmse;
    r.psnr = d.psnr;
    r.ssim = d.ssim;
    r.maxAbs = d.maxAbs;
}

struct LitScene {
    const BenchScene& bench;
    Scene scene;
    Camera camera;
    RenderSettings settings;  // shadowed, at the defaults
    RendererOptions options;
    glm::dvec3 toLight{0.0};

    Record record(const LightingConfig& config, const std::string& renderer, const std::string& variant) const {
        return Record{.program = "volscope-bench", .section = "lighting", .scene = bench.name, .view = "front",
                      .renderer = renderer, .variant = variant, .size = squareSize(config.size)};
    }
};

// Run time against error: the slicer's light buffer and step, the ray-marcher's step and near shadow ray, against
// the shadowed reference (step 1/8); and translucency in both GL renderers against the translucent reference.
void measureError(const LitScene& lit, const LightingConfig& config, RecordFile& records) {
    const Scene& scene = lit.scene;
    const Camera& camera = lit.camera;
    std::unique_ptr<Renderer> reference = makeRenderer("reference", lit.options);
    RenderStats ignored;
    const auto referenceStart = std::chrono::steady_clock::now();
    const Image truth = reference->render(scene, camera, lit.settings, ignored);
    const double referenceMs =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - referenceStart).count();
    RenderSettings unshadowed = lit.settings;
    unshadowed.shadows = false;
    const double shadowEffect = compareImages(reference->render(scene, camera, unshadowed, ignored), truth).rmse;
    std::printf("\nreference %.0f ms; unshadowed against shadowed RMSE %.4f\n\n", referenceMs, shadowEffect);
    Record ref = lit.record(config, "reference", "shadows");
    ref.frames = 1;
    ref.medianMs = ref.minMs = referenceMs;
    ref.figures["unshadowed_rmse"] = shadowEffect;
    records.write(ref);

    if (config.wants("error")) {
        std::printf("| renderer | light buffer | near shadow | step | median ms | RMSE | SSIM |\n"
                    "|---|---|---|---|---|---|---|\n");
        auto measure = [&](const std::string& name, const RendererOptions& o, double step, const std::string& variant,
                           std::map<std::string, double> figures) {
            std::unique_ptr<Renderer> r = makeRenderer(name, o);
            RenderSettings s = lit.settings;
            s.stepVoxels = step;
            const Timed t = timeRenderer(*r, scene, camera, s, config.frames, "lighting/" + name + "/" + variant);
            const ImageDifference d = compareImages(t.image, truth);
            Record rec = lit.record(config, name, variant);
            rec.frames = t.frames;
            rec.medianMs = t.medianMs;
            rec.minMs = t.minMs;
            setError(rec, d);
            rec.figures = std::move(figures);
            records.write(rec);
            return std::pair{t.medianMs, d};
        };
        for (int lightBuffer : config.lightBuffers)
            for (double step : config.steps) {
                RendererOptions o = lit.options;
                o.slicing.lightBufferSize = lightBuffer;
                const auto [ms, d] = measure("slice", o, step,
                                             "light-buffer=" + std::to_string(lightBuffer) + " step=" + formatStep(step),
                                             {{"light_buffer", double(lightBuffer)}, {"step", step}});
                std::printf("| slice | %d | - | %s | %.0f | %.4f | %.4f |\n", lightBuffer, formatStep(step).c_str(), ms,
                            d.rmse, d.ssim);
            }
        for (int near : config.nearShadows)
            for (double step : config.steps) {
                RendererOptions o = lit.options;
                o.raymarch.nearShadowVoxels = near;
                const auto [ms, d] = measure("raymarch", o, step,
                                             "near-shadow=" + std::to_string(near) + " step=" + formatStep(step),
                                             {{"near_shadow", double(near)}, {"step", step}});
                std::printf("| raymarch | - | %d | %s | %.0f | %.4f | %.4f |\n", near, formatStep(step).c_str(), ms,
                            d.rmse, d.ssim);
            }
    }

    if (config.wants("translucency")) {
        RenderSettings translucent = lit.settings;
        translucent.lighting.translucency = config.translucency;
        const Image translucentTruth = reference->render(scene, camera, translucent, ignored);
        const double effect = compareImages(translucentTruth, truth).rmse;
        for (const std::string& name : config.renderers) {
            std::unique_ptr<Renderer> r = makeRenderer(name, lit.options);
            const Timed t = timeRenderer(*r, scene, camera, translucent, config.frames,
                                         std::string("lighting/translucency/") + name);
            const ImageDifference d = compareImages(t.image, translucentTruth);
            Record rec = lit.record(config, name, "translucency=" + formatStep(config.translucency));
            rec.frames = t.frames;
            rec.medianMs = t.medianMs;
            rec.minMs = t.minMs;
            setError(rec, d);
            rec.figures = {{"translucency", config.translucency}, {"effect_rmse", effect}};
            records.write(rec);
            std::printf("\ntranslucency %s, %s: %.0f ms, RMSE %.4f against the translucent reference (which differs "
                        "from the shadowed one by RMSE %.4f)\n",
                        formatStep(config.translucency).c_str(), name.c_str(), t.medianMs, d.rmse, effect);
        }
    }
}

// The cost of shadows at the defaults (unshadowed and shadowed frames alternating), and the latency of a camera move
// with the light fixed and of a light move, with the stages each ran.
void measureCost(const LitScene& lit, const LightingConfig& config, RecordFile& records) {
    const Scene& scene = lit.scene;
    const Camera& camera = lit.camera;
    RenderSettings unshadowed = lit.settings;
    unshadowed.shadows = false;
    std::printf("\n| renderer | unshadowed ms | shadowed ms | ratio (median of rounds; range) | camera move | "
                "light move |\n|---|---|---|---|---|---|\n");
    for (const std::string& name : config.renderers) {
        std::unique_ptr<Renderer> r = makeRenderer(name, lit.options);
        std::vector<double> plain, shadowed, ratios;
        for (int round = 0; round < config.rounds; ++round) {
            const std::string id = std::string("lighting/cost/") + name + "/" + std::to_string(round);
            const Timed off = timeRenderer(*r, scene, camera, unshadowed, config.frames, id + "/off");
            const Timed on = timeRenderer(*r, scene, camera, lit.settings, config.frames, id + "/on");
            plain.push_back(off.medianMs);
            shadowed.push_back(on.medianMs);
            ratios.push_back(on.medianMs / off.medianMs);
        }
        const double ratio = median(ratios);
        const auto [lo, hi] = std::minmax_element(ratios.begin(), ratios.end());
        // A camera move with the light fixed, then a light move with the camera fixed (10 degrees each).
        Image image;
        RenderStats warm, cameraStats, lightStats;
        r->renderInto(scene, camera, lit.settings, warm, image);
        Camera moved = camera;
        moved.azimuthDegrees += 10.0;
        const double cameraMs = oneFrameMs(*r, scene, moved, lit.settings, cameraStats, image);
        Scene relit = scene;
        const glm::dmat4 turn = glm::rotate(glm::dmat4(1.0), glm::radians(10.0), glm::dvec3(0.0, 0.0, 1.0));
        relit.lights[0].direction = glm::normalize(glm::dvec3(turn * glm::dvec4(lit.toLight, 0.0)));
        const double lightMs = oneFrameMs(*r, relit, moved, lit.settings, lightStats, image);
        Record cost = lit.record(config, name, "shadow cost");
        cost.frames = config.frames * config.rounds;
        cost.medianMs = median(shadowed);
        cost.figures = {{"unshadowed_ms", median(plain)}, {"ratio", ratio}, {"ratio_min", *lo}, {"ratio_max", *hi},
                        {"rounds", double(config.rounds)}};
        records.write(cost);
        for (const auto& [event, ms, stats] : {std::tuple{"camera move", cameraMs, &cameraStats},
                                               std::tuple{"light move", lightMs, &lightStats}}) {
            Record l = lit.record(config, name, event);
            l.frames = 1;
            l.medianMs = l.minMs = ms;
            for (const auto& [stage, stageMs] : stats->stageMilliseconds) l.figures[stage + "_ms"] = stageMs;
            l.notes["stages"] = stagesText(*stats);
            records.write(l);
        }
        std::printf("| %s | %.0f | %.0f | %.2fx (%.2f-%.2f) | %.0f ms: %s | %.0f ms: %s |\n", name.c_str(), median(plain),
                    median(shadowed), ratio, *lo, *hi, cameraMs, stagesText(cameraStats).c_str(), lightMs,
                    stagesText(lightStats).c_str());
    }
}

void runPreset(const BenchScene& bench, const LightingConfig& config, RecordFile& records) {
    LitScene lit{bench, *bench.scene, Camera{}, RenderSettings{}, RendererOptions{}};
    lit.toLight = glm::normalize(glm::dvec3(config.toLight[0], config.toLight[1], config.toLight[2]));
    lit.scene.lights = {Light{lit.toLight, glm::dvec3(1.0), false}};
    lit.camera = frameVolume(lit.scene.volume().geometry());
    fitToVolume(lit.camera, lit.scene.volume().geometry(), 1.0);
    lit.settings.width = lit.settings.height = config.size;
    lit.settings.shadows = true;
    lit.options.gl = config.gl;
    std::printf("\n### %s, %dx%d, light %g,%g,%g\n", bench.name.c_str(), config.size, config.size, config.toLight[0],
                config.toLight[1], config.toLight[2]);
    if (config.wants("error") || config.wants("translucency")) measureError(lit, config, records);
    if (config.wants("cost")) measureCost(lit, config, records);
}

}  // namespace

int lightingMain(int argc, char** argv) {
    CLI::App app{"volscope bench --section lighting: shadows and translucency against the shadowed reference, their "
                 "cost, and the latency of a camera move and a light move"};
    app.name("volscope bench --section lighting");
    std::string section, gl = "auto";
    LightingConfig config;
    app.add_option("--section", section, "lighting (this)");
    app.add_option("--ct", config.ctPath, "The CT head (default: data/Cranium.inv3)");
    app.add_option("--presets", config.presets, "The CT presets")->delimiter(',')->capture_default_str();
    app.add_option("--size", config.size, "Image side, pixels")->capture_default_str();
    app.add_option("--frames", config.frames, "Timed frames per measurement after a warm-up")->capture_default_str();
    app.add_option("--rounds", config.rounds, "Alternating rounds of the shadows' cost")->capture_default_str();
    app.add_option("--light-direction", config.toLight, "x,y,z toward the light, patient LPS")
        ->delimiter(',')
        ->expected(3)
        ->capture_default_str();
    app.add_option("--light-buffers", config.lightBuffers, "The slicer's light-buffer sizes")
        ->delimiter(',')
        ->capture_default_str();
    app.add_option("--steps", config.steps, "Steps (slice spacing), voxels")->delimiter(',')->capture_default_str();
    app.add_option("--near-shadows", config.nearShadows, "The ray-marcher's near shadow rays, voxels")
        ->delimiter(',')
        ->capture_default_str();
    app.add_option("--translucency", config.translucency, "Translucency measured in the GL renderers")->capture_default_str();
    app.add_option("--parts", config.parts, "What to measure: error, cost, translucency")
        ->delimiter(',')
        ->capture_default_str();
    app.add_option("--renderers", config.renderers, "The GL renderers timed by cost and translucency: slice, raymarch")
        ->delimiter(',')
        ->capture_default_str();
    app.add_option("--gl", gl, "auto, egl or osmesa")->capture_default_str();
    app.add_option("--output,-o", config.output, "Output folder (writes lighting.jsonl)")->capture_default_str();
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : static_cast<int>(ExitCode::Usage);
    }
    return reportErrors([&] {
        if (config.size < 8 || config.size > 4096) throw UsageError("--size must be 8..4096");
        if (config.frames < 1 || config.rounds < 1) throw UsageError("--frames and --rounds must be at least 1");
        if (!(glm::length(glm::dvec3(config.toLight[0], config.toLight[1], config.toLight[2])) > 0.0))
            throw UsageError("--light-direction must not be 0,0,0");
        for (double s : config.steps)
            if (!(s > 0.0 && s <= 8.0)) throw UsageError("--steps must be in (0, 8] each");
        for (int b : config.lightBuffers)
            if (b < 16 || b > 8192) throw UsageError("--light-buffers must be 16..8192 each");
        for (int n : config.nearShadows)
            if (n < 0 || n > 16) throw UsageError("--near-shadows must be 0..16 each");
        for (const std::string& name : config.renderers)
            if (name != "slice" && name != "raymarch")
                throw UsageError("--renderers must be slice or raymarch each, got '" + name + "'");
        for (const std::string& part : config.parts)
            if (part != "error" && part != "cost" && part != "translucency")
                throw UsageError("--parts must be error, cost or translucency each, got '" + part + "'");
        if (!(config.translucency > 0.0 && config.translucency <= 1.0))
            throw UsageError("--translucency must be in (0, 1]");
        const std::optional<gl::GlBackend> backend = gl::parseGlBackend(gl);
        if (!backend) throw UsageError("--gl must be auto, egl or osmesa, got '" + gl + "'");
        config.gl = *backend;
        std::filesystem::create_directories(config.output);
        std::filesystem::remove(config.output / "lighting.jsonl");
        RecordFile records(config.output / "lighting.jsonl", currentRun(commandLine("volscope bench", argc, argv)));
        const std::vector<BenchScene> scenes = makeScenes(config.presets, config.ctPath, 0);
        if (scenes.empty()) throw UsageError("no CT head to light: give --ct PATH");
        for (const BenchScene& scene : scenes) runPreset(scene, config, records);
        std::printf("\nwrote %s\n", records.path().c_str());
        return 0;
    });
}

}  // namespace volscope::bench
