#include "cli/commands.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/camera.h"
#include "core/error.h"
#include "core/generators.h"
#include "core/legend.h"
#include "core/orientation_marker.h"
#include "core/resample.h"
#include "io/atomic_write.h"
#include "io/dicom.h"
#include "io/image_io.h"
#include "io/nrrd_writer.h"
#include "io/progress_bar.h"
#include "io/preset_io.h"
#include "io/session_io.h"
#include "io/session_scene.h"

namespace volscope::cli {

using nlohmann::json;

namespace {

std::string vec3String(const glm::dvec3& v) {
    char buffer[128];
    std::snprintf(buffer, sizeof buffer, "%g x %g x %g", v.x, v.y, v.z);
    return buffer;
}

glm::dvec3 parseColor(const std::string& text) {
    glm::dvec3 c;
    char comma1 = 0, comma2 = 0;
    std::istringstream in(text);
    if (!(in >> c.r >> comma1 >> c.g >> comma2 >> c.b) || comma1 != ',' || comma2 != ',' || !in.eof() ||
        glm::any(glm::lessThan(c, glm::dvec3(0.0))) || glm::any(glm::greaterThan(c, glm::dvec3(1.0))))
        throw UsageError("--background must be r,g,b with each in [0, 1], got '" + text + "'");
    return c;
}

// --light-direction: three finite numbers, not all zero (a direction to normalise).
glm::dvec3 parseLightDirection(const std::string& text) {
    glm::dvec3 d;
    char comma1 = 0, comma2 = 0;
    std::istringstream in(text);
    if (!(in >> d.x >> comma1 >> d.y >> comma2 >> d.z) || comma1 != ',' || comma2 != ',' || !in.eof() ||
        !std::isfinite(d.x) || !std::isfinite(d.y) || !std::isfinite(d.z) || !(glm::length(d) > 0.0) ||
        !std::isfinite(glm::length(d)))
        throw UsageError("--light-direction must be x,y,z: three finite numbers, not all 0 (patient LPS, toward the "
                         "light), got '" + text + "'");
    return glm::normalize(d);
}

double elapsedMs(std::chrono::steady_clock::time_point since) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

namespace {

// CLI11 takes "nan" and "inf" as numbers: a camera value must be finite.
const CLI::Validator kFinite(
    [](std::string& text) {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v))
            return "must be a finite number, got '" + text + "'";
        return std::string();
    },
    "FINITE");

}  // namespace

namespace {

std::vector<double> commaNumbers(const std::string& text, const char* option) {
    std::vector<double> out;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        try {
            std::size_t used = 0;
            out.push_back(std::stod(item, &used));
            if (used != item.size()) throw std::invalid_argument(item);
        } catch (const std::exception&) {
            throw UsageError(std::string(option) + " must be three comma-separated numbers, got '" + text + "'");
        }
    }
    if (out.size() != 3) throw UsageError(std::string(option) + " must be three comma-separated numbers, got '" + text + "'");
    return out;
}

}  // namespace

void VolumeInputOptions::add(CLI::App& app) {
    app.add_option("--raw-dims", dims, "Headerless raw input: dimensions X,Y,Z");
    app.add_option("--raw-type", type, "Headerless raw input: uint8, int16, uint16 or float32");
    app.add_option("--raw-spacing", spacing, "Headerless raw input: spacing in mm, X,Y,Z")->capture_default_str();
    app.add_option("--raw-offset", offset, "Headerless raw input: bytes to skip")->capture_default_str();
    app.add_flag("--raw-big-endian", bigEndian, "Headerless raw input is big-endian");
    app.add_option("--replace-nonfinite", replaceNonFinite,
                   "Load NaN/Inf voxels replaced by this value (they are refused otherwise)");
    app.add_option("--series", series, "A folder of DICOM files: the SeriesInstanceUID to read (default: the largest)");
}

