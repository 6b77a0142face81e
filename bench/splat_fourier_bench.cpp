// splat_fourier_bench: run time against error for the splatting and Fourier renderers, each knob setting measured
// against volscope's reference ray caster on the same scene and view, in one run.
//
//   splat_fourier_bench [--ct PATH] [--size PX] [--frames N] [--threads N] [--ref-step VOXELS] [--only splat|fourier]
//                       [--out DIR]
//
// Scenes: the CT head with ct-bone and ct-skin (splat, composite mode) and an X-ray grey ramp over -1000..200 HU
// (fourier, average mode); Marschner-Lobb 41^3 with the marschner-lobb preset (splat) and a grey ramp over 0.3..0.7
// (fourier). View: frameVolume from azimuth 30, elevation 10 (ML) or 0 (CT), parallel projection.
// Times: the median over --frames frames after one warm-up frame (the warm-up builds the splat's contributing-voxel
// list and the Fourier spectrum; their cost is printed as "first"). Errors: RMSE and SSIM against the reference at
// --ref-step (default 0.25 voxel). One line per knob setting.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/generators.h"
#include "core/image.h"
#include "core/scene.h"
#include "io/image_io.h"
#include "io/preset_io.h"
#include "io/volume_reader.h"
#include "render/fourier/fourier_renderer.h"
#include "render/reference/reference_renderer.h"
#include "render/splat/splat_renderer.h"

using namespace volscope;

namespace {

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
}

double msSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

TransferFunction greyRamp(double lo, double hi) {
    TransferFunction tf;
    tf.name = "grey-ramp";
    tf.opacityPoints = {{lo, 1.0}, {hi, 1.0}};
    tf.colorPoints = {{lo, glm::dvec3(0.0)}, {hi, glm::dvec3(1.0)}};
    return tf;
}

struct Options {
    std::filesystem::path ct;
    int size = 256;
    int frames = 3;
    int threads = 0;
    double refStep = 0.25;
    std::string only;
    std::filesystem::path out;
};

struct BenchScene {
    std::string name;
    std::unique_ptr<Scene> scene;
    Camera camera;
    CompositeMode mode;
    Image reference;
};

// Times `renderer` on the scene and prints one line: first frame, median frame, error against the reference.
void measure(BenchScene& s, Renderer& renderer, const std::string& knobs, const Options& o) {
    RenderSettings settings;
    settings.width = settings.height = o.size;
    settings.mode = s.mode;
    settings.threads = o.threads;
    RenderStats stats;
    const auto firstStart = std::chrono::steady_clock::now();
    Image image = renderer.render(*s.scene, s.camera, settings, stats);
    const double first = msSince(firstStart);
    std::vector<double> ms;
    for (int f = 0; f < o.frames; ++f) {
        RenderStats frameStats;
        const auto start = std::chrono::steady_clock::now();
        image = renderer.render(*s.scene, s.camera, settings, frameStats);
        ms.push_back(msSince(start));
    }
    const ImageDifference d = compareImages(image, s.reference);
    std::printf("%-10s %-8s %-44s first %9.1f ms  median %9.1f ms  RMSE %.5f  SSIM %.4f\n", s.name.c_str(),
                std::string(renderer.name()).c_str(), knobs.c_str(), first, median(ms), d.rmse, d.ssim);
    std::fflush(stdout);
    if (!o.out.empty()) {
        std::string file = s.name + "_" + std::string(renderer.name()) + "_" + knobs + ".png";
        std::replace(file.begin(), file.end(), ' ', '_');
        writeImage(image, o.out / file);
    }
}

void addReference(BenchScene& s, const Options& o) {
    RenderSettings settings;
    settings.width = settings.height = o.size;
    settings.mode = s.mode;
    settings.threads = o.threads;
    settings.stepVoxels = o.refStep;
    ReferenceRenderer reference;
    RenderStats stats;
    const auto start = std::chrono::steady_clock::now();
    s.reference = reference.render(*s.scene, s.camera, settings, stats);
    std::printf("%-10s reference step %.3f: %.1f ms\n", s.name.c_str(), o.refStep, msSince(start));
    if (!o.out.empty()) writeImage(s.reference, o.out / (s.name + "_reference.png"));
}

}  // namespace

