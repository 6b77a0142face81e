// `volscope bench`: run time against error for every renderer over a fixed set of scenes and views, with a sweep of
// each renderer's quality knobs, the skips measured one by one, the latency of a transfer-function edit and of a
// camera move, and the peers (VTK 9.1, VolPack) measured in the same run against the same reference.
//
// The pieces: scenes (bench_scenes.cpp: the CT head with ct-bone / ct-skin, Marschner-Lobb, Shepp-Logan, and an
// 8-bit quantised CT with a grey bone ramp that VolPack can render too), views, the renderer sweeps (bench_sweeps.cpp:
// one table entry per renderer), the engine (bench.cpp: warm-up, Google Benchmark timing, error against cached
// reference images), the peers (bench_peers.cpp) and the outputs (bench_report.cpp: CSV, JSON, Markdown summary, the
// plot through scripts/bench_plot.py).
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/render_settings.h"
#include "core/scene.h"
#include "bench/harness.h"
#include "render/renderers.h"

namespace volscope::bench {

// ---- Renderer sweeps: adding a renderer is one entry in rendererSweeps() (bench_sweeps.cpp). ----

// What a variant may change: the settings every renderer shares and the options makeRenderer() takes.
struct Knobs {
    RenderSettings settings;
    RendererOptions options;
};

// The part a variant plays in the skip table: SkipsOn is the configuration every skip is measured against (all of
// the renderer's skips on); SkipOff is that configuration with one skip (Variant::skip) turned off.
enum class SkipRole { None, SkipsOn, SkipOff };

struct Variant {
    std::string name;                          // the CSV's `settings` column, e.g. "step=0.5 ess=on et=0.99"
    std::function<void(Knobs&)> apply;         // sets the knobs from the defaults (image size is set before)
    bool quick = false;                        // part of `--quick`
    bool allViews = false;                     // run on every view (the others run on the sweep view only)
    SkipRole skipRole = SkipRole::None;
    std::string skip{};                        // SkipOff: the skip this variant turns off
};

struct RendererSweep {
    std::string renderer;  // a makeRenderer() name
    std::vector<Variant> variants;
    // Skips this renderer has that no knob turns off (said in the skip table, e.g. shear-warp's run-length
    // encoding of transparent voxels, which is its data structure).
    std::vector<std::string> fixedSkips{};
    // The compositing mode every variant renders and the reference is computed in (Fourier rendering is X-ray-like
    // line integrals only: the reference's Average mode).
    CompositeMode mode = CompositeMode::Composite;
};

const std::vector<RendererSweep>& rendererSweeps();

// Quality levels (render/quality_levels.h, bench_levels.cpp): the variants "quality=draft|normal|high" of every
// renderer the table has; and the check of a run against the table's promises, on each (scene, view) where a
// renderer's normal level ran. Returns what broke (empty: every promise kept) and writes a Markdown table of each
// level's error and time into `table`.
void addQualityVariants(std::vector<RendererSweep>& sweeps);
struct BenchResults;
std::vector<std::string> checkQualityLevels(const BenchResults& results, std::string& table);

// ---- Scenes and views ----

struct BenchScene {
    std::string name;         // "ct-bone", "marschner-lobb", ...
    std::string description;  // for the report
    std::shared_ptr<const Scene> scene;
    std::string cacheKey;     // identifies the volume and TF for the reference cache
    // The same volume for the line-integral (average) mode: an X-ray-like opaque grey ramp over the values a ray's
    // mean takes (air to soft tissue for CT), since the scene's own TF (bone, skin) classifies most means as
    // transparent and every image would be the background. Used by sweeps whose mode is Average, and by their
    // reference (forMode).
    std::shared_ptr<const Scene> averageScene{};
    std::string averageCacheKey{};
    BenchScene forMode(CompositeMode mode) const;
    bool ctPeerScene = false;      // the VTK peers render it (an int16 CT)
    bool volpackPeerScene = false; // VolPack renders it (uint8 volume, grey opacity-only TF)
    std::vector<std::uint8_t> volpackLevels{};  // volpackPeerScene: the 8-bit levels, x fastest
};

// Names of every scene the bench knows, in order (the views: benchViews(), harness.h).
std::vector<std::string> sceneNames();
// The view every knob sweep runs on (the others run each renderer's allViews variants).
inline constexpr const char* kSweepView = "az45";
// The summary's second table against the peers: each renderer's fastest variant within this RMSE of the reference,
// whatever the peer's own error (issue 29's line for shear-warp against VTK's fixed-point caster).
inline constexpr double kAccurateRmse = 0.01;

// Builds the named scenes; CT scenes are skipped with a message on stderr when no CT head is found. Throws
// UsageError for an unknown name.
std::vector<BenchScene> makeScenes(const std::vector<std::string>& names, const std::filesystem::path& ctPath,
                                   int syntheticSize);
Camera viewCamera(const BenchScene& scene, const BenchView& view);

// ---- The run ----

struct BenchConfig {
    std::vector<std::string> scenes;     // empty: all
    std::vector<std::string> renderers;  // empty: all in rendererSweeps()
    std::vector<std::string> views;      // empty: all (quick: the sweep view)
    int size = 512;
    bool quick = false;
    int frames = 7;             // timed frames per measurement (fewer when a frame is slow, see maxSeconds)
    double maxSeconds = 20.0;   // a measurement's timed frames stop at about this long (at least 2 frames)
    double referenceStep = 0.125;
    std::filesystem::path output = "bench_out";
    std::filesystem::path cache;  // reference images; empty: OUTPUT/reference_cache
    std::filesystem::path ctPath; // empty: data/Cranium.inv3 or Debian's invesalius-examples copy
    int syntheticSize = 0;        // 0: 64 for Marschner-Lobb, 128 for Shepp-Logan
    bool peers = false;
    bool plot = true;
    gl::GlBackend gl = gl::GlBackend::Auto;
    std::string commandLine;  // recorded in the JSON
};

struct Measurement {
    std::string scene, view, renderer, settings;
    CompositeMode mode = CompositeMode::Composite;  // the reference it is measured against, and so its TF
    bool peer = false;      // a peer (VTK, VolPack), not a volscope renderer
    int frames = 0;
    double medianMs = 0, minMs = 0;
    double firstFrameMs = 0, uploadMs = 0, classifyMs = 0;  // the warm-up (first) frame
    std::vector<std::pair<std::string, double>> medianStageMs;  // each stage's median over the timed frames
    double rmse = 0, psnr = 0, ssim = 0, maxAbs = 0;
    double samplesTaken = 0, samplesSkipped = 0;
    std::string note;
};

struct SkipRow {
    std::string scene, renderer, skip;
    double onMs = 0, offMs = 0, speedUp = 0;
    double rmseOn = 0, rmseOff = 0;  // against the reference
    double rmseAdded = 0, maxAdded = 0;  // the image with the skip against the image without it
    std::string note{};
};

struct LatencyRow {
    std::string scene, renderer, event;  // "camera move" or "tf edit"
    double ms = 0;          // what the user waits: for a TF edit, the table rasterisation and the frame
    std::string stages;     // each stage that ran, with its time
    std::string recomputed; // what this renderer redid, from its stats
    std::string verdict{};  // "ok", "VIOLATION: ...", or "not reported"
};

struct PeerRatio {
    std::string scene, view, peer, renderer, settings;
    double peerMs = 0, peerRmse = 0, volscopeMs = 0, volscopeRmse = 0, ratio = 0;  // ratio = volscope / peer
    // A peer that renders in this process (VolPack) is timed again against the variant in alternating rounds: the
    // median over rounds of volscope's median / the peer's within the round. 0 (and 0 rounds) where not paired.
    double pairedRatio = 0;
    int pairedRounds = 0, pairedFramesPerRound = 0;
};

// A peer and one renderer variant timed in alternating rounds (PeerRatio::pairedRatio).
struct PairedTiming {
    std::string scene, view, peer, renderer, settings;
    double ratio = 0;
    int rounds = 0, framesPerRound = 0;
};

struct BenchResults {
    std::vector<Measurement> measurements;
    std::vector<SkipRow> skips;
    std::vector<LatencyRow> latency;
    std::vector<PeerRatio> ratios;
    std::vector<PairedTiming> paired;
    std::vector<std::string> messages;  // what was skipped and why
    std::string glDescription;
    double seconds = 0;
    double loadBefore = -1, loadAfter = -1;  // 1-minute load average
    RunInfo run;  // commit, machine, date and command, in every record
};

// Runs everything BenchConfig asks for and writes the outputs. Throws UsageError for bad options.
BenchResults runBench(const BenchConfig& config);

// ---- Pieces the engine and the peers share ----

// How many timed frames a measurement gets after a warm-up frame of warmMs: as many as fit in maxSeconds, at
// least 2 (a median needs more than one), at most config.frames.
int framesFor(double warmMs, const BenchConfig& config);

// The reference image of (scene, view), read from the cache or rendered and cached.
Image referenceImage(const BenchScene& scene, const BenchView& view, const BenchConfig& config,
                     CompositeMode mode = CompositeMode::Composite);
std::filesystem::path defaultCtPath();

// bench/vtk_peer.py's scene.txt for `scene` on a volume of `geometry` (the TF, material and unit distance from the
// scene, the geometry given: the scaling benchmark's stand-in scenes) seen by `camera` at size x size pixels.
void writeVtkScene(const Scene& scene, const VolumeGeometry& geometry, const Camera& camera, int size,
                   const std::filesystem::path& file);

// For a peer's row: each renderer's fastest variant on the same scene, view and compositing mode whose RMSE is at most
// maxRmse (the peer's own: the ratios at matched error; kAccurateRmse: the summary's second table).
std::map<std::string, const Measurement*> fastestVariantsWithin(const BenchResults& results, const Measurement& peer,
                                                                double maxRmse);

// Peers: each appends its measurements (and messages when it cannot run). VolPack renders in this process: its
// runner returns one more frame of the peer (empty when it did not run), for the paired rounds. VTK: the fixed-point
// caster, and the GPU mapper when `withGpuMapper`.
void runVtkPeers(const BenchScene& scene, const BenchView& view, const Image& reference, const BenchConfig& config,
                 BenchResults& results, bool withGpuMapper);
std::function<void()> runVolPackPeer(const BenchScene& scene, const BenchView& view, const Image& reference,
                                     const BenchConfig& config, BenchResults& results);

// Outputs (bench_report.cpp).
void writeResults(const BenchResults& results, const BenchConfig& config);
// The run as records (harness.h), one JSON line each: what OUTPUT/records.jsonl holds.
std::string recordsJsonl(const BenchResults& results, const BenchConfig& config);
std::string summaryMarkdown(const BenchResults& results, const BenchConfig& config);

// The items of a comma-separated option value (empty items dropped); a value with none is a UsageError naming it.
std::vector<std::string> splitList(const std::string& text, const char* option);

}  // namespace volscope::bench