ReadOptions VolumeInputOptions::toReadOptions() const {
    ReadOptions r;
    r.replaceNonFinite = replaceNonFinite;
    r.dicomSeries = series;
    if (dims.empty() && type.empty()) return r;
    if (dims.empty() || type.empty()) throw UsageError("headerless raw input needs both --raw-dims and --raw-type");
    RawLayout raw;
    const auto d = commaNumbers(dims, "--raw-dims");
    for (int a = 0; a < 3; ++a) {
        if (d[a] < 1 || d[a] > kMaxDimension || d[a] != std::floor(d[a]))
            throw UsageError("--raw-dims must be whole numbers 1.." + std::to_string(kMaxDimension));
        raw.dims[a] = static_cast<int>(d[a]);
    }
    const auto t = parseScalarType(type);
    if (!t) throw UsageError("--raw-type must be uint8, int16, uint16 or float32, got '" + type + "'");
    raw.type = *t;
    const auto s = commaNumbers(spacing, "--raw-spacing");
    raw.spacing = {s[0], s[1], s[2]};
    raw.endian = bigEndian ? Endian::Big : Endian::Little;
    raw.headerOffset = offset;
    r.raw = raw;
    return r;
}

void addSceneOptions(CLI::App& command, RenderOptions& o, std::string& gl) {
    command.add_option("--preset", o.preset, "Bundled transfer-function preset (see `volscope presets`); default ct-bone");
    command.add_option("--tf", o.tfFile, "Transfer-function file: volscope JSON or a 3D Slicer presets.xml");
    command.add_option("--tf-name", o.tfName, "Which preset of a Slicer presets.xml (e.g. CT-Bone)");
    command.add_option("--renderer", o.renderer, "auto (the GL ray-marcher where GL works, else reference), raymarch, slice (view-aligned 3D-texture slicing), shearwarp, splat, fourier or reference");
    command.add_option("--azimuth", o.azimuth, "Degrees about the superior axis; 90 views from the patient's left (default 0: anterior)")->check(kFinite);
    command.add_option("--elevation", o.elevation, "Degrees toward superior (default 0)")->check(kFinite);
    command.add_option("--roll", o.roll, "Degrees about the view axis (default 0)")->check(kFinite);
    command.add_option("--zoom", o.zoom, "Magnification (default 1: the whole volume fits)")->check(kFinite);
    command.add_option("--projection", o.projection, "ortho or perspective (default ortho)");
    command.add_option("--background", o.background, "Background colour r,g,b in [0,1] (default 0,0,0)");
    command.add_option("--light-direction", o.lightDirection,
                       "A white directional light in place of the headlight: x,y,z toward the light in patient LPS "
                       "(e.g. 1,-1,1 from the patient's upper left front; default: a headlight)");
    // The render options, from their one table (render/render_options.h).
    for (const RenderOption& option : renderOptions()) {
        const std::string help = option.help + ". " + describeOption(option);
        const std::string group = option.experimental ? "Experimental (unstable)" : "Render options";
        if (option.type == OptionType::Flag) {
            const std::string names = option.flagName() + ",!--" + std::string(option.experimental ? "x-no-" : "no-") +
                                      option.name;
            // Called only when given, with the count CLI11 sums: +1 for each --NAME, -1 for each --no-NAME.
            std::optional<bool>& given = o.renderFlags[option.name];
            command.add_flag_function(names, [&given](std::int64_t count) { given = count > 0; }, help)->group(group);
        } else if (option.type == OptionType::Planes) {
            command.add_option(option.flagName(), o.renderLists[option.name], help)
                ->group(group)
                ->type_name("X,Y,Z,NX,NY,NZ")
                ->delimiter(';');
        } else {
            const char* type = option.type == OptionType::Real      ? "NUMBER"
                               : option.type == OptionType::Integer ? "INT"
                               : option.type == OptionType::Size    ? "WxH"
                                                                    : "NAME";
            command.add_option(option.flagName(), o.renderValues[option.name], help)->group(group)->type_name(type);
        }
    }
    command.add_option("--session", o.session, "Read volume, TF, camera and settings from a session file; options given override it");
    command.add_option("--gl", gl, "OpenGL context: auto, egl or osmesa")->capture_default_str();
    command.add_flag("--verbose,-v", o.verbose, "Say which renderer and GL context were used");
}

