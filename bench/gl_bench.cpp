// The ray-marcher's benchmark (a benchmark, not a test): frame time at 512x512 with and without each skip, and the
// error of each image against the double-precision reference, on the CT head.
//
//   volscope_gl_bench [--gl auto|egl|osmesa] [--tf PRESET (ct-bone, ct-skin, ...: tf_presets/)] [--size N] [--step VOXELS] [--frames N]
//                     [--volume PATH] [--no-reference] [--export DIR] [--slicing-size N] [--no-slicing]
//                     [--slice-proxy-only]
//
// After the ray-marcher's table, the slicing renderer (slicing_renderer.h) and the ray-marcher side by side on the
// same scene at --slicing-size (default 256: llvmpipe slices slowly) for slice spacings of 2, 1, 0.5 and 0.25
// voxel: frame time (the "slice" or "raymarch" stage, and the CPU's proxy-polygon stage) and the error against
// the reference at 0.25 voxel (the finest spacing: the closest to the exact integral), with and without
// pre-integration and each skip, and one row with the 8-bit target.
//
// --slice-proxy-only runs only the proxy comparison (benchSliceProxy): the slicer with CPU and with vertex-shader
// proxy polygons (SlicingOptions::proxy) at --slicing-size, spacings 1, 0.5 and 0.25 voxel, the empty-brick skip on
// (CPU: polygons per non-empty brick; vertex: the non-empty bricks' bounding box) and off, opaque skip on. The two
// proxies alternate frame by frame, so that the machine's load falls on both alike; the ratio of their medians is
// printed, with the image difference between them.
//
// --export DIR also writes what bench/vtk_peer.py needs to render the same scene with VTK's
// vtkGPUVolumeRayCastMapper and measure it against the same reference (bench/run_peer.sh runs both, one after the
// other): DIR/volume.raw (int16, x fastest), DIR/reference.raw (float32 RGB, row 0 at the top) and DIR/scene.txt
// (geometry, camera, TF, material, step, one "key values..." per line).
//
// Defaults follow the VTK peer of issue 4: 512x512, 0.5-voxel sample distance, shading on, ct-bone. Each
// configuration renders once to warm up (shader compilation, uploads), then --frames times; the minimum and median of
// the "raymarch" stage (draw to glFinish) and the minimum of the whole frame (upload + draw + readback) are printed
// (the minimum is the figure least disturbed by other load on a shared machine).
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <variant>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/error.h"
#include "core/image.h"
#include "core/scene.h"
#include "io/preset_io.h"
#include "io/volume_reader.h"
#include "render/gl/raymarch_renderer.h"
#include "render/gl/slicing_renderer.h"
#include "render/reference/reference_renderer.h"

using namespace volscope;

