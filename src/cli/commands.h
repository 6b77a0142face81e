// The `volscope` subcommands. main.cpp parses the command line into these option structs; each run* function
// does the work and throws volscope::Error on failure. The viewer and scripts reach the same library calls.
#pragma once

#include <filesystem>
#include <cstdint>
#include <optional>
#include <string>

#include "bench/bench.h"
#include "io/volume_reader.h"
#include "render/renderers.h"

namespace CLI {
class App;
}

namespace volscope::cli {

struct VolumeInput {
    std::filesystem::path path;
    ReadOptions read;
};

struct InfoOptions {
    VolumeInput input;
    bool json = false;
};

struct ConvertOptions {
    VolumeInput input;
    std::filesystem::path output;
    bool rawEncoding = false;  // write raw instead of gzip
};

struct GenerateOptions {
    std::string kind;  // marschner-lobb, shepp-logan, box, ball
    std::filesystem::path output;
    int size = 0;  // 0: the generator's default
};

struct RenderOptions {
    VolumeInput input;
    std::optional<std::filesystem::path> session;
    std::optional<std::filesystem::path> saveSession;
    std::optional<std::string> preset;
    std::optional<std::filesystem::path> tfFile;
    std::string tfName;
    std::optional<std::string> renderer;
    std::optional<std::string> size;  // WxH
    std::optional<double> azimuth, elevation, roll, zoom;
    std::optional<std::string> projection;
    std::optional<double> step;
    std::optional<std::string> mode;
    std::optional<std::string> background;  // r,g,b
    std::optional<bool> earlyTermination;
    std::optional<int> threads;
    std::optional<std::uint64_t> seed;
    std::filesystem::path output;
    bool stats = false;
    bool orientationMarker = false;
    RendererOptions rendererOptions;
};

// `volscope slice`: one axial, coronal or sagittal view through window/level to an image (slice_command.cpp).
struct SliceOptions {
    VolumeInput input;
    std::string axis = "axial";
    std::optional<int> index;  // default: the middle slice
    std::optional<double> window, level;
    std::optional<std::string> windowPreset;
    double slabMm = 0.0;
    std::string slabMode = "mip";
    bool labels = true;
    std::filesystem::path output;
};

// `volscope suggest-tf`: Kindlmann & Durkin's semi-automatic boundaries (core/boundary_suggestion.h) written as a
// TF preset (suggest_command.cpp).
struct SuggestTfOptions {
    VolumeInput input;
    std::filesystem::path output;
    double width = 0.0;  // mm; 0: the estimated sigma
    double peak = 0.8;
    double offset = 0.0;
    double gradientThreshold = -1.0;  // fraction of max g; negative: automatic
    int bins = 256;
};

struct CompareOptions {
    std::filesystem::path a, b;
    std::optional<double> maxRmse;
    double tolerance = 1.0 / 255.0;
};

// `volscope bench` (bench_command.cpp, over src/bench/): options and their registration with the parser.
struct BenchOptions {
    bench::BenchConfig config;
    bool quick = false;
    std::string scenes, renderers, views, gl = "auto";
    std::optional<int> size, frames;
    bool maxSecondsGiven = false;
};
CLI::App* addBenchCommand(CLI::App& app, BenchOptions& options);
int runBenchCommand(BenchOptions& options, int argc, char** argv);

void runInfo(const InfoOptions& options);
void runConvert(const ConvertOptions& options);
void runGenerate(const GenerateOptions& options);
void runRender(const RenderOptions& options);
void runSlice(const SliceOptions& options);
// Returns false when the images differ by more than --max-rmse.
bool runCompare(const CompareOptions& options);
void runPresets(const std::optional<std::filesystem::path>& slicerFile);
void runSuggestTf(const SuggestTfOptions& options);

}  // namespace volscope::cli