void applyRenderOptions(const RenderOptions& o, RenderConfig& config) {
    for (const RenderOption& option : renderOptions()) {
        if (option.type == OptionType::Flag) {
            if (auto it = o.renderFlags.find(option.name); it != o.renderFlags.end() && it->second)
                option.set(config, *it->second);
        } else if (auto it = o.renderValues.find(option.name); it != o.renderValues.end() && it->second) {
            setOption(config, option, *it->second);
        } else if (auto list = o.renderLists.find(option.name); list != o.renderLists.end() && !list->second.empty()) {
            std::string joined;
            for (const std::string& one : list->second) joined += (joined.empty() ? "" : ";") + one;
            setOption(config, option, joined);
        }
    }
}

Volume readVolumeShowingProgress(const std::filesystem::path& path, ReadOptions options) {
    ProgressBar bar("reading " + path.filename().string());
    options.progress = bar.callback();
    return readVolume(path, options);
}

void runInfo(const InfoOptions& o) {
    // A folder of DICOM files: its series first (the one read is the largest, or --series).
    std::vector<DicomSeriesInfo> series;
    if (std::filesystem::is_directory(o.input.path)) series = listDicomSeries(o.input.path);
    if (!o.json)
        for (const DicomSeriesInfo& s : series)
            std::cout << "series:      " << (s.uid.empty() ? "(no SeriesInstanceUID)" : s.uid) << "  "
                      << (s.modality.empty() ? "-" : s.modality) << "  " << s.sliceCount << " slices  " << s.columns
                      << " x " << s.rows << "  " << s.description << "\n";
    const Volume v = readVolumeShowingProgress(o.input.path, o.input.read);
    const VolumeGeometry& g = v.geometry();
    const ValueRange r = v.range();
    if (o.json) {
        json j = {{"file", o.input.path.string()},
                  {"dims", {g.dims.x, g.dims.y, g.dims.z}},
                  {"type", std::string(scalarTypeName(v.scalarType()))},
                  {"spacing", {g.spacing.x, g.spacing.y, g.spacing.z}},
                  {"origin", {g.origin.x, g.origin.y, g.origin.z}},
                  {"range", {r.min, r.max}},
                  {"modality", v.modality},
                  {"description", v.description},
                  {"notes", v.notes}};
        json d = json::array();
        for (int c = 0; c < 3; ++c) d.push_back({g.direction[c].x, g.direction[c].y, g.direction[c].z});
        j["direction"] = d;
        if (!series.empty()) {
            json list = json::array();
            for (const DicomSeriesInfo& s : series)
                list.push_back({{"uid", s.uid},
                                {"description", s.description},
                                {"modality", s.modality},
                                {"slices", s.sliceCount},
                                {"rows", s.rows},
                                {"columns", s.columns}});
            j["series"] = list;
        }
        std::cout << j.dump() << "\n";
        return;
    }
    std::cout << "file:        " << o.input.path.string() << "\n"
              << "dimensions:  " << g.dims.x << " x " << g.dims.y << " x " << g.dims.z << "\n"
              << "type:        " << scalarTypeName(v.scalarType()) << "\n"
              << "spacing:     " << vec3String(g.spacing) << " mm\n"
              << "extent:      " << vec3String(glm::dvec3(g.dims) * g.spacing) << " mm\n"
              << "origin:      " << vec3String(g.origin) << " mm (LPS)\n"
              << "direction:   i " << vec3String(g.direction[0]) << ", j " << vec3String(g.direction[1]) << ", k "
              << vec3String(g.direction[2]) << "\n"
              << "range:       " << r.min << " .. " << r.max << "\n";
    if (v.valueMapping().slope != 1.0 || v.valueMapping().intercept != 0.0)
        std::cout << "rescale:     value = " << v.valueMapping().slope << " * stored + " << v.valueMapping().intercept
                  << "\n";
    if (!v.modality.empty()) std::cout << "modality:    " << v.modality << "\n";
    if (!v.description.empty()) std::cout << "description: " << v.description << "\n";
    for (const std::string& note : v.notes) std::cout << "note:        " << note << "\n";
}

