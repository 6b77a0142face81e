// The bench harness (harness.h): Google Benchmark timing, the JSON-lines record, the run's commit and machine.
#include "bench/harness.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <thread>

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace volscope::bench {

namespace {

// Collects the per-repetition wall times (ms) and Google Benchmark's median aggregate of one benchmark.
class CollectingReporter : public benchmark::BenchmarkReporter {
public:
    FrameTimes times;
    std::string error;

    bool ReportContext(const Context&) override { return true; }
    void ReportRuns(const std::vector<Run>& runs) override {
        for (const Run& run : runs) {
            if (run.error_occurred) error = run.error_message;
            const double ms = run.GetAdjustedRealTime() * toMilliseconds(run.time_unit);
            if (run.run_type == Run::RT_Iteration) times.frameMs.push_back(ms);
            else if (run.aggregate_name == "median") times.medianMs = ms;
        }
    }

private:
    static double toMilliseconds(benchmark::TimeUnit unit) {
        switch (unit) {
            case benchmark::kNanosecond: return 1e-6;
            case benchmark::kMicrosecond: return 1e-3;
            case benchmark::kMillisecond: return 1.0;
            case benchmark::kSecond: return 1e3;
        }
        return 1.0;
    }
};

std::string firstLineOf(const std::string& command) {
    std::string line;
    if (std::FILE* p = popen(command.c_str(), "r")) {
        char buf[256];
        if (std::fgets(buf, sizeof buf, p)) line = buf;
        pclose(p);
    }
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
    return line;
}

std::string cpuModel() {
    std::ifstream in("/proc/cpuinfo");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind("model name", 0) == 0) {
            const std::size_t colon = line.find(':');
            if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
        }
    return "unknown CPU";
}

// JSON has no infinity: an identical image's PSNR is written as null.
nlohmann::json finiteOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

}  // namespace

FrameTimes timeFrames(const std::string& id, int repetitions, const std::function<void()>& frame) {
    benchmark::RegisterBenchmark(id.c_str(), [&](benchmark::State& state) {
        for (auto _ : state) frame();
    })
        ->Iterations(1)
        ->Repetitions(repetitions)
        ->UseRealTime()
        ->Unit(benchmark::kMillisecond);
    CollectingReporter reporter;
    benchmark::RunSpecifiedBenchmarks(&reporter);
    benchmark::ClearRegisteredBenchmarks();
    if (!reporter.error.empty()) throw Error("benchmark " + id + ": " + reporter.error);
    FrameTimes& t = reporter.times;
    if (t.medianMs < 0.0) t.medianMs = median(t.frameMs);  // one repetition: no aggregates
    t.minMs = t.frameMs.empty() ? 0.0 : *std::min_element(t.frameMs.begin(), t.frameMs.end());
    return t;
}

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    const std::size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

RunInfo currentRun(const std::string& command) {
    RunInfo run;
    run.command = command;
#ifdef VOLSCOPE_SOURCE_DIR
    run.commit = firstLineOf("git -C '" + std::string(VOLSCOPE_SOURCE_DIR) +
                             "' describe --always --dirty --abbrev=7 2>/dev/null");
#endif
    if (run.commit.empty()) run.commit = "unknown";
    run.machine = cpuModel() + ", " + std::to_string(std::thread::hardware_concurrency()) + " hardware threads";
    char date[32];
    const std::time_t now = std::time(nullptr);
    std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
    run.date = date;
    return run;
}

std::string commandLine(const std::string& name, int argc, char** argv) {
    std::string line = name;
    for (int i = 1; i < argc; ++i) line += std::string(" ") + argv[i];
    return line;
}

std::string recordJson(const Record& r, const RunInfo& run) {
    nlohmann::json j = {{"schema", kRecordSchema}, {"program", r.program}, {"section", r.section},
                        {"scene", r.scene},        {"view", r.view},       {"renderer", r.renderer},
                        {"variant", r.variant},    {"size", r.size},       {"mode", r.mode},
                        {"frames", r.frames},      {"median_ms", r.medianMs}, {"min_ms", r.minMs}};
    if (r.hasError) {
        j["rmse"] = r.rmse;
        j["psnr"] = finiteOrNull(r.psnr);
        j["ssim"] = r.ssim;
        j["max_abs"] = r.maxAbs;
    }
    nlohmann::json figures = nlohmann::json::object();
    for (const auto& [key, value] : r.figures) figures[key] = finiteOrNull(value);
    j["figures"] = figures;
    j["notes"] = r.notes;
    j["commit"] = run.commit;
    j["machine"] = run.machine;
    j["date"] = run.date;
    j["command"] = run.command;
    return j.dump();
}

RecordFile::RecordFile(std::filesystem::path path, RunInfo run) : path_(std::move(path)), run_(std::move(run)) {
    if (path_.has_parent_path()) std::filesystem::create_directories(path_.parent_path());
    out_.open(path_, std::ios::app);
    if (!out_) throw OutputError(path_, "cannot open the records file");
}

void RecordFile::write(const Record& record) {
    out_ << recordJson(record, run_) << "\n";
    if (!out_.flush()) throw OutputError(path_, "write failed");
}

std::vector<BenchView> benchViews() {
    return {{"front", 0.0, 0.0}, {"left", 90.0, 0.0}, {"az45", 45.0, 0.0}, {"az45-el45", 45.0, 45.0}};
}

BenchView findView(const std::string& name) {
    std::string known;
    for (const BenchView& v : benchViews()) {
        if (v.name == name) return v;
        known += (known.empty() ? "" : ", ") + v.name;
    }
    throw UsageError("--view: unknown view '" + name + "' (known: " + known + ")");
}

bool applyView(const std::string& name, double& azimuthDegrees, double& elevationDegrees) {
    if (name.empty()) return true;
    try {
        const BenchView v = findView(name);
        azimuthDegrees = v.azimuthDegrees;
        elevationDegrees = v.elevationDegrees;
        return true;
    } catch (const UsageError& e) {
        std::fprintf(stderr, "%s\n", e.what());
        return false;
    }
}

std::string squareSize(int pixels) { return std::to_string(pixels) + "x" + std::to_string(pixels); }

std::string viewLabel(const std::string& name, double azimuthDegrees, double elevationDegrees) {
    if (!name.empty()) return name;
    char label[64];
    std::snprintf(label, sizeof label, "az%g-el%g", azimuthDegrees, elevationDegrees);
    return label;
}

TransferFunction boneRamp() {
    TransferFunction tf;
    tf.name = "bone-ramp";
    tf.opacityPoints = {{-3024.0, 0.0}, {300.0, 0.0}, {1500.0, 0.8}, {3071.0, 0.8}};
    tf.colorPoints = {{-3024.0, glm::dvec3(1.0)}, {3071.0, glm::dvec3(1.0)}};
    return tf;
}

Levels quantiseToLevels(const Volume& volume) {
    const VolumeGeometry& g = volume.geometry();
    const double lo = volume.range().min, levelValue = (volume.range().max - lo) / 255.0;
    Levels out;
    out.mapping = ValueMapping{levelValue, lo};
    out.levels.resize(std::size_t(volume.voxelCount()));
    for (int k = 0; k < g.dims.z; ++k)
        for (int j = 0; j < g.dims.y; ++j)
            for (int i = 0; i < g.dims.x; ++i)
                out.levels[volume.index(i, j, k)] =
                    static_cast<std::uint8_t>(std::lround((volume.value(i, j, k) - lo) / levelValue));
    return out;
}

}  // namespace volscope::bench
