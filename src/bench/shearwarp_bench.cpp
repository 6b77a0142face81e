// shearwarp_bench: volscope's shear-warp against the reference ray caster and, when it is built, VolPack 1.0b3 (the
// peer, bench/volpack), on the CT head with the same classification and view, in one run.
//
//   shearwarp_bench [--ct PATH] [--frames N] [--reps N] [--size PX] [--output DIR] [--preset NAME]
//                   [--reference-step VOXELS] [--view NAME | --azimuth DEG --elevation DEG] [--opaque A]
//                   [--transparent A] [--dump-levels FILE]
//
// The scene is `volscope bench`'s ct-u8-ramp (harness.h: the same levels and bone ramp), its views are the bench's
// (--view az45; or any --azimuth/--elevation), its options are named as volscope-bench's, and every round's median
// and ratio goes to OUTPUT/records.jsonl as the harness's records (section "shearwarp-rounds"). What it measures that
// `volscope bench --scenes ct-u8-ramp --renderers shearwarp --peers` does not: VolPack's RGB mode, one and two
// threads side by side, render() against renderInto, the 8-bit target, and the calling thread's CPU time.
//
// The classification both renderers see is the 8-bit quantization VolPack needs: the CT's HU range mapped to 0..255,
// the transfer function evaluated at each of the 256 levels. volscope renders a uint8 volume with those levels
// (ValueMapping from level to HU), so its classification is VolPack's; the reference renders the same uint8 volume.
// --opaque and --transparent set both renderers' thresholds alike: the opacity at which an intermediate pixel is opaque
// (volscope's shearwarp::Tuning::opaqueAlpha, VolPack's VP_MAX_RAY_OPACITY; 0.999 by default in both) and the voxel
// opacity at or below which a voxel is transparent (opacityThreshold, VP_MIN_VOXEL_OPACITY; 0). Together they trade
// error for time, so that the two can be compared as run time against error.
// Default TF: a grey bone ramp (opacity 0 at 300 HU to 0.8 at 1500 HU, white), volscope's default shading.
// Times: the median over N frames of a fixed view after one warm-up frame (which classifies). The renderers take turns
// (VolPack grey, VolPack RGB, volscope 1 thread, 2 threads, volscope 1 thread through render(), volscope 1 and 2
// threads into an 8-bit target), N frames each, for --reps rounds, so that a load from elsewhere on the machine hits all of them alike; a ratio is taken within a round
// and the median over rounds is reported. volscope renders into one reused Image (renderInto, as an interactive
// viewer would); the render() row shows the cost of a fresh 32-byte-a-pixel Image every frame.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/scene.h"
#include "io/image_io.h"
#include "io/preset_io.h"
#include "io/volume_reader.h"
#include "render/reference/reference_renderer.h"
#include "render/shearwarp/internal/tuning.h"
#include "render/shearwarp/shear_warp_renderer.h"
#include "bench/bench.h"
#include "bench/harness.h"
#ifdef VOLSCOPE_HAVE_VOLPACK
#include "volpack/volpack_peer.h"
#endif

using namespace volscope;

namespace {

bool identical(const Image& a, const Image& b) {
    if (a.width != b.width || a.height != b.height) return false;
    for (std::size_t i = 0; i < a.pixels.size(); ++i)
        if (a.pixels[i] != b.pixels[i]) return false;
    return true;
}

// CPU time of the calling thread, ms: on a shared machine a single-threaded frame's CPU time is what the frame cost,
// where its wall time also counts the time other processes held the core.
double threadCpuMs() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

// Wall time per frame, and (into cpuMs) the calling thread's CPU time per frame.
template <class F>
std::vector<double> timeFrames(int frames, F&& frame, std::vector<double>& cpuMs) {
    std::vector<double> ms;
    for (int n = 0; n < frames; ++n) {
        const double cpuStart = threadCpuMs();
        const auto start = std::chrono::steady_clock::now();
        frame();
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
        cpuMs.push_back(threadCpuMs() - cpuStart);
    }
    return ms;
}

std::filesystem::path findCt(const std::string& given) { return given.empty() ? bench::defaultCtPath() : std::filesystem::path(given); }

}  // namespace