glm::ivec3 parseVolumeSize(const std::string& text, const std::string& option) {
    const std::string problem = option + " must be NXxNYxNZ, three whole numbers 1.." + std::to_string(kMaxDimension) +
                                " (e.g. 512x512x216), got '" + text + "'";
    glm::ivec3 dims{0};
    std::size_t at = 0;
    for (int a = 0; a < 3; ++a) {
        std::size_t end = at;
        while (end < text.size() && text[end] >= '0' && text[end] <= '9') ++end;
        if (end == at || end - at > 6) throw UsageError(problem);
        dims[a] = std::stoi(text.substr(at, end - at));
        if (dims[a] < 1 || dims[a] > kMaxDimension) throw UsageError(problem);
        if (a < 2 && (end >= text.size() || text[end] != 'x')) throw UsageError(problem);
        at = end + 1;
    }
    if (at != text.size() + 1) throw UsageError(problem);
    if (std::int64_t{dims.x} * dims.y * dims.z > kMaxVoxelCount)
        throw UsageError(option + " " + text + " is over the " + std::to_string(kMaxVoxelCount) +
                         " voxels volscope accepts");
    return dims;
}

void runConvert(const ConvertOptions& o) {
    const std::optional<glm::ivec3> size =
        o.resample.empty() ? std::nullopt : std::optional(parseVolumeSize(o.resample, "--resample"));
    const std::string ext = o.output.extension().string();
    if (ext != ".nrrd") throw UsageError(o.output.string() + ": volscope writes NRRD only (use a .nrrd name)");
    const Volume v = readVolumeShowingProgress(o.input.path, o.input.read);
    if (size) {  // the resampled copy must fit beside the volume, as a read one must
        const std::string problem = validateMemory(resampledGeometry(v.geometry(), *size), v.scalarType());
        if (!problem.empty()) throw FileError(o.output, "--resample " + o.resample + ": " + problem);
    }
    writeNrrd(size ? resampleTrilinear(v, *size) : v, o.output, !o.rawEncoding);
}

void runGenerate(const GenerateOptions& o) {
    auto sized = [&](int fallback) { return o.size > 0 ? o.size : fallback; };
    if (o.size < 0 || o.size > 1024) throw UsageError("--size must be 1..1024");
    const std::string& k = o.kind;
    std::optional<Volume> v;
    if (k == "marschner-lobb") v = makeMarschnerLobb(std::max(2, sized(41)));
    else if (k == "shepp-logan") v = makeSheppLogan(std::max(2, sized(128)));
    else if (k == "box") v = makeBox(sized(32));
    else if (k == "ball") v = makeBall(sized(64));
    else throw UsageError("unknown volume '" + k + "' (marschner-lobb, shepp-logan, box, ball)");
    if (o.output.extension() != ".nrrd") throw UsageError(o.output.string() + ": use a .nrrd name");
    writeNrrd(*v, o.output, true);
}