int main(int argc, char** argv) {
    Options o;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "splat_fourier_bench: %s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--ct") o.ct = next();
        else if (a == "--size") o.size = std::stoi(next());
        else if (a == "--frames") o.frames = std::stoi(next());
        else if (a == "--threads") o.threads = std::stoi(next());
        else if (a == "--ref-step") o.refStep = std::stod(next());
        else if (a == "--only") o.only = next();
        else if (a == "--out") o.out = next();
        else {
            std::fprintf(stderr, "splat_fourier_bench: unknown option %s\n", a.c_str());
            return 2;
        }
    }
    if (o.ct.empty())
        for (std::filesystem::path p : {std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "data/Cranium.inv3",
                                        std::filesystem::path("/usr/share/doc/invesalius-examples/examples/Cranium.inv3")})
            if (std::filesystem::exists(p)) o.ct = p;
    if (!o.out.empty()) std::filesystem::create_directories(o.out);

    auto ml = std::make_shared<const Volume>(makeMarschnerLobb(41));
    std::shared_ptr<const Volume> ct;
    if (!o.ct.empty()) ct = std::make_shared<const Volume>(readVolume(o.ct));
    else std::printf("no CT head (--ct PATH): Marschner-Lobb only\n");

    auto makeScene = [&](const std::string& name, std::shared_ptr<const Volume> v, const TransferFunction& tf,
                         const Material& m, CompositeMode mode, double elevation) {
        auto s = std::make_unique<BenchScene>();
        s->name = name;
        s->scene = std::make_unique<Scene>(v, tf, m);
        s->camera = frameVolume(v->geometry());
        s->camera.azimuthDegrees = 30;
        s->camera.elevationDegrees = elevation;
        fitToVolume(s->camera, v->geometry(), 1.0);
        s->mode = mode;
        addReference(*s, o);
        return s;
    };

    if (o.only.empty() || o.only == "splat") {
        std::vector<std::unique_ptr<BenchScene>> scenes;
        const Preset mlPreset = findPreset("marschner-lobb");
        scenes.push_back(makeScene("ml", ml, mlPreset.transferFunction, mlPreset.material, CompositeMode::Composite, 10));
        if (ct)
            for (const char* name : {"ct-bone", "ct-skin"}) {
                const Preset p = findPreset(name);
                scenes.push_back(makeScene(name, ct, p.transferFunction, p.material, CompositeMode::Composite, 0));
            }
        struct Knobs {
            double radius, sigma, sheet;
        };
        const Knobs settings[] = {{2.0, 0.6, 0.5}, {2.0, 0.6, 1.0}, {2.0, 0.6, 0.25}, {1.6, 0.7, 0.5},
                                  {1.3, 0.5, 0.5}, {2.5, 0.7, 0.5}, {2.0, 0.8, 0.5}};
        for (auto& s : scenes)
            for (const Knobs& k : settings) {
                SplatOptions options;
                options.radius = k.radius;
                options.sigma = k.sigma;
                options.sheetVoxels = k.sheet;
                SplatRenderer renderer(options);
                char knobs[96];
                std::snprintf(knobs, sizeof knobs, "radius %.1f sigma %.1f sheet %.2f", k.radius, k.sigma, k.sheet);
                measure(*s, renderer, knobs, o);
            }
    }
    if (o.only.empty() || o.only == "fourier") {
        std::vector<std::unique_ptr<BenchScene>> scenes;
        scenes.push_back(makeScene("ml-avg", ml, greyRamp(0.3, 0.7), Material{}, CompositeMode::Average, 10));
        if (ct) scenes.push_back(makeScene("ct-xray", ct, greyRamp(-1000.0, 200.0), Material{}, CompositeMode::Average, 0));
        for (auto& s : scenes)
            for (SpectrumFilter filter : {SpectrumFilter::Linear, SpectrumFilter::Keys, SpectrumFilter::Lanczos3})
                for (double padding : {1.25, 1.5, 2.0}) {
                    FourierOptions options;
                    options.filter = filter;
                    options.padding = padding;
                    FourierRenderer renderer(options);
                    char knobs[96];
                    std::snprintf(knobs, sizeof knobs, "filter %s padding %.2f",
                                  std::string(spectrumFilterName(filter)).c_str(), padding);
                    measure(*s, renderer, knobs, o);
                }
    }
    return 0;
}
