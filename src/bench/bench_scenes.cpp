// The benchmark's scenes and views, and the reference images, cached on disk.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include <nlohmann/json.hpp>

#include "bench/bench.h"
#include "core/error.h"
#include "core/generators.h"
#include "io/image_io.h"
#include "io/preset_io.h"
#include "io/volume_reader.h"
#include "render/reference/reference_renderer.h"

namespace volscope::bench {

namespace {

// FNV-1a, 64 bits: names a cache file after everything the reference image depends on.
std::uint64_t fnv1a(const std::string& text) {
    std::uint64_t h = 14695981039346656037ull;
    for (unsigned char c : text) h = (h ^ c) * 1099511628211ull;
    return h;
}

std::string describeScene(const std::string& volumeId, const Scene& scene) {
    Preset p{scene.transferFunction(), scene.material, {}};
    return volumeId + "|" + presetToJson(p).dump();
}

// An opaque grey ramp from black at `lo` to white at `hi`: average mode's picture is the ray's mean value in grey, an
// X-ray (README: the ct-xray example).
void addAverageScene(BenchScene& b, std::shared_ptr<const Volume> volume, const std::string& volumeId, double lo,
                     double hi) {
    TransferFunction tf;
    tf.name = "x-ray ramp";
    tf.opacityPoints = {{lo, 1.0}, {hi, 1.0}};
    tf.colorPoints = {{lo, glm::dvec3(0.0)}, {hi, glm::dvec3(1.0)}};
    b.averageScene = std::make_shared<Scene>(std::move(volume), tf, Material{});
    b.averageCacheKey = describeScene(volumeId, *b.averageScene);
}

BenchScene withPreset(std::string name, std::string description, std::shared_ptr<const Volume> volume,
                      const std::string& volumeId, const std::string& presetName, double averageLo, double averageHi) {
    const Preset preset = findPreset(presetName);
    auto scene = std::make_shared<Scene>(volume, preset.transferFunction, preset.material);
    BenchScene b{std::move(name), std::move(description), scene, describeScene(volumeId, *scene)};
    addAverageScene(b, volume, volumeId, averageLo, averageHi);
    return b;
}

// Air to soft tissue: a ray's mean HU through the head.
constexpr double kCtAverageLo = -1000.0, kCtAverageHi = 200.0;

}  // namespace

std::vector<std::string> sceneNames() {
    return {"ct-bone", "ct-skin", "marschner-lobb", "shepp-logan", "ct-u8-ramp"};
}

std::filesystem::path defaultCtPath() {
    for (std::filesystem::path p : {std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "data/Cranium.inv3",
                                    std::filesystem::path("/usr/share/doc/invesalius-examples/examples/Cranium.inv3")})
        if (std::filesystem::exists(p)) return p;
    return {};
}

std::vector<BenchScene> makeScenes(const std::vector<std::string>& names, const std::filesystem::path& ctPathGiven,
                                   int syntheticSize) {
    const std::vector<std::string> known = sceneNames();
    for (const std::string& n : names)
        if (std::find(known.begin(), known.end(), n) == known.end()) {
            std::string list;
            for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
            throw UsageError("--scenes: unknown scene '" + n + "' (known: " + list + ")");
        }
    auto wanted = [&](const std::string& n) {
        return names.empty() || std::find(names.begin(), names.end(), n) != names.end();
    };

    std::vector<BenchScene> scenes;
    std::shared_ptr<const Volume> ct;
    std::string ctId;
    if (wanted("ct-bone") || wanted("ct-skin") || wanted("ct-u8-ramp")) {
        const std::filesystem::path ctPath = ctPathGiven.empty() ? defaultCtPath() : ctPathGiven;
        if (ctPath.empty()) {
            std::fprintf(stderr, "volscope bench: no CT head (data/Cranium.inv3; scripts/fetch-data.sh, or --ct "
                                 "PATH): the CT scenes are skipped\n");
        } else {
            ct = std::make_shared<const Volume>(readVolume(ctPath));
            ctId = ctPath.string() + ":" + std::to_string(std::filesystem::file_size(ctPath));
        }
    }
    if (ct && wanted("ct-bone")) {
        scenes.push_back(withPreset("ct-bone", "CT head, ct-bone (mostly opaque)", ct, ctId, "ct-bone", kCtAverageLo,
                                    kCtAverageHi));
        scenes.back().ctPeerScene = true;
    }
    if (ct && wanted("ct-skin")) {
        scenes.push_back(withPreset("ct-skin", "CT head, ct-skin (semi-transparent)", ct, ctId, "ct-skin", kCtAverageLo,
                                    kCtAverageHi));
        scenes.back().ctPeerScene = true;
    }
    if (wanted("marschner-lobb")) {
        const int n = syntheticSize > 0 ? syntheticSize : 64;
        auto v = std::make_shared<const Volume>(makeMarschnerLobb(n));
        scenes.push_back(withPreset("marschner-lobb", "Marschner-Lobb " + std::to_string(n) + "^3, its 0.5 shell", v,
                                    "marschner-lobb:" + std::to_string(n), "marschner-lobb", 0.3, 0.7));
    }
    if (wanted("shepp-logan")) {
        const int n = syntheticSize > 0 ? syntheticSize : 128;
        auto v = std::make_shared<const Volume>(makeSheppLogan(n));
        // Values x1000: brain about 200, skull 1000, air 0 round the head.
        scenes.push_back(withPreset("shepp-logan", "3D Shepp-Logan " + std::to_string(n) + "^3", v,
                                    "shepp-logan:" + std::to_string(n), "shepp-logan", 0.0, 400.0));
    }
    if (ct && wanted("ct-u8-ramp")) {
        // VolPack takes 8-bit scalars: the CT's HU range in 256 levels (harness.h), mapped back to HU.
        Levels levels = quantiseToLevels(*ct);
        auto v = std::make_shared<const Volume>(ct->geometry(), VoxelStorage(levels.levels), levels.mapping);
        auto scene = std::make_shared<Scene>(v, boneRamp(), Material{});
        BenchScene b{"ct-u8-ramp", "CT head in 8 bits, grey bone ramp 300..1500 HU (VolPack's scene)", scene,
                     describeScene(ctId + ":u8", *scene)};
        addAverageScene(b, v, ctId + ":u8", kCtAverageLo, kCtAverageHi);
        b.volpackPeerScene = true;
        b.volpackLevels = std::move(levels.levels);
        scenes.push_back(std::move(b));
    }
    return scenes;
}

BenchScene BenchScene::forMode(CompositeMode mode) const {
    if (mode == CompositeMode::Composite || !averageScene) return *this;
    BenchScene b{name, description + ", " + averageScene->transferFunction().name, averageScene, averageCacheKey};
    return b;  // no peers: they render the composite scene
}

Camera viewCamera(const BenchScene& scene, const BenchView& view) {
    Camera camera = frameVolume(scene.scene->volume().geometry());
    camera.azimuthDegrees = view.azimuthDegrees;
    camera.elevationDegrees = view.elevationDegrees;
    return camera;
}

Image referenceImage(const BenchScene& scene, const BenchView& view, const BenchConfig& config, CompositeMode mode) {
    std::ostringstream key;
    key.precision(17);
    key << scene.cacheKey << "|" << view.azimuthDegrees << "," << view.elevationDegrees << "|" << config.size << "|"
        << config.referenceStep;
    // The composite reference keeps its old key, so caches made before modes were swept stay valid.
    if (mode != CompositeMode::Composite) key << "|mode" << static_cast<int>(mode);
    const std::string viewName = mode == CompositeMode::Composite ? view.name : view.name + "_mode" +
                                                                                    std::to_string(static_cast<int>(mode));
    char name[192];
    std::snprintf(name, sizeof name, "%s_%s_%d_step%g_%016llx.exr", scene.name.c_str(), viewName.c_str(), config.size,
                  config.referenceStep, static_cast<unsigned long long>(fnv1a(key.str())));
    const std::filesystem::path cacheDir = config.cache.empty() ? config.output / "reference_cache" : config.cache;
    const std::filesystem::path path = cacheDir / name;
    if (std::filesystem::exists(path)) {
        Image cached = readImage(path);
        if (cached.width == config.size && cached.height == config.size) return cached;
    }
    ReferenceRenderer reference;
    RenderSettings settings;
    settings.width = settings.height = config.size;
    settings.stepVoxels = config.referenceStep;
    settings.mode = mode;
    RenderStats stats;
    Image image = reference.render(*scene.scene, viewCamera(scene, view), settings, stats);
    std::filesystem::create_directories(cacheDir);
    writeImage(image, path);
    // What was cached (EXR, float RGBA), so that a first run and a rerun measure against the same pixels.
    return readImage(path);
}

}  // namespace volscope::bench