Session prepareSession(const RenderOptions& o, const std::string& command) {
    Session session;
    if (o.session) session = readSession(*o.session);
    if (!o.input.path.empty()) session.volumePath = o.input.path;
    if (session.volumePath.empty()) throw UsageError(command + " needs a volume FILE (or a --session that names one)");
    if (o.renderer) session.renderer = *o.renderer;
    if (session.renderer.empty()) session.renderer = "auto";

    // The transfer function: --tf, then --preset, then the session's, then ct-bone.
    if (o.tfFile) session.preset = readPresetFile(*o.tfFile, o.tfName);
    else if (o.preset) session.preset = findPreset(*o.preset);
    else if (!session.preset) session.preset = findPreset("ct-bone");

    applyRenderOptions(o, session.render);
    session.render.settings.verbose = o.verbose;
    if (o.background) session.background = parseColor(*o.background);
    if (o.lightDirection) session.lights = {Light{parseLightDirection(*o.lightDirection), glm::dvec3(1.0), false}};
    if (o.projection && *o.projection != "ortho" && *o.projection != "perspective")
        throw UsageError("--projection must be ortho or perspective, got '" + *o.projection + "'");
    if (o.zoom && !(*o.zoom > 0))
        throw UsageError("--zoom must be a finite number > 0, got " + std::to_string(*o.zoom));
    if (!o.output.empty()) checkWritableDestination(o.output);
    return session;
}

Camera frameCamera(const RenderOptions& o, Session& session, const VolumeGeometry& geometry) {
    const RenderSettings& settings = session.render.settings;
    checkSampleCount(settings, geometry);
    Camera camera = session.camera ? *session.camera : frameVolume(geometry);
    if (o.projection) {
        const Projection p = *o.projection == "perspective" ? Projection::Perspective : Projection::Orthographic;
        if (!session.camera) camera = frameVolume(geometry, p);
        camera.projection = p;
    }
    if (o.azimuth) camera.azimuthDegrees = *o.azimuth;
    if (o.elevation) camera.elevationDegrees = *o.elevation;
    if (o.roll) camera.rollDegrees = *o.roll;
    if (o.zoom) camera.zoom = *o.zoom;
    // A session's camera is kept as saved; a new one is fitted to the volume as this view sees it.
    if (!session.camera) fitToVolume(camera, geometry, double(settings.width) / settings.height);
    session.camera = camera;
    return camera;
}

PreparedScene prepareScene(const RenderOptions& o, const std::string& command) {
    Session session = prepareSession(o, command);
    const auto readStart = std::chrono::steady_clock::now();
    auto volume = std::make_shared<const Volume>(readVolumeShowingProgress(session.volumePath, o.input.read));
    const double readMs = elapsedMs(readStart);
    const Camera camera = frameCamera(o, session, volume->geometry());
    return {std::move(session), std::move(volume), camera, readMs};
}

namespace {

// --shadows needs a renderer that draws them; other modes and unshaded TFs have no light to shadow.
void checkShadows(const RenderSettings& settings, const Scene& scene, std::string_view renderer) {
    if (settings.lighting.translucency > 0.0) {
        const RenderOption& translucency = *findRenderOption("translucency");
        if (!translucency.appliesTo(renderer))
            throw UsageError("--translucency is drawn by the " + translucency.renderers + " renderers, not by " +
                             std::string(renderer));
        if (!settings.shadows)
            std::fprintf(stderr, "volscope: note: --translucency is ignored without --shadows (it travels with the "
                                 "shadows' light)\n");
    }
    if (!settings.shadows) return;
    const RenderOption& shadows = *findRenderOption("shadows");
    if (!shadows.appliesTo(renderer))
        throw UsageError("--shadows is drawn by the " + shadows.renderers + " renderers, not by " +
                         std::string(renderer));
    if (settings.mode != CompositeMode::Composite)
        std::fprintf(stderr, "volscope: note: --shadows is ignored in %s mode (composite mode only)\n",
                     compositeModeName(settings.mode).c_str());
    else if (!scene.material.shade)
        std::fprintf(stderr, "volscope: note: --shadows is ignored: the transfer function is not shaded\n");
}

}  // namespace