using bench::median;

int main(int argc, char** argv) {
    std::string ctArg, presetName, dumpLevels, viewName, outDir = "shearwarp_bench_out";
    int frames = 30, size = 512, reps = 5;
    double refStep = 0.25, azimuth = 0.0, elevation = 0.0;
    ShearWarpOptions swOptions;
    shearwarp::Tuning swTuning;  // opaqueAlpha only
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "%s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        auto number = [&]() {  // the whole of the next argument as a number
            const std::string text = next();
            char* end = nullptr;
            const double v = std::strtod(text.c_str(), &end);
            if (text.empty() || *end != '\0') {
                std::fprintf(stderr, "%s takes a number, not '%s'\n", a.c_str(), text.c_str());
                std::exit(2);
            }
            return v;
        };
        if (a == "--ct") ctArg = next();
        else if (a == "--frames") frames = std::stoi(next());
        else if (a == "--size") size = std::stoi(next());
        else if (a == "--output" || a == "-o" || a == "--out") outDir = next();
        else if (a == "--preset") presetName = next();
        else if (a == "--reference-step" || a == "--ref-step") refStep = std::stod(next());
        else if (a == "--view") viewName = next();
        else if (a == "--reps") reps = std::max(1, std::stoi(next()));
        else if (a == "--azimuth") azimuth = std::stod(next());
        else if (a == "--elevation") elevation = std::stod(next());
        else if (a == "--opaque") swTuning.opaqueAlpha = number();
        else if (a == "--transparent") swOptions.opacityThreshold = number();
        else if (a == "--dump-levels") dumpLevels = next();
        else {
            std::fprintf(stderr, "usage: %s [--ct PATH] [--frames N] [--reps N] [--size PX] [--output DIR] "
                                 "[--preset NAME] [--reference-step VOXELS] [--view NAME | --azimuth DEG --elevation "
                                 "DEG] [--opaque A] [--transparent A] [--dump-levels FILE]\n",
                         argv[0]);
            return 2;
        }
    }
    if (!(swTuning.opaqueAlpha > 0.0 && swTuning.opaqueAlpha <= 1.0) ||
        !(swOptions.opacityThreshold >= 0.0 && swOptions.opacityThreshold < 1.0)) {
        std::fprintf(stderr, "--opaque takes an opacity in (0, 1] and --transparent one in [0, 1)\n");
        return 2;
    }
    if (!bench::applyView(viewName, azimuth, elevation)) return 2;
    const std::filesystem::path ctPath = findCt(ctArg);
    if (ctPath.empty()) {
        std::fprintf(stderr, "no CT head: run scripts/fetch-data.sh or pass --ct\n");
        return 3;
    }
    std::filesystem::create_directories(outDir);
    const Volume ct = readVolume(ctPath);
    const VolumeGeometry& g = ct.geometry();
    std::printf("CT %s: %dx%dx%d, spacing %.3f %.3f %.3f mm, %.0f..%.0f HU\n", ctPath.c_str(), g.dims.x, g.dims.y,
                g.dims.z, g.spacing.x, g.spacing.y, g.spacing.z, ct.range().min, ct.range().max);

    // The 8-bit levels of the bench's ct-u8-ramp scene (harness.h).
    const bench::Levels quantised = bench::quantiseToLevels(ct);
    const std::vector<std::uint8_t>& levels = quantised.levels;
    const double levelHu = quantised.mapping.slope, lo = quantised.mapping.intercept;
    auto volume = std::make_shared<const Volume>(g, VoxelStorage(levels), quantised.mapping);
    if (!dumpLevels.empty()) {  // for shearwarp_profile (callgrind)
        std::FILE* out = std::fopen(dumpLevels.c_str(), "wb");
        if (!out || std::fwrite(levels.data(), 1, levels.size(), out) != levels.size() || std::fclose(out) != 0) {
            std::fprintf(stderr, "%s: cannot write the levels\n", dumpLevels.c_str());
            return 4;
        }
        const glm::dmat3& d = g.direction;  // the orientation turns the head: without it the view is another one
        std::printf("levels written; profile with:\n  valgrind --tool=callgrind shearwarp_profile %s %d %d %d %.17g %.17g "
                    "%.17g %.17g %.17g --direction %.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g --frames 10\n",
                    dumpLevels.c_str(), g.dims.x, g.dims.y, g.dims.z, g.spacing.x, g.spacing.y, g.spacing.z, levelHu, lo,
                    d[0].x, d[0].y, d[0].z, d[1].x, d[1].y, d[1].z, d[2].x, d[2].y, d[2].z);
        return 0;
    }

    TransferFunction tf = bench::boneRamp();
    Material material;
    if (!presetName.empty()) {
        const Preset p = findPreset(presetName);
        tf = p.transferFunction;
        material = p.material;
    }
    Scene scene(volume, tf, material);
    Camera camera = frameVolume(g);
    camera.azimuthDegrees = azimuth;
    camera.elevationDegrees = elevation;
    RenderSettings settings;
    settings.width = settings.height = size;

    // The reference, cached by its parameters.
    char refName[128];
    if (azimuth == 0.0 && elevation == 0.0)
        std::snprintf(refName, sizeof refName, "reference_%s_%d_step%g.exr", tf.name.c_str(), size, refStep);
    else
        std::snprintf(refName, sizeof refName, "reference_%s_%d_step%g_az%g_el%g.exr", tf.name.c_str(), size,
                      refStep, azimuth, elevation);
    const std::filesystem::path refPath = std::filesystem::path(outDir) / refName;
    Image ref;
    if (std::filesystem::exists(refPath)) {
        ref = readImage(refPath);
    } else {
        RenderSettings rs = settings;
        rs.stepVoxels = refStep;
        ReferenceRenderer reference;
        RenderStats stats;
        const auto start = std::chrono::steady_clock::now();
        ref = reference.render(scene, camera, rs, stats);
        std::printf("reference (step %g voxels): %.1f s\n", refStep,
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
        writeImage(ref, refPath);
    }
    writeImage(ref, std::filesystem::path(outDir) / "reference.png");

    // volscope's shear-warp, one and two threads, into an Image and into an 8-bit target (as VolPack's frame writes
    // 8-bit pixels; the Image rows write 32 bytes a pixel): warm-up (classification) and accuracy; timed below.
    ShearWarpRenderer sw1(swOptions), sw2(swOptions), swFresh(swOptions), sw8(swOptions), sw8Two(swOptions);
    for (ShearWarpRenderer* r : {&sw1, &sw2, &swFresh, &sw8, &sw8Two}) shearwarp::testing::setTuning(*r, swTuning);
    Image swImage1, swImage2, swImageFresh;
    ImageDifference swError, volpackError[2];  // against the reference, for the records
    shearwarp::Rgba8Image swImage8, swImage8Two;
    {
        RenderStats first1, first2, fresh, stats, warmUp;
        settings.threads = 1;
        sw1.renderInto(scene, camera, settings, first1, swImage1);
        swFresh.render(scene, camera, settings, fresh);
        shearwarp::renderInto(sw8, scene, camera, settings, warmUp, swImage8);
        sw1.renderInto(scene, camera, settings, stats, swImage1);
        settings.threads = 2;
        sw2.renderInto(scene, camera, settings, first2, swImage2);
        shearwarp::renderInto(sw8Two, scene, camera, settings, warmUp, swImage8Two);
        const ImageDifference d = compareImages(swImage1, ref);
        swError = d;
        std::printf("shearwarp: first frame (classify) %.1f ms with 1 thread, %.1f ms with 2; samples %llu, skipped "
                    "transparent %.0f, occluded %.0f; intermediate %.0fx%.0f, principal axis %.0f, shear %.3f %.3f\n",
                    first1.totalMilliseconds(), first2.totalMilliseconds(), (unsigned long long)stats.samplesTaken,
                    stats.extra["skipped_transparent"], stats.extra["skipped_occluded"],
                    stats.extra["intermediate_width"], stats.extra["intermediate_height"],
                    stats.extra["principal_axis"], stats.extra["shear_i"], stats.extra["shear_j"]);
        std::printf("shearwarp vs reference: RMSE %.5f, PSNR %.2f dB, SSIM %.4f, max %.3f\n", d.rmse, d.psnr, d.ssim,
                    d.maxAbs);
        writeImage(swImage1, std::filesystem::path(outDir) / "shearwarp.png");
    }

    // TF-change latency: move the ramp's top by 10 HU, render once (two threads). Camera-move latency: a turn of 5
    // degrees (same principal axis: no classification, no encoding) and one of 90 (another principal axis: its
    // run-length encoding once, no classification), each render timed whole.
    {
        ShearWarpRenderer renderer(swOptions);
        shearwarp::testing::setTuning(renderer, swTuning);
        settings.threads = 2;
        RenderStats stats;
        renderer.render(scene, camera, settings, stats);
        std::vector<double> latency, frame;
        Scene changedScene = scene;
        for (int n = 0; n < 5; ++n) {
            TransferFunction changed = tf;
            changed.opacityPoints[2].x += 10.0 * (n + 1);
            changedScene.setTransferFunction(changed);
            RenderStats s;
            const auto start = std::chrono::steady_clock::now();
            renderer.render(changedScene, camera, settings, s);
            frame.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
            latency.push_back(s.extraOr("tf_change_ms", 0.0));
            std::printf("TF change %d: classify+encode %.1f ms (classify %.1f, encode %.1f; %.0f bricks reclassified, "
                        "%.0f kept, %.0f transparent), whole render %.1f ms\n",
                        n, latency.back(), s.extra["classify_ms"], s.extra["encode_ms"], s.extra["reclassified_bricks"],
                        s.extra["kept_bricks"], s.extra["transparent_bricks"], frame.back());
        }
        std::printf("TF change: median classify+encode %.1f ms, median whole render %.1f ms\n", median(latency),
                    median(frame));
        std::vector<double> moves;
        for (int n = 0; n < 5; ++n) {
            Camera moved = camera;
            moved.azimuthDegrees += 5.0 * (n + 1);
            RenderStats s;
            const auto start = std::chrono::steady_clock::now();
            renderer.render(changedScene, moved, settings, s);  // the last TF: nothing to classify
            moves.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
            bool staged = false;  // the "classify" stage: classification or encoding ran
            for (const auto& [stage, ms] : s.stageMilliseconds) staged = staged || stage == "classify";
            // A move may cross into another principal axis (from an oblique start view): encoding that axis's copy,
            // once, is right there; classifying is wrong anywhere.
            const bool classified = staged && s.extra.count("classify_ms") && s.extra.at("classify_ms") > 0.0;
            const char* verdict = classified ? "CLASSIFIED (wrong)"
                                  : staged   ? "encoded another principal axis's copy (first time there)"
                                             : "no classification or encoding";
            std::printf("camera move %d (azimuth +%d): whole render %.1f ms, %s\n", n, 5 * (n + 1), moves.back(),
                        verdict);
        }
        std::printf("camera move: median whole render %.1f ms\n", median(moves));
        for (int n = 0; n < 2; ++n) {
            Camera side = camera;
            side.azimuthDegrees += 90.0;
            RenderStats s;
            const auto start = std::chrono::steady_clock::now();
            renderer.render(changedScene, side, settings, s);
            const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
            std::printf("camera move to another principal axis (%s): whole render %.1f ms, encode %.1f ms, classify "
                        "%.1f ms\n", n == 0 ? "first time" : "again", ms, s.extraOr("encode_ms", 0.0),
                        s.extraOr("classify_ms", 0.0));
        }
    }

    // The timed rounds.
    struct Entry {
        const char* name;
        std::function<void()> frame;
        std::vector<double> medians;
        std::vector<double> stageComposite, stageWarp;
        std::vector<double> cpuMedians;  // the calling thread's CPU time (meaningful for the 1-thread entries)
    };
    std::vector<Entry> entries;
#ifdef VOLSCOPE_HAVE_VOLPACK
    bench::VolPackPeer peers[2];
    {
        bench::VolPackInput in = bench::volPackInputFor(scene, levels, camera, size);
        in.maxRayOpacity = swTuning.opaqueAlpha;
        in.minVoxelOpacity = swOptions.opacityThreshold;
        for (bool rgb : {false, true}) {
            in.rgb = rgb;
            bench::VolPackPeer& peer = peers[rgb];
            const auto start = std::chrono::steady_clock::now();
            peer.setup(in);
            const double setupMs =
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
            peer.render();
            const Image image = peer.image();
            const ImageDifference d = compareImages(image, ref);
            volpackError[rgb] = d;
            std::printf("volpack %s: normals+classify %.0f ms; vs reference RMSE %.5f, PSNR %.2f dB, SSIM %.4f\n",
                        rgb ? "RGB " : "grey", setupMs, d.rmse, d.psnr, d.ssim);
            if (!rgb) writeImage(image, std::filesystem::path(outDir) / "volpack.png");
        }
        entries.push_back({"volpack grey", [&] { peers[0].render(); }, {}, {}, {}, {}});
        entries.push_back({"volpack RGB", [&] { peers[1].render(); }, {}, {}, {}, {}});
    }
#else
    std::printf("VolPack not built (install libvolpack1-dev and re-run cmake)\n");
#endif
    RenderStats lastStats;
    auto swFrame = [&](ShearWarpRenderer& r, Image& image, int threads) {
        settings.threads = threads;
        lastStats = RenderStats{};
        r.renderInto(scene, camera, settings, lastStats, image);
    };
    entries.push_back({"shearwarp 1 thread", [&] { swFrame(sw1, swImage1, 1); }, {}, {}, {}, {}});
    entries.push_back({"shearwarp 2 threads", [&] { swFrame(sw2, swImage2, 2); }, {}, {}, {}, {}});
    entries.push_back({"shearwarp 1 thread, render()", [&] {
                           settings.threads = 1;
                           lastStats = RenderStats{};
                           swImageFresh = swFresh.render(scene, camera, settings, lastStats);
                       }, {}, {}, {}, {}});
    entries.push_back({"shearwarp 1 thread, 8-bit", [&] {
                           settings.threads = 1;
                           lastStats = RenderStats{};
                           shearwarp::renderInto(sw8, scene, camera, settings, lastStats, swImage8);
                       }, {}, {}, {}, {}});
    entries.push_back({"shearwarp 2 threads, 8-bit", [&] {
                           settings.threads = 2;
                           lastStats = RenderStats{};
                           shearwarp::renderInto(sw8Two, scene, camera, settings, lastStats, swImage8Two);
                       }, {}, {}, {}, {}});
    for (int rep = 0; rep < reps; ++rep)
        for (Entry& e : entries) {
            std::vector<double> composite, warp, cpu;
            const std::vector<double> ms = timeFrames(frames, [&] {
                e.frame();
                for (const auto& [stage, t] : lastStats.stageMilliseconds) {
                    if (stage == "composite") composite.push_back(t);
                    if (stage == "warp") warp.push_back(t);
                }
            }, cpu);
            e.medians.push_back(median(ms));
            e.cpuMedians.push_back(median(cpu));
            if (!composite.empty()) {
                e.stageComposite.push_back(median(composite));
                e.stageWarp.push_back(median(warp));
            }
            lastStats = RenderStats{};
        }
    std::printf("\n%d rounds of %d frames each, %dx%d:\n", reps, frames, size, size);
    std::filesystem::remove(std::filesystem::path(outDir) / "records.jsonl");
    bench::RecordFile records(std::filesystem::path(outDir) / "records.jsonl",
                              bench::currentRun(bench::commandLine("shearwarp_bench", argc, argv)));
    auto record = [&](const std::string& renderer, const std::string& variant, double ms) {
        bench::Record r{.program = "shearwarp_bench", .section = "shearwarp-rounds", .scene = "ct-u8-ramp",
                        .view = bench::viewLabel(viewName, azimuth, elevation), .renderer = renderer,
                        .variant = variant, .size = bench::squareSize(size)};
        r.frames = frames * reps;
        r.medianMs = ms;
        r.figures = {{"rounds", reps}, {"opaque_alpha", swTuning.opaqueAlpha},
                     {"transparent_alpha", swOptions.opacityThreshold}};
        return r;
    };
    for (const Entry& e : entries) {
        const bool volpack = std::string(e.name).rfind("volpack", 0) == 0;
        bench::Record r = record(volpack ? "volpack" : "shearwarp", e.name, median(e.medians));
        const ImageDifference& d = volpack ? volpackError[std::string(e.name) == "volpack RGB"] : swError;
        // The error measured: VolPack's images and the Image target's (one and two threads render the same pixels).
        r.hasError = volpack || std::string(e.name) == "shearwarp 1 thread" || std::string(e.name) == "shearwarp 2 threads";
        r.rmse = d.rmse;
        r.psnr = d.psnr;
        r.ssim = d.ssim;
        r.maxAbs = d.maxAbs;
        r.figures["thread_cpu_ms"] = median(e.cpuMedians);
        if (!e.stageComposite.empty()) {
            r.figures["stage_composite_ms"] = median(e.stageComposite);
            r.figures["stage_warp_ms"] = median(e.stageWarp);
        }
        records.write(r);
        std::printf("  %-30s median %6.2f ms (round medians", e.name, median(e.medians));
        for (double m : e.medians) std::printf(" %.2f", m);
        std::printf(")");
        if (!e.stageComposite.empty())
            std::printf("; composite %.2f, warp %.2f", median(e.stageComposite), median(e.stageWarp));
        std::printf("; thread CPU %.2f ms\n", median(e.cpuMedians));
    }
    if (entries.size() >= 7 && std::string(entries[0].name) == "volpack grey") {
        for (int n : {2, 3, 5, 6}) {
            for (int peer : {0, 1}) {
                std::vector<double> ratios;
                for (int rep = 0; rep < reps; ++rep) ratios.push_back(entries[peer].medians[rep] / entries[n].medians[rep]);
                std::printf("  ratio %s / %s (within rounds): median %.2fx", entries[peer].name, entries[n].name,
                            median(ratios));
                bench::Record r = record("shearwarp", entries[n].name, median(entries[n].medians));
                r.section = "ratio";
                r.figures["paired_ratio"] = 1.0 / median(ratios);  // volscope / peer, as volscope-bench's ratios
                r.figures["peer_ms"] = median(entries[peer].medians);
                r.notes["peer"] = entries[peer].name;
                records.write(r);
                if (n != 3 && n != 6) {  // one thread each: the ratio of the calling thread's CPU time too
                    std::vector<double> cpuRatios;
                    for (int rep = 0; rep < reps; ++rep)
                        cpuRatios.push_back(entries[peer].cpuMedians[rep] / entries[n].cpuMedians[rep]);
                    std::printf(", of thread CPU time %.2fx", median(cpuRatios));
                }
                std::printf("\n");
            }
        }
    }
    if (!identical(swImage1, swImage2) || swImage8.pixels != swImage8Two.pixels)
        std::printf("WARNING: the 1- and 2-thread images differ\n");
    std::printf("wrote %s\n", records.path().c_str());
    return 0;
}
