// `volscope bench --scaling` (bench_scaling.h): the parent makes the resampled volumes, runs every cell in a child
// process under a time and memory budget, and writes the CSV, the Markdown tables with the fitted exponents, and the
// plot. The child (`--x-cell`, internal) is one `volscope render`-like process: read, scene, renderer, frames.
#include "bench/bench_scaling.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include <dirent.h>
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bench/bench.h"
#include "bench/bench_sections.h"
#include "bench/harness.h"
#include "core/camera.h"
#include "core/error.h"
#include "core/resample.h"
#include "core/scene.h"
#include "io/nrrd_writer.h"
#include "io/preset_io.h"
#include "io/volume_reader.h"

namespace volscope::bench {

namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

std::string dimsText(const glm::ivec3& d) {
    return std::to_string(d.x) + "x" + std::to_string(d.y) + "x" + std::to_string(d.z);
}

double stageSum(const RenderStats& stats, std::initializer_list<const char*> names) {
    double ms = 0.0;
    for (const auto& [stage, t] : stats.stageMilliseconds)
        for (const char* n : names)
            if (stage == n) ms += t;
    return ms;
}

// The TF-edit latency's edit (shared with the shear-warp work, issue 26): every colour and opacity point moved by
// +20 HU, as dragging the whole ct-bone ramp would; gradient-opacity points are in HU/mm and stay.
constexpr double kTfEditShiftHu = 20.0;
constexpr double kCameraMoveDegrees = 5.0;
// Steady frames: up to this many after the first, fewer once they have taken kSteadySeconds (at least one).
constexpr int kSteadyFrames = 3;
constexpr double kSteadySeconds = 3.0;

// ---- The child: one cell ----

struct CellArgs {
    std::filesystem::path volume, result;
    std::string renderer;
    int width = 512, height = 512;
};

void runCell(const CellArgs& a, gl::GlBackend backend) {
    nlohmann::json j;
    auto start = Clock::now();
    auto volume = std::make_shared<const Volume>(readVolume(a.volume));
    j["read_ms"] = msSince(start);

    start = Clock::now();
    const Preset preset = findPreset("ct-bone");
    Scene scene(volume, preset.transferFunction, preset.material);
    const double sceneMs = msSince(start);

    RenderSettings settings;  // `volscope render`'s defaults (the option table's)
    settings.width = a.width;
    settings.height = a.height;
    // Fourier rendering draws line integrals only (the reference's Average mode); the rest composite.
    if (a.renderer == "fourier") settings.mode = CompositeMode::Average;
    Camera camera = frameVolume(volume->geometry());
    fitToVolume(camera, volume->geometry(), double(a.width) / a.height);
    RendererOptions options;
    options.gl = backend;
    std::unique_ptr<Renderer> renderer = makeRenderer(a.renderer, options);

    Image image;
    RenderStats cold;
    start = Clock::now();
    renderer->renderInto(scene, camera, settings, cold, image);
    j["first_frame_ms"] = msSince(start);
    // What a renderer does once per volume (GL: the texture upload; shear-warp: classification and encoding;
    // splatting: its voxel list; Fourier: the 3D spectrum), after the scene's TF table.
    j["preprocess_ms"] = sceneMs + stageSum(cold, {"upload", "classify", "list", "spectrum"});
    // Each timed frame's stages and figures, in the cell's JSON, to say why a latency is what it is.
    auto describe = [](const RenderStats& stats) {
        nlohmann::json d = {{"stages_ms", nlohmann::json::object()}, {"extra", stats.extra}};
        for (const auto& [name, ms] : stats.stageMilliseconds) d["stages_ms"][name] = ms;
        return d;
    };
    j["first_frame"] = describe(cold);

    std::vector<double> steady;
    const auto steadyStart = Clock::now();
    while (steady.empty() || (int(steady.size()) < kSteadyFrames && msSince(steadyStart) < 1000.0 * kSteadySeconds)) {
        RenderStats stats;
        start = Clock::now();
        renderer->renderInto(scene, camera, settings, stats, image);
        steady.push_back(msSince(start));
    }
    std::sort(steady.begin(), steady.end());
    j["steady_ms"] = steady[steady.size() / 2];
    j["steady_frames"] = steady.size();

    TransferFunction tf = scene.transferFunction();
    for (ScalarPoint& p : tf.opacityPoints) p.x += kTfEditShiftHu;
    for (ColorPoint& p : tf.colorPoints) p.value += kTfEditShiftHu;
    RenderStats edited;
    start = Clock::now();
    scene.setTransferFunction(tf);
    renderer->renderInto(scene, camera, settings, edited, image);
    j["tf_edit_ms"] = msSince(start);
    j["tf_edit"] = describe(edited);

    camera.azimuthDegrees += kCameraMoveDegrees;
    RenderStats moved;
    start = Clock::now();
    renderer->renderInto(scene, camera, settings, moved, image);
    j["camera_move_ms"] = msSince(start);
    j["camera_move"] = describe(moved);
    j["renderer"] = renderer->describe();
    std::ofstream(a.result) << j.dump() << "\n";
}

// ---- The parent ----

struct Cell {
    std::string sweep;  // "voxels" or "pixels"
    std::string renderer;
    glm::ivec3 dims{0};
    int width = 0, height = 0;
};

struct CellRow {
    Cell cell;
    bool ok = false;
    double readMs = 0, preprocessMs = 0, firstMs = 0, steadyMs = 0, tfEditMs = 0, cameraMs = 0;
    int steadyFrames = 0;
    double peakRssMib = 0, wallSeconds = 0;
    std::string note;
    bool overBudget = false;  // stopped or predicted over the time budget (larger sizes will be too)
};

std::int64_t voxelsOf(const glm::ivec3& d) { return std::int64_t{d.x} * d.y * d.z; }

// The resident memory of every process in the group `group` (a cell and what it started: xvfb-run, Xvfb, python).
double groupRssMib(pid_t group) {
    double pages = 0;
    DIR* proc = opendir("/proc");
    if (!proc) return 0;
    const long pageSize = sysconf(_SC_PAGESIZE);
    while (dirent* e = readdir(proc)) {
        if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
        std::ifstream stat(std::string("/proc/") + e->d_name + "/stat");
        std::string line;
        if (!std::getline(stat, line)) continue;
        // Fields after the command's closing parenthesis: state ppid pgrp ... (proc(5)); rss is field 24.
        const std::size_t close = line.rfind(')');
        if (close == std::string::npos) continue;
        std::istringstream in(line.substr(close + 2));
        std::string field;
        std::vector<std::string> f;
        while (in >> field) f.push_back(field);
        if (f.size() < 22 || std::stol(f[2]) != group) continue;
        pages += std::stod(f[21]);
    }
    closedir(proc);
    return pages * double(pageSize) / (1024.0 * 1024.0);
}

struct ChildOutcome {
    int exitCode = -1;     // -1: killed
    double wallSeconds = 0, peakRssMib = 0;
    std::string killedFor;  // "time" or "memory"
};

// Runs argv in a process group of its own, stdout and stderr to `log`; stops it at `budgetSeconds` or when the group
// holds more than `maxRssMib`. Peak RSS: wait4's ru_maxrss, the largest of the child and the descendants it reaped.
ChildOutcome runChild(const std::vector<std::string>& argv, const std::filesystem::path& log, double budgetSeconds,
                      double maxRssMib) {
    std::vector<char*> args;
    for (const std::string& s : argv) args.push_back(const_cast<char*>(s.c_str()));
    args.push_back(nullptr);
    const auto start = Clock::now();
    const pid_t pid = fork();
    if (pid < 0) throw Error(std::string("fork: ") + std::strerror(errno));
    if (pid == 0) {
        setpgid(0, 0);
        const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
            dup2(fd, STDOUT_FILENO);
            dup2(fd, STDERR_FILENO);
            close(fd);
        }
        execvp(args[0], args.data());
        std::fprintf(stderr, "cannot run %s: %s\n", args[0], std::strerror(errno));
        _exit(127);
    }
    setpgid(pid, pid);  // also here, so that the group exists before the first poll
    ChildOutcome out;
    int status = 0;
    rusage usage{};
    int polls = 0;
    for (;;) {
        const pid_t done = wait4(pid, &status, WNOHANG, &usage);
        if (done == pid) break;
        const double seconds = msSince(start) / 1000.0;
        std::string reason;
        if (seconds > budgetSeconds) reason = "time";
        else if (++polls % 10 == 0 && groupRssMib(pid) > maxRssMib) reason = "memory";  // /proc scan: every 0.5 s
        if (!reason.empty()) {
            kill(-pid, SIGKILL);
            wait4(pid, &status, 0, &usage);
            out.killedFor = reason;
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    kill(-pid, SIGKILL);  // anything the cell left behind (Xvfb after a killed xvfb-run)
    out.wallSeconds = msSince(start) / 1000.0;
    out.peakRssMib = double(usage.ru_maxrss) / 1024.0;  // kilobytes on Linux
    if (out.killedFor.empty() && WIFEXITED(status)) out.exitCode = WEXITSTATUS(status);
    return out;
}

std::string lastLine(const std::filesystem::path& log) {
    std::ifstream in(log);
    std::string line, last;
    while (std::getline(in, line))
        if (!line.empty()) last = line;
    if (last.size() > 200) last = last.substr(0, 200) + "...";
    return last;
}

std::filesystem::path selfExecutable() {
    std::error_code ec;
    std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (ec) throw Error("cannot find this program (/proc/self/exe): " + ec.message());
    return self;
}

bool onPath(const char* program) {
    return std::system((std::string("command -v ") + program + " >/dev/null 2>&1").c_str()) == 0;
}

std::filesystem::path defaultCache() {
    if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg) return std::filesystem::path(xdg) / "volscope/scaling";
    if (const char* home = std::getenv("HOME"); home && *home) return std::filesystem::path(home) / ".cache/volscope/scaling";
    return std::filesystem::temp_directory_path() / "volscope-scaling";
}

// The cached file for one size: named by the source's name and size in bytes (another source, another file) and the
// grid; written raw, so that reading it is what `read` measures and not gzip.
std::filesystem::path cachedVolume(const ScalingConfig& c, const std::filesystem::path& source, const glm::ivec3& dims) {
    return c.cache / (source.stem().string() + "-" + std::to_string(std::filesystem::file_size(source)) + "-" +
                      dimsText(dims) + ".nrrd");
}

// The scene bench/vtk_peer.py reads, for a volume of `geometry`: the TF, material and unit distance from a stand-in
// volume with the same spacing (Scene resolves a unit distance of 0 to the smallest spacing), the camera and
// geometry from the real one.
void writeVtkSceneFor(const VolumeGeometry& geometry, int size, const std::filesystem::path& file) {
    VolumeGeometry small = geometry;
    small.dims = {2, 2, 2};
    auto standIn = std::make_shared<const Volume>(small, std::vector<std::int16_t>(8, 0));
    const Preset preset = findPreset("ct-bone");
    const Scene scene(standIn, preset.transferFunction, preset.material);
    Camera camera = frameVolume(geometry);
    fitToVolume(camera, geometry, 1.0);
    writeVtkScene(scene, geometry, camera, size, file);
}

double parseJsonNumber(const nlohmann::json& j, const char* key) {
    return j.contains(key) && j[key].is_number() ? j[key].get<double>() : 0.0;
}

std::string formatMs(double ms) {
    char b[32];
    if (ms >= 1000.0) std::snprintf(b, sizeof b, "%.2f s", ms / 1000.0);
    else if (ms >= 10.0) std::snprintf(b, sizeof b, "%.0f ms", ms);
    else std::snprintf(b, sizeof b, "%.1f ms", ms);
    return b;
}

// Least-squares slope of log(cost) against log(x): the exponent p of cost ~ x^p. NaN with fewer than two points.
double fittedExponent(const std::vector<std::pair<double, double>>& points) {
    std::vector<std::pair<double, double>> logs;
    for (const auto& [x, y] : points)
        if (x > 0 && y > 0) logs.emplace_back(std::log(x), std::log(y));
    if (logs.size() < 2) return std::nan("");
    double mx = 0, my = 0;
    for (const auto& [x, y] : logs) mx += x, my += y;
    mx /= double(logs.size());
    my /= double(logs.size());
    double sxy = 0, sxx = 0;
    for (const auto& [x, y] : logs) sxy += (x - mx) * (y - my), sxx += (x - mx) * (x - mx);
    return sxx > 0 ? sxy / sxx : std::nan("");
}

struct Metric {
    const char* column;
    const char* title;
    double CellRow::*value;
};
const std::vector<Metric>& metrics() {
    static const std::vector<Metric> m = {
        {"read_ms", "read", &CellRow::readMs},
        {"preprocess_ms", "preprocessing", &CellRow::preprocessMs},
        {"first_frame_ms", "first frame", &CellRow::firstMs},
        {"steady_ms", "steady frame", &CellRow::steadyMs},
        {"tf_edit_ms", "TF edit", &CellRow::tfEditMs},
        {"camera_move_ms", "camera move", &CellRow::cameraMs},
        {"peak_rss_mib", "peak RSS", &CellRow::peakRssMib},
    };
    return m;
}

std::string csvQuoted(const std::string& s) {
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
}

void writeCsv(const std::vector<CellRow>& rows, const std::filesystem::path& path) {
    std::ofstream out(path);
    out << "sweep,renderer,volume,voxels,volume_mib,width,height,pixels,status";
    for (const Metric& m : metrics()) out << "," << m.column;
    out << ",steady_frames,wall_s,note\n";
    for (const CellRow& r : rows) {
        const std::int64_t voxels = voxelsOf(r.cell.dims);
        char mib[32];
        std::snprintf(mib, sizeof mib, "%.1f", double(voxels) * 2.0 / (1024.0 * 1024.0));
        out << r.cell.sweep << "," << r.cell.renderer << "," << dimsText(r.cell.dims) << "," << voxels << "," << mib
            << "," << r.cell.width << "," << r.cell.height << "," << std::int64_t{r.cell.width} * r.cell.height << ","
            << (r.ok ? "ok" : "skipped");
        char v[32];
        for (const Metric& m : metrics()) {
            std::snprintf(v, sizeof v, "%.4g", r.ok ? r.*m.value : 0.0);
            out << "," << (r.ok ? v : "");
        }
        std::snprintf(v, sizeof v, "%.2f", r.wallSeconds);
        out << "," << (r.ok ? std::to_string(r.steadyFrames) : "") << "," << v << "," << csvQuoted(r.note) << "\n";
    }
}

// The cells as the harness's records (harness.h), section "scaling": the steady frame is the median; the other
// costs are figures. Rewritten whole after every cell, as scaling.csv is.
void writeRecords(const std::vector<CellRow>& rows, const RunInfo& run, const std::filesystem::path& path) {
    std::ofstream out(path);
    for (const CellRow& r : rows) {
        Record x;
        x.program = "volscope-bench";
        x.section = "scaling";
        x.scene = "ct-bone " + dimsText(r.cell.dims);
        x.view = "front";
        x.renderer = r.cell.renderer;
        x.variant = r.cell.sweep;
        x.size = std::to_string(r.cell.width) + "x" + std::to_string(r.cell.height);
        if (r.cell.renderer == "fourier") x.mode = "average";
        x.frames = r.steadyFrames;
        x.medianMs = r.steadyMs;
        x.figures["voxels"] = double(voxelsOf(r.cell.dims));
        x.figures["wall_s"] = r.wallSeconds;
        if (r.ok)
            for (const Metric& m : metrics()) x.figures[m.column] = r.*m.value;
        x.notes = {{"status", r.ok ? "ok" : "skipped"}, {"note", r.note}};
        out << recordJson(x, run) << "\n";
    }
}

std::string exponentTable(const std::vector<CellRow>& rows, const std::vector<std::string>& renderers,
                          const std::string& sweep) {
    std::string md = "| renderer |";
    for (const Metric& m : metrics()) md += std::string(" ") + m.title + " |";
    md += "\n|---|";
    for (std::size_t i = 0; i < metrics().size(); ++i) md += "---|";
    md += "\n";
    for (const std::string& name : renderers) {
        std::string line = "| " + name + " |";
        bool any = false;
        for (const Metric& m : metrics()) {
            std::vector<std::pair<double, double>> points;
            for (const CellRow& r : rows)
                if (r.ok && r.cell.sweep == sweep && r.cell.renderer == name)
                    points.emplace_back(sweep == "voxels" ? double(voxelsOf(r.cell.dims))
                                                          : double(r.cell.width) * r.cell.height,
                                        r.*m.value);
            const double p = fittedExponent(points);
            char b[48];
            if (std::isnan(p)) {
                std::snprintf(b, sizeof b, " - |");
            } else {
                std::snprintf(b, sizeof b, " %.2f (%zu) |", p, points.size());
                any = true;
            }
            line += b;
        }
        if (any) md += line + "\n";
    }
    return md;
}

std::string markdown(const std::vector<CellRow>& rows, const ScalingConfig& c, double seconds,
                     const std::vector<std::string>& renderers, const std::string& machine) {
    std::string md = "Command: `" + c.commandLine + "`\n\n" + machine + "\n\n";
    char b[160];
    std::snprintf(b, sizeof b, "Whole run: %.1f min (cells only; the resampled volumes are made once and cached).\n\n",
                  seconds / 60.0);
    md += b;
    for (const std::string sweep : {"voxels", "pixels"}) {
        if (std::none_of(rows.begin(), rows.end(), [&](const CellRow& r) { return r.cell.sweep == sweep; })) continue;
        md += sweep == "voxels" ? "Against the volume (image " + std::to_string(c.imageSize) + "x" +
                                      std::to_string(c.imageSize) + "):\n\n"
                                : "Against the image (volume " + dimsText(c.pixelVolume) + "):\n\n";
        md += "| renderer | volume | MiB | image | read | preprocessing | first frame | steady frame | TF edit | camera "
              "move | peak RSS | note |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
        for (const CellRow& r : rows) {
            if (r.cell.sweep != sweep) continue;
            std::snprintf(b, sizeof b, "| %s | %s | %.0f | %dx%d |", r.cell.renderer.c_str(), dimsText(r.cell.dims).c_str(),
                          double(voxelsOf(r.cell.dims)) * 2.0 / (1024.0 * 1024.0), r.cell.width, r.cell.height);
            md += b;
            if (r.ok) {
                for (double ms : {r.readMs, r.preprocessMs, r.firstMs, r.steadyMs, r.tfEditMs, r.cameraMs})
                    md += " " + formatMs(ms) + " |";
                std::snprintf(b, sizeof b, " %.0f MiB | |\n", r.peakRssMib);
                md += b;
            } else {
                md += " | | | | | | | skipped: " + r.note + " |\n";
            }
        }
        md += "\nFitted exponent p of cost ~ " + std::string(sweep == "voxels" ? "voxels" : "pixels") +
              "^p (least squares on log-log; in brackets the sizes it was fitted on):\n\n" +
              exponentTable(rows, renderers, sweep) + "\n";
    }
    return md;
}

glm::ivec3 parseDims(const std::string& text, const char* option) {
    glm::ivec3 d{0};
    char x1 = 0, x2 = 0;
    std::istringstream in(text);
    if (!(in >> d.x >> x1 >> d.y >> x2 >> d.z) || x1 != 'x' || x2 != 'x' || in.peek() != EOF ||
        glm::any(glm::lessThan(d, glm::ivec3(2))) || glm::any(glm::greaterThan(d, glm::ivec3(kMaxDimension))) ||
        voxelsOf(d) > kMaxVoxelCount)
        throw UsageError(std::string(option) + ": '" + text + "' is not NXxNYxNZ with each axis 2.." +
                         std::to_string(kMaxDimension) + " (e.g. 512x512x216)");
    return d;
}

}  // namespace