namespace {

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

double stage(const RenderStats& s, const std::string& name) {
    for (const auto& [n, ms] : s.stageMilliseconds)
        if (n == name) return ms;
    return 0.0;
}

// The slicing renderer next to the ray-marcher, per spacing; see the comment at the top.
void benchSlicing(gl::GlBackend backend, const Scene& scene, const Camera& camera, int size, int frames,
                  bool withReference) {
    RenderSettings settings;
    settings.width = settings.height = size;
    const double spacings[] = {2.0, 1.0, 0.5, 0.25};
    Image truth;
    if (withReference) {
        ReferenceRenderer ref;
        RenderStats stats;
        settings.stepVoxels = 0.25;
        truth = ref.render(scene, camera, settings, stats);
        std::printf("\nslicing  %dx%d; errors against the reference at 0.25 voxel (%.0f ms)\n", size, size,
                    stats.totalMilliseconds());
    }
    auto slicer = makeSlicingRenderer(backend);
    auto raymarcher = makeRaymarchRenderer(backend);
    struct Config {
        const char* name;
        bool slicing, preintegration, skipEmpty, opaqueSkip, floatTarget;
    };
    const Config configs[] = {
        {"slice, both skips", true, false, true, true, true},
        {"slice, no skips", true, false, false, false, true},
        {"slice, empty bricks only", true, false, true, false, true},
        {"slice, pre-integrated, both skips", true, true, true, true, true},
        {"slice, pre-integrated, no skips", true, true, false, false, true},
        {"raymarch, both skips", false, false, true, true, true},
        {"raymarch, pre-integrated, both skips", false, true, true, true, true},
    };
    std::printf("%-7s %-38s %9s %9s %9s %9s %11s %9s %9s\n", "spacing", "configuration", "draw min", "median",
                "proxy", "frame min", "fragments", "RMSE", "max err");
    auto run = [&](double spacing, const Config& c) {
        settings.stepVoxels = spacing;
        settings.earlyTermination = c.opaqueSkip;
        Renderer* renderer = c.slicing ? static_cast<Renderer*>(slicer.get()) : raymarcher.get();
        slicer->options().preintegration = raymarcher->options().preintegration = c.preintegration;
        slicer->options().emptySpaceSkipping = raymarcher->options().emptySpaceSkipping = c.skipEmpty;
        slicer->options().floatTarget = c.floatTarget;
        RenderStats warm;
        renderer->render(scene, camera, settings, warm);
        std::vector<double> draw, total, proxy;
        RenderStats last;
        Image image;
        for (int f = 0; f < frames; ++f) {
            last = {};
            image = renderer->render(scene, camera, settings, last);
            draw.push_back(stage(last, c.slicing ? "slice" : "raymarch"));
            proxy.push_back(stage(last, "proxy"));
            total.push_back(last.totalMilliseconds());
        }
        char error[64] = "        -         -";
        if (withReference) {
            const ImageDifference d = compareImages(image, truth);
            std::snprintf(error, sizeof error, "%9.3g %9.3g", d.rmse, d.maxAbs);
        }
        std::printf("%-7.3g %-38s %9.1f %9.1f %9.1f %9.1f %11llu %s\n", spacing, c.name,
                    *std::min_element(draw.begin(), draw.end()), median(draw), median(proxy),
                    *std::min_element(total.begin(), total.end()), (unsigned long long)last.samplesTaken, error);
    };
    for (double spacing : spacings)
        for (const Config& c : configs) run(spacing, c);
    run(0.25, {"slice, both skips, 8-bit target", true, false, true, true, false});
    settings.earlyTermination = false;
}

// CPU against vertex-shader proxy polygons; see the comment at the top.
void benchSliceProxy(gl::GlBackend backend, const Scene& scene, const Camera& camera, int size, int frames) {
    RenderSettings settings;
    settings.width = settings.height = size;
    settings.earlyTermination = true;
    auto slicer = makeSlicingRenderer(backend);
    std::printf("\nslice proxy  %dx%d, %d frames each, alternating; opaque skip on; %s\n", size, size, frames,
                slicer->describe().c_str());
    std::printf("%-7s %-12s %10s %10s %10s %10s %10s %10s %9s %10s %10s %11s\n", "spacing", "brick skip",
                "cpu frame", "cpu proxy", "cpu draw", "vtx frame", "vtx proxy", "vtx draw", "vtx/cpu", "cpu frags",
                "vtx frags", "max |diff|");
    for (double spacing : {1.0, 0.5, 0.25})
        for (bool skip : {true, false}) {
            settings.stepVoxels = spacing;
            slicer->options().emptySpaceSkipping = skip;
            std::vector<double> frame[2], proxy[2], draw[2];
            Image image[2];
            std::uint64_t fragments[2] = {0, 0};
            for (int f = -1; f < frames; ++f)  // frame -1 warms up (shaders, uploads)
                for (int v = 0; v < 2; ++v) {
                    slicer->options().proxy = v ? SliceProxy::VertexShader : SliceProxy::Cpu;
                    RenderStats stats;
                    image[v] = slicer->render(scene, camera, settings, stats);
                    fragments[v] = stats.samplesTaken;
                    if (f < 0) continue;
                    frame[v].push_back(stats.totalMilliseconds());
                    proxy[v].push_back(stage(stats, "proxy"));
                    draw[v].push_back(stage(stats, "slice"));
                }
            std::printf("%-7.3g %-12s %10.1f %10.2f %10.1f %10.1f %10.2f %10.1f %9.3f %9.2fM %9.2fM %11.3g\n",
                        spacing, skip ? "on" : "off", median(frame[0]), median(proxy[0]), median(draw[0]),
                        median(frame[1]), median(proxy[1]), median(draw[1]), median(frame[1]) / median(frame[0]),
                        fragments[0] * 1e-6, fragments[1] * 1e-6, compareImages(image[0], image[1]).maxAbs);
        }
}

}  // namespace

