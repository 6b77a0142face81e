// shearwarp_profile: renders shearwarp_bench's scene (the CT head's 8-bit levels, the bone ramp, head-on, parallel)
// without OpenImageIO, for valgrind --tool=callgrind, which cannot load OpenImageIO's libhwy (it executes rdtscp at
// load time). The levels come from `shearwarp_bench --dump-levels FILE`, which prints this program's command line:
//
//   shearwarp_profile FILE NX NY NZ SX SY SZ SLOPE INTERCEPT [--frames N] [--size PX] [--threads N]
//                     [--direction I1,I2,I3,J1,J2,J3,K1,K2,K3] [--azimuth DEG] [--elevation DEG] [--rgba8]
//                     [--volpack grey|rgb] [--compare OPTION] [--ramp LOW_HU,HIGH_HU,OPACITY] [--perspective]
//                     [--view NAME] [--records FILE] [--from AZ,EL]
//
// The scene is `volscope bench`'s ct-u8-ramp (harness.h), --view one of the bench's views (or --azimuth and
// --elevation); --records FILE appends the medians as the harness's records (section "profile"; the A/B script
// reads them).
//
// --direction: the volume's axes in world space (VolumeGeometry::direction's columns), as the dump prints them; the
// default, the identity, mirrors a volume stored with another orientation, and so renders another view of it.
// --rgba8 renders into the 8-bit target (shearwarp_bench's "8-bit" row) instead of the double Image.
// --volpack renders the same scene and view with the peer instead (when it is built): callgrind's cost of
// VolPackPeer::render is the peer's per frame.
// One warm-up frame (classification), then N frames; callgrind's per-frame figure is (total - warm-up) / N. It prints
// the median milliseconds of the N frames, whole and per stage (quick A/B timing without the bench's reference).
// --compare OPTION times what a shearwarp::Tuning switch is worth (internal/tuning.h): one renderer with the defaults
// and one with OPTION off (shadeScanlinesOnce, compositeFourPixels, scanlinesAlongShear, scanlinesAlongLongerAxis,
// greyIntermediate, warpFourPixels, warpOccupiedBox; maxFilledGap, to 0) render N pairs of frames, in alternating
// order, and it prints
// both medians and the median over pairs of off / on. --ramp replaces the bone ramp's opacity: 300,500,1 makes the
// bone an opaque surface, behind which most voxels are occluded. --perspective frames the volume with frameVolume's
// perspective camera (the per-sample path, colour pixels) instead of the parallel one.
// Frame by frame, a shared machine's slow and quiet spells fall on both alike.
// --from AZ,EL times a tilt in the viewer: one renderer first draws the view at azimuth AZ, elevation EL (parallel),
// then this view, against a fresh renderer that draws this view alone, N pairs of frames in alternating order. Where
// the two views' orders of the axes pair (RleVolume::borrow), the tilted renderer borrows the first view's encoding:
// it prints both first frames' encode figures, both medians and the median of tilted / fresh over pairs, and the MiB
// each renderer's encodings hold.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/scene.h"
#include "render/shearwarp/internal/tuning.h"
#include "render/shearwarp/shear_warp_renderer.h"
#include "bench/harness.h"
#ifdef VOLSCOPE_HAVE_VOLPACK
#include "volpack/volpack_peer.h"
#endif

using namespace volscope;