std::vector<glm::ivec3> defaultScalingSizes() {
    return {{128, 128, 128}, {256, 256, 108}, {512, 512, 216}, {512, 512, 512}, {512, 512, 864}, {1024, 1024, 432}};
}
std::vector<std::string> scalingRenderers() { return {"raymarch", "slice", "shearwarp", "splat", "fourier", "reference"}; }
std::vector<int> defaultPixelSizes() { return {256, 512, 768, 1024}; }

std::string runScaling(const ScalingConfig& config) {
    ScalingConfig c = config;
    if (c.sizes.empty()) throw UsageError("--sizes needs at least one NXxNYxNZ");
    if (c.imageSize < 16 || c.imageSize > 4096) throw UsageError("--size must be 16..4096 pixels");
    for (int p : c.pixelSizes)
        if (p < 16 || p > 4096) throw UsageError("--pixel-sizes must be 16..4096 pixels each");
    if (!(c.budgetSeconds > 0)) throw UsageError("--budget must be > 0 seconds");
    if (!(c.maxMinutes > 0)) throw UsageError("--max-minutes must be > 0");
    if (!(c.maxRssMib > 0)) throw UsageError("--max-rss must be > 0 MiB");
    const std::vector<std::string> known = scalingRenderers();
    for (const std::string& r : c.renderers)
        if (std::find(known.begin(), known.end(), r) == known.end())
            throw UsageError("--renderers: unknown renderer '" + r + "' (raymarch, slice, shearwarp, splat, fourier, "
                             "reference)");
    if (c.renderers.empty()) c.renderers = known;
    if (c.ctPath.empty()) c.ctPath = defaultCtPath();
    if (c.ctPath.empty() || !std::filesystem::exists(c.ctPath))
        throw UsageError("no CT head" + (c.ctPath.empty() ? std::string() : " at " + c.ctPath.string()) +
                         ": scripts/fetch-data.sh fetches it, or --ct PATH names a volume");
    if (c.cache.empty()) c.cache = defaultCache();
    std::filesystem::create_directories(c.cache);
    std::filesystem::create_directories(c.output / "cells");

    // The volumes, made once: the source read only when one is missing.
    std::vector<glm::ivec3> volumes = c.sizes;
    if (!c.pixelSizes.empty() && std::find(volumes.begin(), volumes.end(), c.pixelVolume) == volumes.end())
        volumes.push_back(c.pixelVolume);
    std::optional<Volume> source;
    std::map<std::string, VolumeGeometry> geometries;
    for (const glm::ivec3& d : volumes) {
        const std::filesystem::path file = cachedVolume(c, c.ctPath, d);
        if (!source) source = readVolume(c.ctPath);
        geometries[dimsText(d)] = resampledGeometry(source->geometry(), d);
        if (std::filesystem::exists(file)) continue;
        std::fprintf(stderr, "volscope bench --scaling: making %s\n", file.c_str());
        const auto start = Clock::now();
        writeNrrd(resampleTrilinear(*source, d), file, false);
        std::fprintf(stderr, "volscope bench --scaling: made it in %.1f s\n", msSince(start) / 1000.0);
    }
    source.reset();

    std::vector<Cell> cells;
    std::vector<std::string> rowNames = c.renderers;
    const bool vtk = c.peers && onPath("xvfb-run") &&
                     std::system("/usr/bin/python3 -c 'import vtkmodules.vtkRenderingVolumeOpenGL2' >/dev/null 2>&1") == 0;
    std::vector<std::string> messages;
    if (c.peers && !vtk)
        messages.push_back("VTK peers skipped: they need xvfb-run and python3-vtk9 (apt-get install xvfb python3-vtk9)");
    if (vtk) rowNames.insert(rowNames.end(), {"vtk-gpu", "vtk-fixedpoint"});
    for (const glm::ivec3& d : c.sizes)
        for (const std::string& r : rowNames) cells.push_back({"voxels", r, d, c.imageSize, c.imageSize});
    for (int p : c.pixelSizes)
        for (const std::string& r : c.renderers) cells.push_back({"pixels", r, c.pixelVolume, p, p});

    const std::filesystem::path self = selfExecutable();
    const std::filesystem::path vtkScript = std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "bench/vtk_peer.py";
    std::vector<CellRow> rows;
    const RunInfo run = currentRun(c.commandLine);
    std::string glRenderer;
    const auto runStart = Clock::now();
    for (std::size_t n = 0; n < cells.size(); ++n) {
        const Cell& cell = cells[n];
        CellRow row;
        row.cell = cell;
        const std::filesystem::path file = cachedVolume(c, c.ctPath, cell.dims);
        const std::string id = cell.sweep + "-" + cell.renderer + "-" + dimsText(cell.dims) + "-" +
                               std::to_string(cell.width);
        const std::filesystem::path result = c.output / "cells" / (id + ".json"), log = c.output / "cells" / (id + ".log");
        std::filesystem::remove(result);

        // The same cell measured in the other sweep (the image sweep's volume at the volume sweep's image size); one
        // skipped there is tried again here, where the smaller cells it is predicted from are others.
        const CellRow* same = nullptr;
        for (const CellRow& r : rows)
            if (r.ok && r.cell.renderer == cell.renderer && r.cell.dims == cell.dims && r.cell.width == cell.width &&
                r.cell.height == cell.height)
                same = &r;
        // The last two smaller cells of this renderer in this sweep, to predict this one from: its wall time times
        // the growth of the size to the power the two measured (0..2; 1 from one cell alone), so that an
        // image-bound renderer is not refused a larger volume for a linear growth it does not have.
        const CellRow *smaller = nullptr, *smallest = nullptr;
        for (const CellRow& r : rows)
            if (r.cell.sweep == cell.sweep && r.cell.renderer == cell.renderer) {
                smallest = smaller;
                smaller = &r;
            }
        auto sizeOf = [&](const Cell& x) {
            return cell.sweep == "voxels" ? double(voxelsOf(x.dims)) : double(x.width) * x.height;
        };
        double exponent = 1.0;
        if (smaller && smallest && smaller->ok && smallest->ok && sizeOf(smaller->cell) > sizeOf(smallest->cell))
            exponent = std::clamp(std::log(smaller->wallSeconds / smallest->wallSeconds) /
                                      std::log(sizeOf(smaller->cell) / sizeOf(smallest->cell)),
                                  0.0, 2.0);
        const double growth = smaller ? std::pow(sizeOf(cell) / sizeOf(smaller->cell), exponent) : 1.0;
        char reason[256] = "";
        if (same) {
            row = *same;
            row.cell = cell;
        } else if (msSince(runStart) / 60000.0 > c.maxMinutes) {
            std::snprintf(reason, sizeof reason, "the run's %.0f min (--max-minutes) were spent", c.maxMinutes);
        } else if (smaller && smaller->overBudget) {
            std::snprintf(reason, sizeof reason, "a smaller size was over the %.0f s budget", c.budgetSeconds);
            row.overBudget = true;
        } else if (smaller && smaller->ok && smaller->wallSeconds * growth > c.budgetSeconds) {
            std::snprintf(reason, sizeof reason, "predicted %.0f s from the smaller size (%.1f s x %.2g), over the "
                          "%.0f s budget", smaller->wallSeconds * growth, smaller->wallSeconds, growth, c.budgetSeconds);
            row.overBudget = true;
        } else {
            std::vector<std::string> argv;
            if (cell.renderer.rfind("vtk-", 0) == 0) {
                const std::filesystem::path dir = c.output / "cells" / id;
                std::filesystem::create_directories(dir);
                writeVtkSceneFor(geometries.at(dimsText(cell.dims)), cell.width, dir / "scene.txt");
                const std::uintmax_t header = std::filesystem::file_size(file) - std::uintmax_t(voxelsOf(cell.dims)) * 2;
                argv = {"xvfb-run", "-a", "-s", "-screen 0 1280x1024x24", "/usr/bin/python3", vtkScript.string(),
                        dir.string(), std::to_string(kSteadyFrames), (dir / "vtk.png").string(), "--mapper",
                        cell.renderer.substr(4), "--json", result.string(), "--volume", file.string(),
                        "--header-bytes", std::to_string(header), "--latency", "--tf-shift",
                        std::to_string(kTfEditShiftHu), "--azimuth", std::to_string(kCameraMoveDegrees)};
            } else {
                argv = {self.string(), "--scaling", "--x-cell", file.string(), "--x-renderer", cell.renderer,
                        "--x-image", std::to_string(cell.width) + "x" + std::to_string(cell.height), "--x-result",
                        result.string(), "--gl", std::string(gl::glBackendName(c.gl))};
            }
            const ChildOutcome o = runChild(argv, log, c.budgetSeconds, c.maxRssMib);
            row.wallSeconds = o.wallSeconds;
            row.peakRssMib = o.peakRssMib;
            if (o.killedFor == "time") {
                std::snprintf(reason, sizeof reason, "stopped at the %.0f s budget", c.budgetSeconds);
                row.overBudget = true;
            } else if (o.killedFor == "memory") {
                std::snprintf(reason, sizeof reason, "stopped at the %.0f MiB memory budget (--max-rss)", c.maxRssMib);
                row.overBudget = true;
            } else if (o.exitCode != 0 || !std::filesystem::exists(result)) {
                std::snprintf(reason, sizeof reason, "refused (exit %d): %s", o.exitCode, lastLine(log).c_str());
            } else {
                nlohmann::json j;
                std::ifstream(result) >> j;
                row.ok = true;
                row.readMs = parseJsonNumber(j, "read_ms");
                row.preprocessMs = parseJsonNumber(j, "preprocess_ms");
                row.firstMs = parseJsonNumber(j, "first_frame_ms");
                row.steadyMs = parseJsonNumber(j, "steady_ms");
                row.steadyFrames = int(parseJsonNumber(j, "steady_frames"));
                row.tfEditMs = parseJsonNumber(j, "tf_edit_ms");
                row.cameraMs = parseJsonNumber(j, "camera_move_ms");
                row.note = j.value("renderer", std::string());
                if (cell.renderer.rfind("vtk-", 0) == 0)
                    row.note = "VTK " + j.value("vtk", std::string()) + " " + j.value("mapper", std::string()) + ", " +
                               j.value("gl_renderer", std::string());
                else if (row.note.find("OpenGL") != std::string::npos && glRenderer.empty())
                    glRenderer = row.note;
            }
        }
        if (!row.ok && row.note.empty()) row.note = reason;
        rows.push_back(row);
        std::fprintf(stderr, "volscope bench --scaling: [%zu/%zu] %s %s at %dx%d: %s\n", n + 1, cells.size(),
                     cell.renderer.c_str(), dimsText(cell.dims).c_str(), cell.width, cell.height,
                     row.ok ? (std::to_string(int(std::lround(row.wallSeconds))) + " s, first frame " +
                               formatMs(row.firstMs) + ", steady " + formatMs(row.steadyMs))
                                  .c_str()
                            : ("skipped: " + row.note).c_str());
        writeCsv(rows, c.output / "scaling.csv");  // so far: an interrupted run keeps its cells
        writeRecords(rows, run, c.output / "scaling.jsonl");
    }
    const double seconds = msSince(runStart) / 1000.0;

    std::string machine = "Machine: " + std::to_string(std::thread::hardware_concurrency()) + " hardware threads";
    if (std::ifstream load("/proc/loadavg"); load) {
        double l = 0;
        load >> l;
        char b[64];
        std::snprintf(b, sizeof b, ", 1-minute load %.1f at the end", l);
        machine += b;
    }
    machine += "; GL: " + (glRenderer.empty() ? std::string("none reported") : glRenderer) + ".";
    for (const std::string& m : messages) machine += "\n" + m + ".";
    const std::string md = markdown(rows, c, seconds, rowNames, machine);
    std::ofstream(c.output / "scaling.md") << md;
    if (c.plot) {
        const std::string command = "/usr/bin/python3 '" +
                                    (std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "scripts/bench_plot.py").string() +
                                    "' --scaling '" + (c.output / "scaling.csv").string() + "' '" +
                                    (c.output / "scaling.png").string() + "'";
        if (std::system(command.c_str()) != 0)
            std::fprintf(stderr, "volscope bench --scaling: no plot (scripts/bench_plot.py needs python3-matplotlib)\n");
    }
    return md;
}

