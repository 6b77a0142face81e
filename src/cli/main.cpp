// volscope: the command line. Parses options into the structs of commands.h and maps errors to exit codes;
// every error reaches the user as one line, "volscope: error: <file>: <problem>".
#include <cstdio>
#include <iostream>
#include <new>

#include <CLI/CLI.hpp>

#include "cli/commands.h"
#include "core/error.h"

using namespace volscope;

namespace {

// --raw-dims/--raw-type/--raw-spacing/--raw-offset/--raw-big-endian and --replace-nonfinite, for every command that
// reads a volume. The raw options are parsed after CLI11 is done, into ReadOptions::raw.
struct VolumeInputOptions {
    std::string dims, type, spacing = "1,1,1";
    std::uint64_t offset = 0;
    bool bigEndian = false;
    std::optional<float> replaceNonFinite;
    std::string series;

    void add(CLI::App& app) {
        app.add_option("--raw-dims", dims, "Headerless raw input: dimensions X,Y,Z");
        app.add_option("--raw-type", type, "Headerless raw input: uint8, int16, uint16 or float32");
        app.add_option("--raw-spacing", spacing, "Headerless raw input: spacing in mm, X,Y,Z")->capture_default_str();
        app.add_option("--raw-offset", offset, "Headerless raw input: bytes to skip")->capture_default_str();
        app.add_flag("--raw-big-endian", bigEndian, "Headerless raw input is big-endian");
        app.add_option("--replace-nonfinite", replaceNonFinite,
                       "Load NaN/Inf voxels replaced by this value (they are refused otherwise)");
        app.add_option("--series", series, "A folder of DICOM files: the SeriesInstanceUID to read (default: the largest)");
    }

    static std::vector<double> numbers(const std::string& text, const char* option) {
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

    ReadOptions toReadOptions() const {
        ReadOptions r;
        r.replaceNonFinite = replaceNonFinite;
        r.dicomSeries = series;
        if (dims.empty() && type.empty()) return r;
        if (dims.empty() || type.empty()) throw UsageError("headerless raw input needs both --raw-dims and --raw-type");
        RawLayout raw;
        const auto d = numbers(dims, "--raw-dims");
        for (int a = 0; a < 3; ++a) {
            if (d[a] < 1 || d[a] > kMaxDimension || d[a] != std::floor(d[a]))
                throw UsageError("--raw-dims must be whole numbers 1.." + std::to_string(kMaxDimension));
            raw.dims[a] = static_cast<int>(d[a]);
        }
        const auto t = parseScalarType(type);
        if (!t) throw UsageError("--raw-type must be uint8, int16, uint16 or float32, got '" + type + "'");
        raw.type = *t;
        const auto s = numbers(spacing, "--raw-spacing");
        raw.spacing = {s[0], s[1], s[2]};
        raw.endian = bigEndian ? Endian::Big : Endian::Little;
        raw.headerOffset = offset;
        r.raw = raw;
        return r;
    }
};

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"volscope: volume rendering for CT and MRI, with renderers that can be compared image against image"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "volscope 0.1.0");

    VolumeInputOptions inputOptions;

    cli::InfoOptions info;
    CLI::App* infoCmd = app.add_subcommand("info", "Print a volume's dimensions, type, spacing, orientation and range");
    infoCmd->add_option("FILE", info.input.path, "Volume file (.nrrd .nhdr .mha .mhd .nii .nii.gz .inv3 .dcm, raw) or a folder of DICOM files")->required();
    infoCmd->add_flag("--json", info.json, "Print one JSON line");
    inputOptions.add(*infoCmd);

    cli::ConvertOptions convert;
    CLI::App* convertCmd = app.add_subcommand("convert", "Convert a volume to NRRD");
    convertCmd->add_option("IN", convert.input.path, "Volume file")->required();
    convertCmd->add_option("OUT", convert.output, "Output .nrrd")->required();
    convertCmd->add_flag("--raw-encoding", convert.rawEncoding, "Write raw data instead of gzip");
    inputOptions.add(*convertCmd);

    cli::GenerateOptions generate;
    CLI::App* generateCmd = app.add_subcommand("generate", "Write a synthetic volume with a known answer");
    generateCmd->add_option("KIND", generate.kind, "marschner-lobb, shepp-logan, box or ball")->required();
    generateCmd->add_option("OUT", generate.output, "Output .nrrd")->required();
    generateCmd->add_option("--size", generate.size, "Voxels per side (defaults: 41, 128, 32, 64)");

