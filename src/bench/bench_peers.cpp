// The peers, measured in the same run as volscope's renderers and against the same reference image:
// - VTK 9.1 (Debian python3-vtk9): vtkGPUVolumeRayCastMapper and vtkFixedPointVolumeRayCastMapper, through
//   bench/vtk_peer.py under xvfb-run (Debian's VTK has only the X render window). The scene goes over as files (the
//   int16 volume, scene.txt with geometry, camera, TF, material and sample distance); the peer times its frames in
//   Python (Render + pixel readback, after a warm-up frame), since Google Benchmark cannot reach into that process,
//   and writes its image as a PNG, which is measured here with compareImages like every other image.
// - VolPack 1.0b3 (Debian libvolpack1-dev), Lacroute's shear-warp library, in this process (bench/volpack), timed
//   through Google Benchmark like the renderers, on the 8-bit scene it can render (ct-u8-ramp).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <variant>

#include <nlohmann/json.hpp>

#include "bench/bench.h"
#include "core/error.h"
#include "io/image_io.h"
#ifdef VOLSCOPE_HAVE_VOLPACK
#include "volpack/volpack_peer.h"
#endif

namespace volscope::bench {

namespace {

// The sample step the peers are given, in voxels of the smallest spacing: VTK's usual half voxel (issue 4's peer).
constexpr double kPeerStepVoxels = 0.5;

bool onPath(const char* program) {
    const std::string command = std::string("command -v ") + program + " >/dev/null 2>&1";
    return std::system(command.c_str()) == 0;
}

// What bench/vtk_peer.py reads: DIR/volume.raw (int16, x fastest), DIR/reference.raw (float32 RGB, row 0 at the
// top) and DIR/scene.txt ("key values..." per line).
void exportForVtk(const Scene& scene, const Camera& camera, const Image& reference, int size,
                  const std::filesystem::path& dir) {
    const Volume& volume = scene.volume();
    const auto& voxels = std::get<std::vector<std::int16_t>>(volume.voxels());
    std::ofstream(dir / "volume.raw", std::ios::binary)
        .write(reinterpret_cast<const char*>(voxels.data()), std::streamsize(voxels.size() * sizeof(std::int16_t)));
    std::vector<float> rgb;
    rgb.reserve(reference.pixels.size() * 3);
    for (const glm::dvec4& p : reference.pixels) rgb.insert(rgb.end(), {float(p.r), float(p.g), float(p.b)});
    std::ofstream(dir / "reference.raw", std::ios::binary)
        .write(reinterpret_cast<const char*>(rgb.data()), std::streamsize(rgb.size() * sizeof(float)));

    writeVtkScene(scene, volume.geometry(), camera, size, dir / "scene.txt");
}

}  // namespace

void writeVtkScene(const Scene& scene, const VolumeGeometry& g, const Camera& camera, int size,
                   const std::filesystem::path& file) {
    std::ofstream txt(file);
    txt.precision(17);
    const glm::dmat4 worldFromView = camera.worldFromView();
    const glm::dvec3 eye(worldFromView[3]), up(worldFromView[1]);
    auto line = [&](const char* key, std::initializer_list<double> values) {
        txt << key;
        for (double v : values) txt << " " << v;
        txt << "\n";
    };
    line("dims", {double(g.dims.x), double(g.dims.y), double(g.dims.z)});
    line("spacing", {g.spacing.x, g.spacing.y, g.spacing.z});
    line("origin", {g.origin.x, g.origin.y, g.origin.z});
    txt << "direction";
    for (int c = 0; c < 3; ++c) txt << " " << g.direction[c].x << " " << g.direction[c].y << " " << g.direction[c].z;
    txt << "\n";
    line("mapping", {scene.volume().valueMapping().slope, scene.volume().valueMapping().intercept});
    line("size", {double(size), double(size)});
    line("eye", {eye.x, eye.y, eye.z});
    line("target", {camera.target.x, camera.target.y, camera.target.z});
    line("up", {up.x, up.y, up.z});
    line("parallelScale", {0.5 * camera.orthoHeight / camera.zoom});
    line("stepMm", {kPeerStepVoxels * g.smallestSpacing()});
    line("unitDistance", {scene.unitDistance()});
    line("material", {scene.material.ambient, scene.material.diffuse, scene.material.specular,
                      scene.material.specularPower});
    const TransferFunction& tf = scene.transferFunction();
    txt << "color";
    for (const ColorPoint& p : tf.colorPoints) txt << " " << p.value << " " << p.rgb.r << " " << p.rgb.g << " " << p.rgb.b;
    txt << "\nopacity";
    for (const ScalarPoint& p : tf.opacityPoints) txt << " " << p.x << " " << p.y;
    txt << "\ngradientOpacity";
    for (const ScalarPoint& p : tf.gradientOpacityPoints) txt << " " << p.x << " " << p.y;
    txt << "\n";
}

namespace {

Measurement peerRow(const BenchScene& scene, const BenchView& view, const std::string& name,
                    const std::string& settings, const Image& image, const Image& reference) {
    Measurement m;
    m.scene = scene.name;
    m.view = view.name;
    m.renderer = name;
    m.settings = settings;
    m.peer = true;
    const ImageDifference d = compareImages(image, reference);
    m.rmse = d.rmse;
    m.psnr = d.psnr;
    m.ssim = d.ssim;
    m.maxAbs = d.maxAbs;
    return m;
}

}  // namespace

void runVtkPeers(const BenchScene& scene, const BenchView& view, const Image& reference, const BenchConfig& config,
                 BenchResults& results, bool withGpuMapper) {
    if (!onPath("xvfb-run")) {
        results.messages.push_back("VTK peers skipped: xvfb-run not found (apt-get install xvfb)");
        return;
    }
    if (std::system("/usr/bin/python3 -c 'import vtkmodules.vtkRenderingVolumeOpenGL2' >/dev/null 2>&1") != 0) {
        results.messages.push_back("VTK peers skipped: python3-vtk9 not found (apt-get install python3-vtk9)");
        return;
    }
    if (scene.scene->volume().scalarType() != ScalarType::Int16) {
        results.messages.push_back("VTK peers skipped on " + scene.name + ": the export writes int16 volumes only");
        return;
    }
    const std::filesystem::path dir = config.output / "peers" / (scene.name + "_" + view.name);
    std::filesystem::create_directories(dir);
    exportForVtk(*scene.scene, viewCamera(scene, view), reference, config.size, dir);
    writeImage(reference, dir / "reference.png");  // beside the peers' images, for looking at
    const std::filesystem::path script = std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "bench/vtk_peer.py";
    for (const char* mapper : {"gpu", "fixedpoint"}) {
        if (!withGpuMapper && std::string(mapper) == "gpu") continue;
        const std::filesystem::path png = dir / (std::string("vtk-") + mapper + ".png");
        const std::filesystem::path json = dir / (std::string("vtk-") + mapper + ".json");
        const std::filesystem::path log = dir / (std::string("vtk-") + mapper + ".log");
        std::filesystem::remove(json);
        const std::string command = "xvfb-run -a -s '-screen 0 1280x1024x24' /usr/bin/python3 '" + script.string() +
                                    "' '" + dir.string() + "' " + std::to_string(std::max(2, config.frames)) + " '" +
                                    png.string() + "' --mapper " + mapper + " --json '" + json.string() + "' >'" +
                                    log.string() + "' 2>&1";
        if (std::system(command.c_str()) != 0 || !std::filesystem::exists(json)) {
            results.messages.push_back(std::string("VTK peer ") + mapper + " failed on " + scene.name + ": see " +
                                       log.string());
            continue;
        }
        nlohmann::json j;
        std::ifstream(json) >> j;
        Measurement m = peerRow(scene, view, std::string("vtk-") + mapper, j.value("mapper", std::string()) + " step=0.5",
                                readImage(png), reference);
        m.frames = j.value("frames", 0);
        m.medianMs = j.value("median_ms", 0.0);
        m.minMs = j.value("min_ms", 0.0);
        m.note = "VTK " + j.value("vtk", std::string()) + ", " + j.value("gl_renderer", std::string());
        results.measurements.push_back(m);
    }
}

#ifdef VOLSCOPE_HAVE_VOLPACK
std::function<void()> runVolPackPeer(const BenchScene& scene, const BenchView& view, const Image& reference,
                                     const BenchConfig& config, BenchResults& results) {
    const Camera camera = viewCamera(scene, view);
    const VolPackInput in = volPackInputFor(*scene.scene, scene.volpackLevels, camera, config.size);

    auto shared = std::make_shared<::volscope::bench::VolPackPeer>();
    ::volscope::bench::VolPackPeer& peer = *shared;
    auto start = std::chrono::steady_clock::now();
    peer.setup(in);
    const double setupMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    start = std::chrono::steady_clock::now();
    peer.render();
    const double warmMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    const FrameTimes t = timeFrames(scene.name + "/" + view.name + "/volpack", framesFor(warmMs, config),
                                    [&] { peer.render(); });
    const Image image = peer.image();
    const std::filesystem::path dir = config.output / "peers" / (scene.name + "_" + view.name);
    std::filesystem::create_directories(dir);
    writeImage(image, dir / "volpack.png");
    writeImage(reference, dir / "reference.png");
    Measurement m = peerRow(scene, view, "volpack", "grey, 1 thread", image, reference);
    m.frames = static_cast<int>(t.frameMs.size());
    m.medianMs = t.medianMs;
    m.minMs = t.minMs;
    m.classifyMs = setupMs;
    m.firstFrameMs = setupMs + warmMs;
    m.note = "VolPack 1.0b3: normals and classification in classify_ms";
    results.measurements.push_back(m);
    return [shared] { shared->render(); };
}
#else
std::function<void()> runVolPackPeer(const BenchScene&, const BenchView&, const Image&, const BenchConfig&,
                                     BenchResults& results) {
    results.messages.push_back("VolPack peer skipped: not built (apt-get install libvolpack1-dev, re-run cmake)");
    return {};
}
#endif

}  // namespace volscope::bench