void runRender(const RenderOptions& o) {
    const auto start = std::chrono::steady_clock::now();
    PreparedScene prepared = prepareScene(o);
    Session& session = prepared.session;
    const RenderSettings& settings = session.render.settings;
    const std::shared_ptr<const Volume>& volume = prepared.volume;
    const Camera& camera = prepared.camera;
    const double readMs = prepared.readMs;

    const auto classifyStart = std::chrono::steady_clock::now();
    Scene scene = sceneFromSession(session, volume);
    const double classifyMs = elapsedMs(classifyStart);

    RendererOptions rendererOptions = session.render.options;
    rendererOptions.gl = o.gl;
    rendererOptions.verbose = o.verbose;
    std::unique_ptr<Renderer> renderer = makeRenderer(session.renderer, rendererOptions);
    if (o.verbose) std::cerr << "volscope: renderer " << renderer->describe() << "\n";
    checkShadows(settings, scene, renderer->name());
    RenderStats stats;
    stats.addStage("read", readMs);
    stats.addStage("classify", classifyMs);
    Image image = renderer->render(scene, camera, settings, stats);
    // Never a silently coarser image: the GL renderers' fallback when the bricks do not fit --gpu-memory.
    if (const auto reduced = stats.extra.find("reduced_resolution"); reduced != stats.extra.end() && reduced->second > 0)
        std::fprintf(stderr,
                     "volscope: note: reduced resolution: the volume's bricks do not fit the GPU memory budget, the "
                     "farther ones drawn at down to 1/%d of its resolution per axis (--gpu-memory)\n",
                     1 << int(reduced->second));
    if (o.orientationMarker) drawOrientationMarker(image, camera);
    if (settings.legend) drawLegend(image, scene, camera);
    const auto writeStart = std::chrono::steady_clock::now();
    writeImage(image, o.output);
    stats.addStage("write", elapsedMs(writeStart));
    if (o.saveSession)
        writeSession(sessionFromScene(scene, {session.volumePath, camera, session.renderer, session.render,
                                              session.preset->description}),
                     *o.saveSession);
    if (o.stats) {
        json stages = json::object();
        for (const auto& [name, ms] : stats.stageMilliseconds) stages[name] = ms;
        json j = {{"renderer", std::string(renderer->name())},
                  {"width", settings.width},
                  {"height", settings.height},
                  {"step_voxels", settings.stepVoxels},
                  {"mode", compositeModeName(settings.mode)},
                  {"stages_ms", stages},
                  {"total_ms", elapsedMs(start)},
                  {"rays", stats.raysCast},
                  {"samples_taken", stats.samplesTaken},
                  {"samples_skipped", stats.samplesSkipped},
                  {"samples_per_pixel", double(stats.samplesTaken) / (double(settings.width) * settings.height)}};
        for (const auto& [key, value] : stats.extra) j[key] = value;
        std::cout << j.dump() << "\n";
    }
}

bool runCompare(const CompareOptions& o) {
    const Image a = readImage(o.a);
    const Image b = readImage(o.b);
    const ImageDifference d = compareImages(a, b, o.tolerance);
    std::printf("rmse %.6g  psnr %.2f dB  max %.6g  ssim %.6f  pixels over %.4g: %lld of %d\n", d.rmse, d.psnr,
                d.maxAbs, d.ssim, o.tolerance, d.pixelsOverTolerance, a.width * a.height);
    if (o.maxRmse && d.rmse > *o.maxRmse) {
        std::fprintf(stderr, "volscope: rmse %.6g is over --max-rmse %.6g\n", d.rmse, *o.maxRmse);
        return false;
    }
    return true;
}

void runPresets(const std::optional<std::filesystem::path>& slicerFile) {
    if (slicerFile) {
        for (const Preset& p : importSlicerPresets(*slicerFile))
            std::cout << p.transferFunction.name << "\t" << p.transferFunction.opacityPoints.size()
                      << " opacity points\n";
        return;
    }
    for (const std::string& name : presetNames()) {
        const Preset p = findPreset(name);
        std::cout << name << "\t" << p.description << "\n";
    }
}

}  // namespace volscope::cli