std::string sectionOf(int argc, char** argv) {
    std::string section = "sweeps";
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--scaling") section = "scaling";
        else if (a == "--section" && i + 1 < argc) section = argv[i + 1];
        else if (a.rfind("--section=", 0) == 0) section = a.substr(10);
    }
    return section;
}

int scalingMain(int argc, char** argv) {
    CLI::App app{"volscope bench --scaling: each renderer's read, preprocessing, first and steady frame, TF-edit and "
                 "camera-move latency and peak RSS against the volume's size and the image's, with the fitted "
                 "exponents; CSV, Markdown and a log-log plot"};
    app.name("volscope bench --scaling");
    ScalingConfig c;
    bool scaling = false;
    std::string sizes, renderers, pixelSizes, pixelVolume, gl = "auto";
    CellArgs cell;
    std::string cellImage;
    std::string sizeList;
    for (const glm::ivec3& d : defaultScalingSizes()) sizeList += (sizeList.empty() ? "" : ",") + dimsText(d);
    std::string section;
    app.add_flag("--scaling", scaling, "The scaling benchmark (this; the same as --section scaling)");
    app.add_option("--section", section, "scaling (this)");
    app.add_option("--sizes", sizes, "Comma-separated volume sizes NXxNYxNZ, smallest first (default " + sizeList + ")");
    app.add_option("--renderers", renderers, "Comma-separated renderers (default raymarch,slice,shearwarp,splat,fourier,"
                                             "reference)");
    app.add_option("--size", c.imageSize, "Image size of the volume sweep, square")->capture_default_str();
    app.add_option("--pixel-sizes", pixelSizes, "Comma-separated image sizes of the image sweep, or none (default "
                                                "256,512,768,1024)");
    app.add_option("--pixel-volume", pixelVolume, "The image sweep's volume (default 512x512x216)");
    app.add_option("--budget", c.budgetSeconds, "Seconds a cell may take; one predicted over it from a smaller size is "
                                                "not started")->capture_default_str();
    app.add_option("--max-minutes", c.maxMinutes, "Minutes the whole run may take; later cells are skipped")
        ->capture_default_str();
    app.add_option("--max-rss", c.maxRssMib, "MiB a cell's processes may hold; a cell over it is stopped")
        ->capture_default_str();
    app.add_flag("--peers,!--no-peers", c.peers, "Also VTK 9.1's GPU and fixed-point mappers (python3-vtk9 under "
                                                 "xvfb-run), skipped with a message where missing; default on");
    app.add_flag("--plot,!--no-plot", c.plot, "Make scaling.png with scripts/bench_plot.py --scaling; default on");
    app.add_option("--ct", c.ctPath, "The source volume (default: data/Cranium.inv3, or Debian's invesalius-examples "
                                     "copy)");
    app.add_option("--cache", c.cache, "Folder of the resampled volumes (default ~/.cache/volscope/scaling)");
    app.add_option("--output,-o", c.output, "Output folder")->capture_default_str();
    app.add_option("--gl", gl, "OpenGL context for the GL renderers: auto, egl or osmesa")->capture_default_str();
    // One cell, run by the parent in a child process (internal: no group, not in --help).
    app.add_option("--x-cell", cell.volume)->group("");
    app.add_option("--x-renderer", cell.renderer)->group("");
    app.add_option("--x-image", cellImage)->group("");
    app.add_option("--x-result", cell.result)->group("");
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : static_cast<int>(ExitCode::Usage);
    }
    return reportErrors([&] {
        const auto backend = gl::parseGlBackend(gl);
        if (!backend) throw UsageError("--gl must be auto, egl or osmesa, got '" + gl + "'");
        if (!cell.volume.empty()) {
            if (std::sscanf(cellImage.c_str(), "%dx%d", &cell.width, &cell.height) != 2)
                throw UsageError("--x-image must be WxH");
            runCell(cell, *backend);
            return 0;
        }
        c.gl = *backend;
        for (const std::string& s : splitList(sizes, "--sizes")) c.sizes.push_back(parseDims(s, "--sizes"));
        if (c.sizes.empty()) c.sizes = defaultScalingSizes();
        c.renderers = splitList(renderers, "--renderers");
        if (pixelSizes == "none") {
            c.pixelSizes.clear();
        } else if (pixelSizes.empty()) {
            c.pixelSizes = defaultPixelSizes();
        } else {
            for (const std::string& p : splitList(pixelSizes, "--pixel-sizes")) {
                char* end = nullptr;
                const long v = std::strtol(p.c_str(), &end, 10);
                if (end == p.c_str() || *end) throw UsageError("--pixel-sizes: '" + p + "' is not a whole number");
                c.pixelSizes.push_back(int(v));
            }
        }
        if (!pixelVolume.empty()) c.pixelVolume = parseDims(pixelVolume, "--pixel-volume");
        c.commandLine = commandLine("volscope bench", argc, argv);
        const std::string md = runScaling(c);
        std::fputs(md.c_str(), stdout);
        std::printf("\nwrote %s/{scaling.csv,scaling.jsonl,scaling.md%s,cells/}\n", c.output.string().c_str(),
                    c.plot ? ",scaling.png" : "");
        return 0;
    });
}

}  // namespace volscope::bench