int main(int argc, char** argv) {
    if (argc < 10) {
        std::fprintf(stderr,
                     "usage: %s FILE NX NY NZ SX SY SZ SLOPE INTERCEPT [--frames N] [--size PX] [--threads N] "
                     "[--direction I1,I2,I3,J1,J2,J3,K1,K2,K3] [--azimuth DEG] [--elevation DEG] [--rgba8] "
                     "[--volpack grey|rgb] [--compare OPTION] [--ramp LOW_HU,HIGH_HU,OPACITY] [--perspective] "
                     "[--view NAME] [--records FILE] [--from AZ,EL]\n",
                     argv[0]);
        return 2;
    }
    VolumeGeometry g;
    g.dims = glm::ivec3(std::stoi(argv[2]), std::stoi(argv[3]), std::stoi(argv[4]));
    g.spacing = glm::dvec3(std::stod(argv[5]), std::stod(argv[6]), std::stod(argv[7]));
    const ValueMapping mapping{std::stod(argv[8]), std::stod(argv[9])};
    int frames = 10, size = 512, threads = 1;
    double azimuth = 0.0, elevation = 0.0;
    bool rgba8 = false, perspective = false;
    std::string volpack;  // "grey" or "rgb": render with the peer
    std::string compare;  // a shearwarp::Tuning switch to time off against on
    std::string viewName, recordsPath;
    std::optional<glm::dvec2> from;  // --from: azimuth, elevation of the view drawn before this one
    TransferFunction tf = bench::boneRamp();
    for (int i = 10; i < argc; i += 2) {
        const std::string a = argv[i];
        if (a == "--rgba8" || a == "--perspective") {
            (a == "--rgba8" ? rgba8 : perspective) = true;
            --i;
            continue;
        }
        if (i + 1 >= argc) {
            std::fprintf(stderr, "%s needs a value\n", a.c_str());
            return 2;
        }
        if (a == "--frames") frames = std::stoi(argv[i + 1]);
        else if (a == "--azimuth") azimuth = std::stod(argv[i + 1]);
        else if (a == "--elevation") elevation = std::stod(argv[i + 1]);
        else if (a == "--direction") {
            double d[9];
            if (std::sscanf(argv[i + 1], "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &d[0], &d[1], &d[2], &d[3], &d[4], &d[5],
                            &d[6], &d[7], &d[8]) != 9) {
                std::fprintf(stderr, "--direction needs 9 comma-separated numbers, not %s\n", argv[i + 1]);
                return 2;
            }
            g.direction = glm::dmat3(d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8]);
        }
        else if (a == "--size") size = std::stoi(argv[i + 1]);
        else if (a == "--volpack") {
            volpack = argv[i + 1];
            if (volpack != "grey" && volpack != "rgb") {
                std::fprintf(stderr, "--volpack takes grey or rgb, not %s\n", argv[i + 1]);
                return 2;
            }
        }
        else if (a == "--threads") threads = std::stoi(argv[i + 1]);
        else if (a == "--view") viewName = argv[i + 1];
        else if (a == "--records") recordsPath = argv[i + 1];
        else if (a == "--compare") compare = argv[i + 1];
        else if (a == "--from") {
            double az, el;
            if (std::sscanf(argv[i + 1], "%lf,%lf", &az, &el) != 2 || !std::isfinite(az) || !std::isfinite(el)) {
                std::fprintf(stderr, "--from needs AZ,EL in degrees, not %s\n", argv[i + 1]);
                return 2;
            }
            from = glm::dvec2(az, el);
        }
        else if (a == "--ramp") {  // within the bone ramp's first and last points
            const double lowest = tf.opacityPoints.front().x, highest = tf.opacityPoints.back().x;
            double low, high, opacity;
            if (std::sscanf(argv[i + 1], "%lf,%lf,%lf", &low, &high, &opacity) != 3 || !(lowest < low) ||
                !(low < high) || !(high < highest) || !(opacity > 0.0 && opacity <= 1.0)) {
                std::fprintf(stderr,
                             "--ramp needs LOW_HU,HIGH_HU,OPACITY, %g < LOW < HIGH < %g, 0 < OPACITY <= 1; not %s\n",
                             lowest, highest, argv[i + 1]);
                return 2;
            }
            tf.opacityPoints = {{lowest, 0.0}, {low, 0.0}, {high, opacity}, {highest, opacity}};
        }
        else {
            std::fprintf(stderr, "unknown option %s\n", a.c_str());
            return 2;
        }
    }
    if (!bench::applyView(viewName, azimuth, elevation)) return 2;
    if (from && (!compare.empty() || !volpack.empty())) {
        std::fprintf(stderr, "--from is a measurement of its own: not with --compare or --volpack\n");
        return 2;
    }
    // The medians as records (--records), one per stage: "frame", "composite", "warp", ...
    std::unique_ptr<bench::RecordFile> records;
    if (!recordsPath.empty())
        records = std::make_unique<bench::RecordFile>(recordsPath,
                                                      bench::currentRun(bench::commandLine("shearwarp_profile", argc, argv)));
    auto record = [&](const std::string& renderer, const std::string& variant, const std::string& stage, double ms,
                      int n) {
        if (!records) return;
        bench::Record r{.program = "shearwarp_profile", .section = "profile", .scene = "ct-u8-ramp",
                        .view = bench::viewLabel(viewName, azimuth, elevation), .renderer = renderer,
                        .variant = variant, .size = bench::squareSize(size)};
        r.frames = n;
        r.medianMs = ms;
        r.notes["stage"] = stage;
        r.figures["threads"] = threads;
        records->write(r);
    };
    std::vector<std::uint8_t> levels(std::size_t(g.voxelCount()));
    std::ifstream in(argv[1], std::ios::binary);
    if (!in.read(reinterpret_cast<char*>(levels.data()), std::streamsize(levels.size()))) {
        std::fprintf(stderr, "%s: cannot read %zu bytes\n", argv[1], levels.size());
        return 3;
    }
    auto volume = std::make_shared<const Volume>(g, VoxelStorage(levels), mapping);
    Scene scene(volume, tf, Material{});
    Camera camera = frameVolume(g, perspective ? Projection::Perspective : Projection::Orthographic);
    camera.azimuthDegrees = azimuth;
    camera.elevationDegrees = elevation;
    RenderSettings settings;
    settings.width = settings.height = size;
    settings.threads = threads;
    if (!volpack.empty()) {
#ifdef VOLSCOPE_HAVE_VOLPACK
        bench::VolPackInput in = bench::volPackInputFor(scene, levels, camera, size);
        in.rgb = volpack == "rgb";
        bench::VolPackPeer peer;
        peer.setup(in);
        std::vector<double> ms;
        for (int n = 0; n <= frames; ++n) {
            const auto start = std::chrono::steady_clock::now();
            peer.render();
            const std::chrono::duration<double, std::milli> took = std::chrono::steady_clock::now() - start;
            if (n > 0) ms.push_back(took.count());
        }
        std::printf("volpack %s, %d frames\nmedian ms: frame %.3f\n", volpack.c_str(), frames, bench::median(ms));
        record("volpack", volpack, "frame", bench::median(ms), frames);
        return 0;
#else
        std::fprintf(stderr, "--volpack: VolPack was not found when this was built "
                             "(apt-get install libvolpack1-dev)\n");
        return 2;
#endif
    }
    shearwarp::Tuning off;
    if (compare == "shadeScanlinesOnce") off.shadeScanlinesOnce = false;
    else if (compare == "compositeFourPixels") off.compositeFourPixels = false;
    else if (compare == "scanlinesAlongShear") off.scanlinesAlongShear = false;
    else if (compare == "scanlinesAlongLongerAxis") off.scanlinesAlongLongerAxis = false;
    else if (compare == "greyIntermediate") off.greyIntermediate = false;
    else if (compare == "warpFourPixels") off.warpFourPixels = false;
    else if (compare == "warpOccupiedBox") off.warpOccupiedBox = false;
    else if (compare == "maxFilledGap") off.maxFilledGap = 0;
    else if (!compare.empty()) {
        std::fprintf(stderr, "--compare: no shearwarp::Tuning switch %s\n", compare.c_str());
        return 2;
    }
    ShearWarpRenderer renderer, rendererOff;
    shearwarp::testing::setTuning(rendererOff, off);
    Image image;
    shearwarp::Rgba8Image image8;
    RenderStats stats;
    auto frameWith = [&](ShearWarpRenderer& r) {
        stats = RenderStats{};
        rgba8 ? shearwarp::renderInto(r, scene, camera, settings, stats, image8)
              : r.renderInto(scene, camera, settings, stats, image);
    };
    auto frame = [&] { frameWith(renderer); };
    if (!compare.empty()) {
        auto stage = [&](const std::string& name) {
            for (const auto& [n, ms] : stats.stageMilliseconds)
                if (n == name) return ms;
            return 0.0;
        };
        frameWith(renderer);
        const RenderStats on = stats;
        frameWith(rendererOff);
        std::printf("samples %llu / %llu, RLE copy's runs %.0f / %.0f, intermediate %.0fx%.0f / %.0fx%.0f, "
                    "final pixels warped %.0f / %.0f (on / off)\n",
                    (unsigned long long)on.samplesTaken, (unsigned long long)stats.samplesTaken,
                    on.extra.at("rle_runs"), stats.extra.at("rle_runs"), on.extra.at("intermediate_width"),
                    on.extra.at("intermediate_height"), stats.extra.at("intermediate_width"),
                    stats.extra.at("intermediate_height"), on.extra.at("warped_pixels"),
                    stats.extra.at("warped_pixels"));
        // [0]: defaults, [1]: the switch off; frame, composite, warp.
        std::vector<double> ms[2][3], ratio[3];
        for (int n = 0; n < frames; ++n) {
            for (int turn = 0; turn < 2; ++turn) {
                const int which = (n + turn) % 2;  // alternate which renders first
                frameWith(which ? rendererOff : renderer);
                ms[which][0].push_back(stats.totalMilliseconds());
                ms[which][1].push_back(stage("composite"));
                ms[which][2].push_back(stage("warp"));
            }
            for (int s = 0; s < 3; ++s) ratio[s].push_back(ms[1][s].back() / ms[0][s].back());
        }
        const char* names[3] = {"frame", "composite", "warp"};
        std::printf("%d pairs; median ms with %s on / off, and of off / on over pairs:\n", frames, compare.c_str());
        for (int s = 0; s < 3; ++s) {
            std::printf("  %-9s %8.3f %8.3f  %.3fx\n", names[s], bench::median(ms[0][s]), bench::median(ms[1][s]),
                        bench::median(ratio[s]));
            record("shearwarp", "defaults", names[s], bench::median(ms[0][s]), frames);
            record("shearwarp", compare + " off", names[s], bench::median(ms[1][s]), frames);
        }
        return 0;
    }
    if (from) {
        // [0]: tilted from the first view, [1]: fresh.
        ShearWarpRenderer& fresh = rendererOff;
        const Camera target = camera;
        camera = frameVolume(g);  // parallel, the viewer's default, whatever --perspective says of this view
        camera.azimuthDegrees = from->x;
        camera.elevationDegrees = from->y;
        frameWith(renderer);
        const double fromAxis = stats.extra.at("principal_axis");
        camera = target;
        RenderStats first[2];
        double firstMs[2];
        for (int which = 0; which < 2; ++which) {
            frameWith(which ? fresh : renderer);
            first[which] = stats;
            firstMs[which] = stats.totalMilliseconds();
        }
        std::printf("from principal axis %.0f to %.0f; this view's first frame, tilted / fresh: %.1f / %.1f ms, "
                    "encode %.1f / %.1f ms, %.0f / %.0f slices encoded, shared %.0f / %.0f\n",
                    fromAxis, first[0].extraOr("principal_axis", 0.0), firstMs[0], firstMs[1],
                    first[0].extraOr("encode_ms", 0.0), first[1].extraOr("encode_ms", 0.0),
                    first[0].extraOr("encoded_slices", 0.0), first[1].extraOr("encoded_slices", 0.0),
                    first[0].extraOr("rle_shared", 0.0), first[1].extraOr("rle_shared", 0.0));
        std::vector<double> ms[2], ratio;
        for (int n = 0; n < frames; ++n) {
            for (int turn = 0; turn < 2; ++turn) {
                const int which = (n + turn) % 2;
                frameWith(which ? fresh : renderer);
                ms[which].push_back(stats.totalMilliseconds());
            }
            ratio.push_back(ms[0].back() / ms[1].back());
        }
        std::printf("%d pairs; median frame ms tilted / fresh: %.3f / %.3f, tilted / fresh over pairs %.3fx; "
                    "encodings held: %.1f / %.1f MiB\n",
                    frames, bench::median(ms[0]), bench::median(ms[1]), bench::median(ratio),
                    first[0].extraOr("rle_mib", 0.0), first[1].extraOr("rle_mib", 0.0));
        record("shearwarp", "tilted", "frame", bench::median(ms[0]), frames);
        record("shearwarp", "fresh", "frame", bench::median(ms[1]), frames);
        return 0;
    }
    // Medians over the frames after the first (which classifies and encodes), whole frame and per stage.
    std::map<std::string, std::vector<double>> times;
    for (int n = 0; n <= frames; ++n) {
        frame();
        if (n == 0) continue;
        times["frame"].push_back(stats.totalMilliseconds());
        for (const auto& [stage, ms] : stats.stageMilliseconds) times[stage].push_back(ms);
    }
    std::printf("%d frames, last: %llu samples; principal axis %.0f, intermediate %.0fx%.0f, RLE copy %.0f runs "
                "(compare with shearwarp_bench's first lines)\nmedian ms:", frames,
                (unsigned long long)stats.samplesTaken, stats.extra["principal_axis"],
                stats.extra["intermediate_width"], stats.extra["intermediate_height"], stats.extra["rle_runs"]);
    for (const auto& [stage, v] : times) {
        std::printf(" %s %.3f", stage.c_str(), bench::median(v));
        record("shearwarp", rgba8 ? "rgba8" : "image", stage, bench::median(v), frames);
    }
    std::printf("\n");
    return 0;
}
