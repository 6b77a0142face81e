// shearwarp_scale: the shear-warp renderer's latencies on a clinical-size volume through its public API, as
// docs/BENCHMARKS.md "Shear-warp at clinical size" reports them:
//
//   shearwarp_scale FILE [--size WxH] [--threads N] [--frames N] [--check]
//
// It reads FILE, frames it as `volscope render` does (frameVolume, fitToVolume) with the ct-bone preset, and times
//   first     the first frame (classification, encoding for this view's axis order, composite, warp);
//   tf-edit   the frame after moving the bone ramp by +20 HU (every opacity and colour point of ct-bone; the scaling
//             benchmark's definition), Scene::setTransferFunction included;
//   move      N frames, the camera 2 degrees further in azimuth each (same principal axis: no encoding);
//   new-axis  the first frame looking along another principal axis (its encoding built then), and N frames there.
// --check renders the edited TF with a fresh renderer too and says whether the images are equal bit for bit.
// Peak RSS (getrusage) is printed last. Times are wall clock on a shared machine: compare runs made together.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/scene.h"
#include "io/preset_io.h"
#include "io/volume_reader.h"
#include "render/shearwarp/shear_warp_renderer.h"

using namespace volscope;

namespace {

double msSince(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

// Processor time of the whole process (every thread), in ms: on a machine shared with other work, what a phase cost
// itself (its wall time there depends on how many cores the others leave it).
double cpuMs() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return (u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e3 + (u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-3;
}

double peakRssMb() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return u.ru_maxrss / 1024.0;  // KiB on Linux
}

double extra(const RenderStats& s, const char* key) {
    const auto it = s.extra.find(key);
    return it == s.extra.end() ? -1.0 : it->second;
}

double stage(const RenderStats& s, const char* name) {
    double ms = 0.0;
    for (const auto& [n, t] : s.stageMilliseconds) ms += n == name ? t : 0.0;
    return ms;
}

void report(const char* what, double ms, double cpu, const RenderStats& s) {
    std::printf("%-9s %8.1f ms (cpu %7.1f ms)  classify_ms %.1f encode_ms %.1f composite %.1f warp %.1f  reclassified %.0f kept %.0f "
                "transparent %.0f encoded_slices %.0f axis %.0f\n",
                what, ms, cpu, extra(s, "classify_ms"), extra(s, "encode_ms"),
                stage(s, "composite"), stage(s, "warp"),
                extra(s, "reclassified_bricks"), extra(s, "kept_bricks"), extra(s, "transparent_bricks"),
                extra(s, "encoded_slices"), extra(s, "principal_axis"));
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s FILE [--size WxH] [--threads N] [--frames N] [--check]\n", argv[0]);
        return 2;
    }
    RenderSettings settings;
    settings.width = settings.height = 512;
    int frames = 5;
    bool check = false;
    for (int a = 2; a < argc; ++a) {
        const std::string arg = argv[a];
        if (arg == "--size" && a + 1 < argc) {
            if (std::sscanf(argv[++a], "%dx%d", &settings.width, &settings.height) != 2) return 2;
        } else if (arg == "--threads" && a + 1 < argc) {
            settings.threads = std::stoi(argv[++a]);
        } else if (arg == "--frames" && a + 1 < argc) {
            frames = std::max(1, std::stoi(argv[++a]));
        } else if (arg == "--check") {
            check = true;
        } else {
            std::fprintf(stderr, "%s: unknown argument %s\n", argv[0], arg.c_str());
            return 2;
        }
    }
    auto t = std::chrono::steady_clock::now();
    const double readCpu = cpuMs();
    auto volume = std::make_shared<const Volume>(readVolume(argv[1]));
    std::printf("read      %8.1f ms (cpu %7.1f ms)  %dx%dx%d, peak RSS %.0f MB\n", msSince(t), cpuMs() - readCpu,
                volume->dims().x, volume->dims().y, volume->dims().z, peakRssMb());

    const Preset preset = findPreset("ct-bone");
    Scene scene(volume, preset.transferFunction, preset.material);
    Camera camera = frameVolume(volume->geometry());
    fitToVolume(camera, volume->geometry(), double(settings.width) / settings.height);

    ShearWarpRenderer renderer;
    auto frame = [&](const char* what) {
        RenderStats stats;
        const auto start = std::chrono::steady_clock::now();
        const double cpu0 = cpuMs();
        Image image = renderer.render(scene, camera, settings, stats);
        const double ms = msSince(start);
        if (what) report(what, ms, cpuMs() - cpu0, stats);
        return std::pair{ms, std::move(image)};
    };
    frame("first");
    std::printf("first     peak RSS %.0f MB\n", peakRssMb());

    TransferFunction edited = preset.transferFunction;
    for (ScalarPoint& p : edited.opacityPoints) p.x += 20.0;
    for (ColorPoint& p : edited.colorPoints) p.value += 20.0;
    t = std::chrono::steady_clock::now();
    scene.setTransferFunction(edited);
    const double tableMs = msSince(t);
    auto [editMs, editedImage] = frame("tf-frame");
    {
        RenderStats stats;  // the edit's frame again, for its stats (nothing left to do: a steady frame)
        renderer.render(scene, camera, settings, stats);
    }
    std::printf("tf-edit   %8.1f ms  (setTransferFunction %.1f ms + frame %.1f ms)\n", tableMs + editMs, tableMs,
                editMs);
    if (check) {
        ShearWarpRenderer fresh;
        RenderStats stats;
        const Image full = fresh.render(scene, camera, settings, stats);
        std::printf("tf-edit   equals a full reclassification bit for bit: %s (max abs %.3g)\n",
                    compareImages(editedImage, full).maxAbs == 0.0 ? "yes" : "NO",
                    compareImages(editedImage, full).maxAbs);
    }

    std::vector<double> moves;
    for (int n = 0; n < frames; ++n) {
        camera.azimuthDegrees += 2.0;
        moves.push_back(frame(n == 0 ? "move" : nullptr).first);
    }
    std::printf("move      median %.1f ms over %d frames\n", median(moves), frames);

    camera.azimuthDegrees += 90.0;
    frame("new-axis");
    moves.clear();
    for (int n = 0; n < frames; ++n) {
        camera.azimuthDegrees += 2.0;
        moves.push_back(frame(nullptr).first);
    }
    std::printf("new-axis  then median %.1f ms over %d frames\n", median(moves), frames);

    std::printf("peak RSS  %.0f MB (volume %.0f MB)\n", peakRssMb(),
                double(volume->voxelCount()) * 2.0 / (1024.0 * 1024.0));
    return 0;
}