    cli::RenderOptions render;
    std::string gl = "auto";
    CLI::App* renderCmd = app.add_subcommand("render", "Render a volume to an image, offscreen");
    renderCmd->add_option("FILE", render.input.path, "Volume file");
    renderCmd->add_option("--output,-o", render.output, "Output image (.png or .exr)")->required();
    renderCmd->add_option("--preset", render.preset, "Bundled transfer-function preset (see `volscope presets`); default ct-bone");
    renderCmd->add_option("--tf", render.tfFile, "Transfer-function file: volscope JSON or a 3D Slicer presets.xml");
    renderCmd->add_option("--tf-name", render.tfName, "Which preset of a Slicer presets.xml (e.g. CT-Bone)");
    renderCmd->add_option("--renderer", render.renderer, "auto (the GL ray-marcher where GL works, else reference), raymarch, slice (view-aligned 3D-texture slicing), shearwarp, splat, fourier or reference");
    renderCmd->add_option("--size", render.size, "Image size WxH (default 512x512)");
    renderCmd->add_option("--azimuth", render.azimuth, "Degrees about the superior axis; 90 views from the patient's left (default 0: anterior)");
    renderCmd->add_option("--elevation", render.elevation, "Degrees toward superior (default 0)");
    renderCmd->add_option("--roll", render.roll, "Degrees about the view axis (default 0)");
    renderCmd->add_option("--zoom", render.zoom, "Magnification (default 1: the whole volume fits)");
    renderCmd->add_option("--projection", render.projection, "ortho or perspective (default ortho)");
    renderCmd->add_option("--step", render.step, "Sample spacing in voxels of the smallest spacing (default 0.125)");
    renderCmd->add_option("--mode", render.mode, "composite, mip, minip or average (default composite)");
    renderCmd->add_option("--background", render.background, "Background colour r,g,b in [0,1] (default 0,0,0)");
    renderCmd->add_flag("--early-termination,!--no-early-termination", render.earlyTermination,
                        "Stop rays once they are opaque (off by default for the reference)");
    renderCmd->add_option("--threads", render.threads, "Worker threads (default 0: all cores)");
    renderCmd->add_flag("--empty-space-skipping,!--no-empty-space-skipping", render.rendererOptions.emptySpaceSkipping,
                        "raymarch, slice: leap over (no polygons in) bricks the transfer function makes empty (default on)");
    renderCmd->add_option("--opacity-threshold", render.rendererOptions.opacityThreshold,
                          "shearwarp: voxels of opacity at or below this, in [0, 1), are skipped (default 0)");
    renderCmd->add_flag("--jitter", render.rendererOptions.jitter, "raymarch: jitter ray starts against wood-grain (seeded by --seed)");
    renderCmd->add_option("--seed", render.seed, "Seed of the jitter (default 1)");
    renderCmd->add_flag("--preintegration", render.rendererOptions.preintegration,
                        "raymarch, slice: pre-integrated classification of a 1D transfer function (default off)");
    renderCmd->add_flag("--back-to-front", render.rendererOptions.backToFront,
                        "slice: blend planes back to front (default front to back, which --early-termination needs)");
    renderCmd->add_flag("--8-bit-target", render.rendererOptions.eightBitTarget,
                        "slice: blend into RGBA8 instead of RGBA32F (to see what it costs; default off)");
    renderCmd->add_option("--splat-radius", render.rendererOptions.splat.radius, "splat: Gaussian kernel radius, voxels")
        ->capture_default_str();
    renderCmd->add_option("--splat-sigma", render.rendererOptions.splat.sigma, "splat: Gaussian sigma, voxels")
        ->capture_default_str();
    renderCmd->add_option("--splat-sheet", render.rendererOptions.splat.sheetVoxels,
                          "splat: sheet-buffer slab thickness, voxels of the smallest spacing")
        ->capture_default_str();
    std::string fourierFilter(spectrumFilterName(render.rendererOptions.fourier.filter));
    renderCmd->add_option("--fourier-filter", fourierFilter, "fourier: spectrum resampling filter, linear, keys or lanczos3")
        ->capture_default_str();
    renderCmd->add_option("--fourier-padding", render.rendererOptions.fourier.padding,
                          "fourier: zero padding, times each dimension, in [1, 4]")
        ->capture_default_str();
    renderCmd->add_option("--session", render.session, "Read volume, TF, camera and settings from a session file; options given override it");
    renderCmd->add_option("--save-session", render.saveSession, "Write what was rendered as a session file");
    renderCmd->add_flag("--orientation-marker", render.orientationMarker,
                        "Draw the patient's axes (L red, P green, S blue) in the lower-left corner");
    renderCmd->add_flag("--stats", render.stats, "Print one JSON line: time per stage, samples taken and skipped");
    renderCmd->add_option("--gl", gl, "OpenGL context: auto, egl or osmesa")->capture_default_str();
    renderCmd->add_flag("--verbose,-v", render.rendererOptions.verbose, "Say which renderer and GL context were used");
    inputOptions.add(*renderCmd);

