// The engine of `volscope bench`: for each scene, view, renderer and variant, a cold first frame (upload and
// classification are read from its stages), one warm-up frame, then the timed frames through Google Benchmark (one
// iteration per repetition, wall-clock time: the renderers are multi-threaded or draw on a GL device, so CPU time of
// the calling thread would say nothing), and the error of the last frame against the reference.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <unistd.h>

#include <benchmark/benchmark.h>

#include "bench/bench.h"
#include "core/error.h"
#include "io/progress_bar.h"

namespace volscope::bench {

namespace {

double millisecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

double stageMs(const RenderStats& stats, const std::string& name) {
    double ms = 0.0;
    for (const auto& [stage, t] : stats.stageMilliseconds)
        if (stage == name) ms += t;
    return ms;
}

bool hasStage(const RenderStats& stats, const std::string& name) {
    return std::any_of(stats.stageMilliseconds.begin(), stats.stageMilliseconds.end(),
                       [&](const auto& s) { return s.first == name; });
}


double loadAverage() {
    std::ifstream in("/proc/loadavg");
    double load = -1.0;
    in >> load;
    return load;
}

struct Measured {
    Measurement m;
    Image image;
};

// A variant ready to draw: its knobs, its renderer and the view's camera.
struct PreparedVariant {
    Knobs knobs;
    std::unique_ptr<Renderer> renderer;
    Camera camera;
};

PreparedVariant prepare(const BenchScene& scene, const BenchView& view, const RendererSweep& sweep,
                        const Variant& variant, const BenchConfig& config) {
    PreparedVariant p;
    p.knobs.settings.width = p.knobs.settings.height = config.size;
    p.knobs.options.gl = config.gl;
    p.knobs.settings.mode = sweep.mode;
    variant.apply(p.knobs);
    p.renderer = makeRenderer(sweep.renderer, p.knobs.options);
    p.camera = viewCamera(scene, view);
    return p;
}

Measured measure(const BenchScene& scene, const BenchView& view, const Image& reference, const RendererSweep& sweep,
                 const Variant& variant, const BenchConfig& config, std::string* glDescription) {
    PreparedVariant prepared = prepare(scene, view, sweep, variant, config);
    const Knobs& knobs = prepared.knobs;
    Renderer* renderer = prepared.renderer.get();
    if (glDescription && glDescription->empty() && renderer->describe() != renderer->name())
        *glDescription = renderer->describe();
    const Camera& camera = prepared.camera;

    Measured out;
    Measurement& m = out.m;
    m.scene = scene.name;
    m.view = view.name;
    m.renderer = sweep.renderer;
    m.settings = variant.name;
    m.mode = sweep.mode;

    RenderStats cold;
    auto start = std::chrono::steady_clock::now();
    renderer->render(*scene.scene, camera, knobs.settings, cold);
    m.firstFrameMs = millisecondsSince(start);
    m.uploadMs = stageMs(cold, "upload");
    m.classifyMs = stageMs(cold, "classify");

    RenderStats warm;
    start = std::chrono::steady_clock::now();
    renderer->renderInto(*scene.scene, camera, knobs.settings, warm, out.image);
    const double warmMs = millisecondsSince(start);
    const int frames = framesFor(warmMs, config);

    std::vector<RenderStats> frameStats;
    frameStats.reserve(std::size_t(frames));
    const FrameTimes timed =
        timeFrames(scene.name + "/" + view.name + "/" + sweep.renderer + "/" + variant.name, frames, [&] {
            RenderStats stats;
            // Into the same Image every frame, as a viewer draws (a renderer that can reuses its storage).
            renderer->renderInto(*scene.scene, camera, knobs.settings, stats, out.image);
            benchmark::DoNotOptimize(out.image.pixels.data());
            frameStats.push_back(std::move(stats));
        });
    m.frames = static_cast<int>(timed.frameMs.size());
    m.medianMs = timed.medianMs;
    m.minMs = timed.minMs;
    for (const auto& [stage, ms] : frameStats.front().stageMilliseconds) {
        std::vector<double> each;
        for (const RenderStats& s : frameStats) each.push_back(stageMs(s, stage));
        m.medianStageMs.emplace_back(stage, median(each));
    }
    m.samplesTaken = double(frameStats.back().samplesTaken);
    m.samplesSkipped = double(frameStats.back().samplesSkipped);
    const ImageDifference d = compareImages(out.image, reference);
    m.rmse = d.rmse;
    m.psnr = d.psnr;
    m.ssim = d.ssim;
    m.maxAbs = d.maxAbs;
    return out;
}

std::string describeStages(const RenderStats& stats) {
    std::string s;
    char buf[96];
    for (const auto& [stage, ms] : stats.stageMilliseconds) {
        std::snprintf(buf, sizeof buf, "%s%s %.1f", s.empty() ? "" : " + ", stage.c_str(), ms);
        s += buf;
    }
    return s;
}

// Shear-warp says it classified by tf_change_ms (its "classify" stage also covers run-length encoding, which a
// camera move may need once per principal axis); splatting by a "list" stage (its contributing voxels).
bool reclassified(const RenderStats& stats) {
    return stats.extraOr("tf_change_ms", -1.0) >= 0 || hasStage(stats, "list");
}

// What a frame recomputed, from what the renderer says in its stats; empty when it says nothing about caching.
std::string describeRecomputed(const RenderStats& stats) {
    std::vector<std::string> items;
    if (stats.extraOr("uploaded_volume", -1.0) > 0) items.push_back("volume upload");
    if (stats.extraOr("uploaded_gradients", -1.0) > 0) items.push_back("gradient texture");
    if (stats.extraOr("uploaded_tf", -1.0) > 0) items.push_back("TF texture upload");
    if (stats.extraOr("bricks", -1.0) >= 0 && stats.extraOr("uploaded_tf", -1.0) > 0)
        items.push_back("brick occupancy");
    if (stats.extraOr("tf_change_ms", -1.0) >= 0) {  // shear-warp: classification ran (the TF changed)
        char buf[96];
        std::snprintf(buf, sizeof buf, "classification (%.0f bricks reclassified, %.0f kept)",
                      stats.extraOr("reclassified_bricks", 0.0), stats.extraOr("kept_bricks", 0.0));
        items.push_back(buf);
    }
    if (stats.extraOr("encode_ms", -1.0) > 0) items.push_back("run-length encoding of this principal axis's copy");
    if (hasStage(stats, "list")) items.push_back("contributing-voxel list");
    std::string s;
    for (const std::string& i : items) s += (s.empty() ? "" : ", ") + i;
    return s.empty() ? "the frame only" : s;
}

// Camera-move and TF-edit latency of one renderer in its usual configuration: the frame after the change, and
// what it redid. A camera move must not reclassify or upload; a TF edit must not re-upload the volume.
void measureLatency(const BenchScene& bs, const BenchView& view, const RendererSweep& sweep, const Variant& variant,
                    const BenchConfig& config, BenchResults& results) {
    Knobs knobs;
    knobs.settings.width = knobs.settings.height = config.size;
    knobs.options.gl = config.gl;
    knobs.settings.mode = sweep.mode;
    variant.apply(knobs);
    std::unique_ptr<Renderer> renderer = makeRenderer(sweep.renderer, knobs.options);
    Scene scene = *bs.scene;
    Camera camera = viewCamera(bs, view);
    RenderStats cold, warm;
    renderer->render(scene, camera, knobs.settings, cold);
    renderer->render(scene, camera, knobs.settings, warm);
    // A renderer that caches says so: GL renderers report uploads, CPU ones a "classify" (or splatting's "list")
    // stage when they ran it.
    const bool reportsCaching =
        cold.extraOr("uploaded_volume", -1.0) >= 0 || hasStage(cold, "classify") || hasStage(cold, "list");

    // Camera moves: two steps of 5 degrees of azimuth, as a drag in a viewer makes them (from the 45-degree view
    // the first crosses shear-warp's principal-axis switch; the second is a move within one axis).
    auto start = std::chrono::steady_clock::now();
    for (const char* event : {"camera move", "camera move again"}) {
        camera.azimuthDegrees += 5.0;
        RenderStats moved;
        start = std::chrono::steady_clock::now();
        renderer->render(scene, camera, knobs.settings, moved);
        LatencyRow cam{bs.name, sweep.renderer + " " + variant.name, event, millisecondsSince(start),
                       describeStages(moved), describeRecomputed(moved), "ok"};
        if (!reportsCaching) {
            cam.recomputed = "everything: the renderer keeps nothing between frames";
            cam.verdict = "not reported";
        } else if (reclassified(moved) || moved.extraOr("uploaded_tf", -1.0) > 0 ||
                   moved.extraOr("uploaded_volume", -1.0) > 0) {
            cam.verdict = "VIOLATION: a camera move reclassified or uploaded";
        }
        results.latency.push_back(cam);
    }

    // TF edit: every opacity point moved by 1% of the value range (dragging the ramp); the table is rasterised
    // again (Scene::setTransferFunction), then one frame.
    TransferFunction tf = scene.transferFunction();
    const double shift = 0.01 * scene.volume().range().width();
    for (ScalarPoint& p : tf.opacityPoints) p.x += shift;
    RenderStats edited;
    start = std::chrono::steady_clock::now();
    const auto tableStart = start;
    scene.setTransferFunction(tf);
    const double tableMs = millisecondsSince(tableStart);
    renderer->render(scene, camera, knobs.settings, edited);
    char stages[64];
    std::snprintf(stages, sizeof stages, "tf table %.1f + ", tableMs);
    LatencyRow edit{bs.name, sweep.renderer + " " + variant.name, "tf edit", millisecondsSince(start),
                    stages + describeStages(edited), describeRecomputed(edited), "ok"};
    if (!reportsCaching) {
        edit.recomputed = "everything: the renderer keeps nothing between frames";
        edit.verdict = "not reported";
    } else if (edited.extraOr("uploaded_volume", -1.0) > 0) {
        edit.verdict = "VIOLATION: a TF edit re-uploaded the volume";
    }
    results.latency.push_back(edit);
}

void addSkipRows(const BenchScene& scene, const RendererSweep& sweep, const std::map<std::string, Measured>& done,
                 BenchResults& results) {
    const Measured* on = nullptr;
    for (const Variant& v : sweep.variants)
        if (v.skipRole == SkipRole::SkipsOn && done.count(v.name)) on = &done.at(v.name);
    if (!on) return;
    for (const Variant& v : sweep.variants) {
        if (v.skipRole != SkipRole::SkipOff || !done.count(v.name)) continue;
        const Measured& off = done.at(v.name);
        SkipRow row;
        row.scene = scene.name;
        row.renderer = sweep.renderer;
        row.skip = v.skip;
        row.onMs = on->m.medianMs;
        row.offMs = off.m.medianMs;
        row.speedUp = row.offMs / std::max(row.onMs, 1e-9);
        row.rmseOn = on->m.rmse;
        row.rmseOff = off.m.rmse;
        const ImageDifference d = compareImages(on->image, off.image);
        row.rmseAdded = d.rmse;
        row.maxAdded = d.maxAbs;
        row.note = d.maxAbs == 0.0 ? "no pixel changed" : "";
        row.note += " (" + on->m.settings + " against " + off.m.settings + ")";
        results.skips.push_back(row);
    }
    for (const std::string& fixed : sweep.fixedSkips)
        results.skips.push_back({scene.name, sweep.renderer, fixed, 0, 0, 0, 0, 0, 0, 0, "not switchable"});
}

std::string peerName(const Measurement& peer) { return peer.renderer + " " + peer.settings; }

}  // namespace

std::map<std::string, const Measurement*> fastestVariantsWithin(const BenchResults& results, const Measurement& peer,
                                                                double maxRmse) {
    std::map<std::string, const Measurement*> best;
    for (const Measurement& m : results.measurements) {
        if (m.peer || m.scene != peer.scene || m.view != peer.view || m.mode != peer.mode || m.rmse > maxRmse) continue;
        const Measurement*& b = best[m.renderer];
        if (!b || m.medianMs < b->medianMs) b = &m;
    }
    return best;
}

namespace {

// At matched error: for a peer row, each renderer's fastest variant whose RMSE is at most the peer's.
std::map<std::string, const Measurement*> matchedVariants(const BenchResults& results, const Measurement& peer) {
    return fastestVariantsWithin(results, peer, peer.rmse);
}

// volscope / peer at matched error, with the paired rounds' ratio where the peer had them.
void addRatios(BenchResults& results) {
    for (const Measurement& peer : results.measurements) {
        if (!peer.peer) continue;
        for (const auto& [renderer, m] : matchedVariants(results, peer)) {
            PeerRatio r{peer.scene, peer.view, peerName(peer), renderer, m->settings, peer.medianMs, peer.rmse,
                        m->medianMs, m->rmse, m->medianMs / peer.medianMs};
            for (const PairedTiming& p : results.paired)
                if (p.scene == r.scene && p.view == r.view && p.peer == r.peer && p.renderer == r.renderer &&
                    p.settings == r.settings) {
                    r.pairedRatio = p.ratio;
                    r.pairedRounds = p.rounds;
                    r.pairedFramesPerRound = p.framesPerRound;
                }
            results.ratios.push_back(r);
        }
    }
}

// Rounds of a paired timing: each times a few frames of the peer and of the variant, the two in turn (which goes
// first alternates), so that a burst of load from elsewhere on this shared machine falls on both; the ratio is taken
// within each round, and its median over the rounds is the figure (shearwarp_bench does the same).
constexpr int kPairedRounds = 7;

double frameMilliseconds(const std::function<void()>& frame) {
    const auto start = std::chrono::steady_clock::now();
    frame();
    return millisecondsSince(start);
}

// Times the in-process peer `peerFrame` (whose row is `peer`) against each renderer's matched variant.
void addPairedTimings(const BenchScene& scene, const BenchView& view, const std::vector<RendererSweep>& sweeps,
                      const Measurement& peer, const std::function<void()>& peerFrame, const BenchConfig& config,
                      BenchResults& results) {
    for (const auto& [renderer, m] : matchedVariants(results, peer)) {
        const RendererSweep* sweep = nullptr;
        const Variant* variant = nullptr;
        for (const RendererSweep& s : sweeps)
            if (s.renderer == renderer)
                for (const Variant& v : s.variants)
                    if (v.name == m->settings) {
                        sweep = &s;
                        variant = &v;
                    }
        if (!variant) continue;
        const BenchScene modeScene = scene.forMode(sweep->mode);
        PreparedVariant p = prepare(modeScene, view, *sweep, *variant, config);
        Image image;
        auto frame = [&] {
            RenderStats stats;
            p.renderer->renderInto(*modeScene.scene, p.camera, p.knobs.settings, stats, image);
        };
        frame();  // the cold frame (upload, classification)
        const double slower = std::max(frameMilliseconds(frame), frameMilliseconds(peerFrame));
        // As many frames a round as keep the rounds within --max-seconds, 1 to 5.
        const int frames = std::clamp(
            static_cast<int>(config.maxSeconds * 1000.0 / (2.0 * kPairedRounds * std::max(slower, 1e-3))), 1, 5);
        std::vector<double> ratios;
        for (int round = 0; round < kPairedRounds; ++round) {
            std::vector<double> mine, theirs;
            for (int turn = 0; turn < 2; ++turn) {
                const bool peerTurn = (turn == 0) == (round % 2 == 0);
                for (int n = 0; n < frames; ++n)
                    (peerTurn ? theirs : mine).push_back(frameMilliseconds(peerTurn ? peerFrame : frame));
            }
            ratios.push_back(median(mine) / median(theirs));
        }
        results.paired.push_back(
            {scene.name, view.name, peerName(peer), renderer, m->settings, median(ratios), kPairedRounds, frames});
    }
}

template <class T>
std::vector<std::string> checkedNames(const std::vector<std::string>& given, const std::vector<T>& known,
                                      const char* option, std::string (*nameOf)(const T&)) {
    for (const std::string& g : given) {
        bool found = false;
        for (const T& k : known) found = found || nameOf(k) == g;
        if (!found) {
            std::string list;
            for (const T& k : known) list += (list.empty() ? "" : ", ") + nameOf(k);
            throw UsageError(std::string(option) + ": unknown name '" + g + "' (known: " + list + ")");
        }
    }
    return given;
}

}  // namespace

int framesFor(double warmMs, const BenchConfig& config) {
    return std::clamp(static_cast<int>(config.maxSeconds * 1000.0 / std::max(warmMs, 1e-3)), 2,
                      std::max(2, config.frames));
}

BenchResults runBench(const BenchConfig& config) {
    if (config.size < 16 || config.size > 4096) throw UsageError("--size must be 16..4096 pixels");
    if (config.frames < 1) throw UsageError("--frames must be at least 1");
    if (!(config.maxSeconds > 0.0)) throw UsageError("--max-seconds must be > 0");
    if (!(config.referenceStep > 0.0) || config.referenceStep > 4.0)
        throw UsageError("--reference-step must be in (0, 4] voxels");

    // What to run.
    std::vector<RendererSweep> sweeps;
    checkedNames<RendererSweep>(config.renderers, rendererSweeps(), "--renderers",
                                [](const RendererSweep& s) { return s.renderer; });
    for (const RendererSweep& s : rendererSweeps()) {
        if (!config.renderers.empty() &&
            std::find(config.renderers.begin(), config.renderers.end(), s.renderer) == config.renderers.end())
            continue;
        RendererSweep chosen{s.renderer, {}, s.fixedSkips, s.mode};
        for (const Variant& v : s.variants)
            if (!config.quick || v.quick) chosen.variants.push_back(v);
        sweeps.push_back(chosen);
    }
    std::vector<BenchView> views;
    checkedNames<BenchView>(config.views, benchViews(), "--views", [](const BenchView& v) { return v.name; });
    for (const BenchView& v : benchViews()) {
        const bool named = std::find(config.views.begin(), config.views.end(), v.name) != config.views.end();
        if (config.views.empty() ? (!config.quick || v.name == kSweepView) : named) views.push_back(v);
    }
    const std::vector<BenchScene> scenes = makeScenes(config.scenes, config.ctPath, config.syntheticSize);
    if (scenes.empty()) throw UsageError("no scene to run (the CT scenes need the CT head: --ct PATH)");
    std::filesystem::create_directories(config.output);

    int total = 0;
    for (std::size_t s = 0; s < scenes.size(); ++s)
        for (const BenchView& view : views) {
            ++total;
            for (const RendererSweep& sweep : sweeps) {
                for (const Variant& v : sweep.variants) total += (view.name == kSweepView || v.allViews);
                total += view.name == kSweepView ? 1 : 0;  // latency
            }
        }

    BenchResults results;
    results.run = currentRun(config.commandLine);
    results.loadBefore = loadAverage();
    const auto start = std::chrono::steady_clock::now();
    ProgressBar progress("volscope bench", total, {.delaySeconds = 0.0, .logTenths = true});
    std::map<std::string, std::string> unavailable;  // renderer -> why it cannot run here
    for (const BenchScene& scene : scenes) {
        for (const BenchView& view : views) {
            progress.step(scene.name + " " + view.name + " reference");
            std::map<CompositeMode, Image> references;
            references.emplace(CompositeMode::Composite, referenceImage(scene, view, config));
            for (const RendererSweep& sweep : sweeps) {
                if (unavailable.count(sweep.renderer)) continue;
                const BenchScene modeScene = scene.forMode(sweep.mode);
                if (!references.count(sweep.mode))
                    references.emplace(sweep.mode, referenceImage(modeScene, view, config, sweep.mode));
                const Image& reference = references.at(sweep.mode);
                std::map<std::string, Measured> done;
                try {
                    for (const Variant& v : sweep.variants) {
                        if (view.name != kSweepView && !v.allViews) continue;
                        progress.step(scene.name + " " + view.name + " " + sweep.renderer + " " + v.name);
                        Measured one = measure(modeScene, view, reference, sweep, v, config, &results.glDescription);
                        results.measurements.push_back(one.m);
                        done.emplace(v.name, std::move(one));
                    }
                } catch (const GlUnavailable& e) {
                    unavailable[sweep.renderer] = e.what();
                    progress.message(sweep.renderer + " skipped: " + e.what());
                    results.messages.push_back(sweep.renderer + " skipped: " + e.what());
                    continue;
                }
                if (view.name != kSweepView) continue;
                addSkipRows(modeScene, sweep, done, results);
                const Variant* usual = nullptr;
                for (const Variant& v : sweep.variants)
                    if (!usual && v.allViews) usual = &v;
                if (!usual && !sweep.variants.empty()) usual = &sweep.variants.front();
                progress.step(scene.name + " " + sweep.renderer + " latency");
                if (usual) measureLatency(modeScene, view, sweep, *usual, config, results);
            }
            // VTK's fixed-point caster at every view (each cell's ratio in the same run); its GPU mapper, on a
            // software GL here a second a frame, and VolPack with its paired rounds at the sweep view.
            const bool sweepView = view.name == kSweepView;
            if (config.peers && (scene.ctPeerScene || sweepView)) {
                progress.message("peers on " + scene.name + " " + view.name);
                const std::size_t before = results.messages.size();
                const Image& reference = references.at(CompositeMode::Composite);
                if (scene.ctPeerScene) runVtkPeers(scene, view, reference, config, results, sweepView);
                if (scene.volpackPeerScene && sweepView) {
                    const std::function<void()> peerFrame = runVolPackPeer(scene, view, reference, config, results);
                    if (peerFrame) {
                        progress.message("paired rounds: volpack against each renderer's matched variant");
                        const Measurement peer = results.measurements.back();
                        try {
                            addPairedTimings(scene, view, sweeps, peer, peerFrame, config, results);
                        } catch (const Error& e) {
                            results.messages.push_back(std::string("paired rounds stopped: ") + e.what());
                        }
                    }
                }
                for (std::size_t i = before; i < results.messages.size(); ++i) progress.message(results.messages[i]);
            }
        }
        // What is finished so far, so that an interrupted long run leaves its finished scenes (no plot yet).
        BenchResults partial = results;
        partial.seconds = millisecondsSince(start) / 1000.0;
        partial.loadAfter = loadAverage();
        addRatios(partial);
        BenchConfig noPlot = config;
        noPlot.plot = false;
        writeResults(partial, noPlot);
    }
    results.seconds = millisecondsSince(start) / 1000.0;
    results.loadAfter = loadAverage();
    addRatios(results);
    writeResults(results, config);
    return results;
}

std::vector<std::string> splitList(const std::string& text, const char* option) {
    std::vector<std::string> out;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ','))
        if (!item.empty()) out.push_back(item);
    if (!text.empty() && out.empty()) throw UsageError(std::string(option) + " needs a comma-separated list");
    return out;
}

}  // namespace volscope::bench