int main(int argc, char** argv) {
    std::string glName = "auto", tfName = "ct-bone", volumePath;
    int size = 512, frames = 3;
    double step = 0.5;
    bool withReference = true, withSlicing = true, sliceProxyOnly = false;
    int slicingSize = 256;
    std::string exportDir;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "%s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--gl") glName = next();
        else if (a == "--tf") tfName = next();
        else if (a == "--size") size = std::stoi(next());
        else if (a == "--step") step = std::stod(next());
        else if (a == "--frames") frames = std::max(1, std::stoi(next()));
        else if (a == "--volume") volumePath = next();
        else if (a == "--no-reference") withReference = false;
        else if (a == "--export") exportDir = next();
        else if (a == "--slicing-size") slicingSize = std::stoi(next());
        else if (a == "--no-slicing") withSlicing = false;
        else if (a == "--slice-proxy-only") sliceProxyOnly = true;
        else {
            std::fprintf(stderr, "unknown option %s (see the comment at the top of bench/gl_bench.cpp)\n", a.c_str());
            return 2;
        }
    }
    try {
        if (volumePath.empty())
            for (std::filesystem::path p : {std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "data/Cranium.inv3",
                                            std::filesystem::path("/usr/share/doc/invesalius-examples/examples/Cranium.inv3")})
                if (std::filesystem::exists(p)) {
                    volumePath = p.string();
                    break;
                }
        if (volumePath.empty()) throw UsageError("no CT head found; pass --volume PATH (scripts/fetch-data.sh)");
        const auto backend = gl::parseGlBackend(glName);
        if (!backend) throw UsageError("--gl must be auto, egl or osmesa");
        auto volume = std::make_shared<const Volume>(readVolume(volumePath));
        const Preset preset = readPresetFile(presetDirectory() / (tfName + ".json"));
        Scene scene(volume, preset.transferFunction, preset.material);
        Camera camera = frameVolume(volume->geometry());
        camera.azimuthDegrees = 30;
        RenderSettings settings;
        settings.width = settings.height = size;
        settings.stepVoxels = step;

        if (sliceProxyOnly) {
            benchSliceProxy(*backend, scene, camera, slicingSize, frames);
            return 0;
        }
        auto renderer = makeRaymarchRenderer(*backend);
        std::printf("volume   %s: %dx%dx%d %s\n", volumePath.c_str(), volume->dims().x, volume->dims().y,
                    volume->dims().z, std::string(scalarTypeName(volume->scalarType())).c_str());
        std::printf("context  %s\n", renderer->contextDescription().c_str());
        std::printf("scene    %s, %dx%d, step %.3g voxel, shading %s\n", tfName.c_str(), size, size, step,
                    scene.material.shade ? "on" : "off");

        // The reference with and without early termination: a configuration is compared with the reference that
        // ran the same algorithm (its error is then the GL renderer's own), and with the full integral.
        Image reference, referenceTerminated;
        if (withReference) {
            ReferenceRenderer ref;
            for (bool early : {false, true}) {
                RenderStats stats;
                settings.earlyTermination = early;
                (early ? referenceTerminated : reference) = ref.render(scene, camera, settings, stats);
                std::printf("reference (double, CPU, all cores)%s: %.0f ms\n", early ? ", early termination" : "",
                            stats.totalMilliseconds());
            }
        }

        using Filtering = RaymarchOptions::Filtering;
        if (!exportDir.empty()) {
            if (!withReference) throw UsageError("--export needs the reference");
            if (volume->scalarType() != ScalarType::Int16) throw UsageError("--export writes int16 volumes only");
            std::filesystem::create_directories(exportDir);
            const auto& voxels = std::get<std::vector<std::int16_t>>(volume->voxels());
            std::ofstream(exportDir + "/volume.raw", std::ios::binary)
                .write(reinterpret_cast<const char*>(voxels.data()), std::streamsize(voxels.size() * 2));
            std::vector<float> rgb;
            for (const glm::dvec4& p : reference.pixels) rgb.insert(rgb.end(), {float(p.r), float(p.g), float(p.b)});
            std::ofstream(exportDir + "/reference.raw", std::ios::binary)
                .write(reinterpret_cast<const char*>(rgb.data()), std::streamsize(rgb.size() * 4));
            std::ofstream txt(exportDir + "/scene.txt");
            txt.precision(17);
            const VolumeGeometry& g = volume->geometry();
            const glm::dmat4 worldFromView = camera.worldFromView();
            const glm::dvec3 eye(worldFromView[3]), up(worldFromView[1]);
            txt << "dims " << g.dims.x << " " << g.dims.y << " " << g.dims.z << "\n"
                << "spacing " << g.spacing.x << " " << g.spacing.y << " " << g.spacing.z << "\n"
                << "origin " << g.origin.x << " " << g.origin.y << " " << g.origin.z << "\n"
                << "direction";
            for (int c = 0; c < 3; ++c) txt << " " << g.direction[c].x << " " << g.direction[c].y << " " << g.direction[c].z;
            txt << "\nmapping " << volume->valueMapping().slope << " " << volume->valueMapping().intercept << "\n"
                << "size " << size << " " << size << "\n"
                << "eye " << eye.x << " " << eye.y << " " << eye.z << "\n"
                << "target " << camera.target.x << " " << camera.target.y << " " << camera.target.z << "\n"
                << "up " << up.x << " " << up.y << " " << up.z << "\n"
                << "parallelScale " << 0.5 * camera.orthoHeight / camera.zoom << "\n"
                << "stepMm " << settings.stepMillimetres(scene) << "\n"
                << "unitDistance " << scene.unitDistance() << "\n"
                << "material " << scene.material.ambient << " " << scene.material.diffuse << " "
                << scene.material.specular << " " << scene.material.specularPower << "\n";
            txt << "color";
            for (const ColorPoint& p : scene.transferFunction().colorPoints)
                txt << " " << p.value << " " << p.rgb.r << " " << p.rgb.g << " " << p.rgb.b;
            txt << "\nopacity";
            for (const ScalarPoint& p : scene.transferFunction().opacityPoints) txt << " " << p.x << " " << p.y;
            txt << "\ngradientOpacity";
            for (const ScalarPoint& p : scene.transferFunction().gradientOpacityPoints) txt << " " << p.x << " " << p.y;
            txt << "\n";
            std::printf("exported the scene and the reference to %s\n", exportDir.c_str());
        }

        struct Config {
            const char* name;
            bool skipEmpty, earlyTermination;
            Filtering filtering;
        };
        const Config configs[] = {
            {"all skips (empty space + early termination)", true, true, Filtering::Auto},
            {"empty-space skipping only", true, false, Filtering::Auto},
            {"early termination only", false, true, Filtering::Auto},
            {"no skips", false, false, Filtering::Auto},
            {"all skips, exact filtering (texelFetch)", true, true, Filtering::Exact},
            {"empty-space skipping, exact filtering", true, false, Filtering::Exact},
            {"no skips, exact filtering", false, false, Filtering::Exact},
        };
        std::printf("%-46s %9s %9s %9s %10s %10s %9s %9s %9s %9s\n", "configuration", "march min", "median", "frame min", "samples",
                    "skipped", "RMSE", "max err", "RMSE*", "max err*");
        std::printf("%-46s (RMSE, max err: against the reference with the same early termination; *: against the\n"
                    "%-46s  reference without, i.e. including what early termination leaves out)\n", "", "");
        for (const Config& c : configs) {
            renderer->options().emptySpaceSkipping = c.skipEmpty;
            renderer->options().filtering = c.filtering;
            settings.earlyTermination = c.earlyTermination;
            RenderStats warm;
            renderer->render(scene, camera, settings, warm);
            std::vector<double> march, total;
            RenderStats last;
            Image image;
            for (int f = 0; f < frames; ++f) {
                last = {};
                image = renderer->render(scene, camera, settings, last);
                march.push_back(stage(last, "raymarch"));
                total.push_back(last.totalMilliseconds());
            }
            char same[64] = "        -         -", full[64] = "        -         -";
            if (withReference) {
                const ImageDifference d = compareImages(image, c.earlyTermination ? referenceTerminated : reference);
                const ImageDifference e = compareImages(image, reference);
                std::snprintf(same, sizeof same, "%9.3g %9.3g", d.rmse, d.maxAbs);
                std::snprintf(full, sizeof full, "%9.3g %9.3g", e.rmse, e.maxAbs);
            }
            std::printf("%-46s %9.1f %9.1f %9.1f %10llu %10llu %s %s%s\n", c.name,
                        *std::min_element(march.begin(), march.end()), median(march),
                        *std::min_element(total.begin(), total.end()),
                        (unsigned long long)last.samplesTaken, (unsigned long long)last.samplesSkipped, same, full,
                        c.filtering == Filtering::Auto ? (last.extra["hardware_filtering"] > 0 ? "  (auto: hardware)"
                                                                                                : "  (auto: exact)")
                                                       : "");
        }
        if (withSlicing) benchSlicing(*backend, scene, camera, slicingSize, frames, withReference);
        return 0;
    } catch (const Error& e) {
        std::fprintf(stderr, "volscope_gl_bench: %s\n", e.what());
        return int(e.code());
    } catch (const std::exception& e) {
        std::fprintf(stderr, "volscope_gl_bench: %s\n", e.what());
        return 1;
    }
}