    cli::SliceOptions slice;
    CLI::App* sliceCmd = app.add_subcommand("slice", "Write an axial, coronal or sagittal slice through window/level, "
                                                     "in radiological orientation, to an image");
    sliceCmd->add_option("FILE", slice.input.path, "Volume file or a folder of DICOM files")->required();
    sliceCmd->add_option("--axis", slice.axis, "axial (from the feet), coronal (from the front) or sagittal (from the "
                                               "patient's left)")->capture_default_str();
    sliceCmd->add_option("--index", slice.index, "Slice number from the inferior / anterior / right end (default: middle)");
    sliceCmd->add_option("--window", slice.window, "Window width in data units (default: the volume's range)");
    sliceCmd->add_option("--level", slice.level, "Window centre in data units (default: the range's middle)");
    sliceCmd->add_option("--window-preset", slice.windowPreset, "brain 80/40, soft-tissue 400/40, lung 1500/-600 or bone 2000/500");
    sliceCmd->add_option("--slab", slice.slabMm, "Thick-slab thickness in mm (0: one slice)")->capture_default_str();
    sliceCmd->add_option("--slab-mode", slice.slabMode, "mip, minip or average")->capture_default_str();
    sliceCmd->add_flag("--labels,!--no-labels", slice.labels, "Orientation labels (L/R, A/P, S/I) at the edges")->capture_default_str();
    sliceCmd->add_option("--output,-o", slice.output, "Output image (.png or .exr)")->required();
    inputOptions.add(*sliceCmd);

    cli::CompareOptions compare;
    CLI::App* compareCmd = app.add_subcommand("compare", "Compare two images: RMSE, PSNR, max error, SSIM");
    compareCmd->add_option("A", compare.a, "Image")->required();
    compareCmd->add_option("B", compare.b, "Image")->required();
    compareCmd->add_option("--max-rmse", compare.maxRmse, "Exit with 1 when the RMSE is larger");
    compareCmd->add_option("--tolerance", compare.tolerance, "Per-channel difference that counts a pixel")->capture_default_str();

    cli::SuggestTfOptions suggest;
    CLI::App* suggestCmd = app.add_subcommand("suggest-tf", "Suggest a transfer function from the volume's boundaries "
                                                            "(Kindlmann & Durkin 1998)");
    suggestCmd->add_option("FILE", suggest.input.path, "Volume file or a folder of DICOM files")->required();
    suggestCmd->add_option("--output,-o", suggest.output, "Output TF preset (.json)")->required();
    suggestCmd->add_option("--width", suggest.width, "Half-width in mm of the boundary-emphasis function (0: the estimated sigma)")->capture_default_str();
    suggestCmd->add_option("--peak", suggest.peak, "Largest opacity, at the boundaries' middle")->capture_default_str();
    suggestCmd->add_option("--offset", suggest.offset, "Shift in mm of the opacity toward higher values")->capture_default_str();
    suggestCmd->add_option("--gradient-threshold", suggest.gradientThreshold,
                           "g_thresh as a fraction of the largest mean gradient (negative: automatic)")->capture_default_str();
    suggestCmd->add_option("--bins", suggest.bins, "Value bins")->capture_default_str();
    inputOptions.add(*suggestCmd);

    std::optional<std::filesystem::path> slicerFile;
    CLI::App* presetsCmd = app.add_subcommand("presets", "List the bundled transfer-function presets");
    presetsCmd->add_option("--slicer", slicerFile, "List the presets of a 3D Slicer presets.xml instead");

    cli::BenchOptions bench;
    CLI::App* benchCmd = cli::addBenchCommand(app, bench);

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : static_cast<int>(ExitCode::Usage);
    }

    try {
        const auto backend = gl::parseGlBackend(gl);
        if (!backend) throw UsageError("--gl must be auto, egl or osmesa, got '" + gl + "'");
        render.rendererOptions.gl = *backend;
        const auto filter = parseSpectrumFilter(fourierFilter);
        if (!filter) throw UsageError("--fourier-filter must be linear, keys or lanczos3, got '" + fourierFilter + "'");
        render.rendererOptions.fourier.filter = *filter;

        const ReadOptions readOptions = inputOptions.toReadOptions();
        info.input.read = convert.input.read = render.input.read = slice.input.read = readOptions;
        suggest.input.read = readOptions;
        if (*infoCmd) cli::runInfo(info);
        else if (*convertCmd) cli::runConvert(convert);
        else if (*generateCmd) cli::runGenerate(generate);
        else if (*renderCmd) cli::runRender(render);
        else if (*sliceCmd) cli::runSlice(slice);
        else if (*compareCmd) return cli::runCompare(compare) ? 0 : 1;
        else if (*presetsCmd) cli::runPresets(slicerFile);
        else if (*suggestCmd) cli::runSuggestTf(suggest);
        else if (*benchCmd) return cli::runBenchCommand(bench, argc, argv);
        return 0;
    } catch (const Error& e) {
        std::fprintf(stderr, "volscope: error: %s\n", e.what());
        return static_cast<int>(e.code());
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "volscope: error: out of memory\n");
        return static_cast<int>(ExitCode::Internal);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "volscope: error: %s\n", e.what());
        return static_cast<int>(ExitCode::Internal);
    }
}
