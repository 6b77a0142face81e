// `volscope bench --section preintegration`: the pre-integration table's build time (core/preintegration.h), the
// O(N^2) block-window build on all cores and on one, against the O(N^3) sequential composite it replaced
// (preintegrateReference), for N = 64, 128, 256 entries, on a TF of 12 sharp spikes (as
// Preintegration.FastTableMatchesTheSequentialReference). Timed by the harness's rule; records in
// OUTPUT/preintegration.jsonl.
#include <cstdio>
#include <random>
#include <vector>

#include <CLI/CLI.hpp>

#include "bench/bench_sections.h"
#include "bench/harness.h"
#include "core/error.h"
#include "core/preintegration.h"
#include "core/transfer_function.h"

namespace volscope::bench {

namespace {

TfTable spikyTable() {
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}};
    std::mt19937 random(5);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (int spike = 1; spike <= 12; ++spike) {
        const double at = spike / 13.0, width = 0.004 + 0.01 * uniform(random);
        tf.opacityPoints.push_back({at - width, 0.0});
        tf.opacityPoints.push_back({at, 0.5 + 0.48 * uniform(random)});
        tf.opacityPoints.push_back({at + width, 0.0});
    }
    tf.opacityPoints.push_back({1.0, 0.0});
    tf.colorPoints = {{0.0, glm::dvec3(1.0, 0.5, 0.2)}, {1.0, glm::dvec3(0.2, 0.6, 1.0)}};
    return rasterize(tf, 0.0, 1.0, 0.0, 0.5, 4096, 1);
}

}  // namespace

int preintegrationMain(int argc, char** argv) {
    CLI::App app{"volscope bench --section preintegration: the pre-integration table's build time, O(N^2) on all "
                 "cores and on one against the O(N^3) reference"};
    app.name("volscope bench --section preintegration");
    std::string section;
    int frames = 5;
    std::filesystem::path output = "bench_out";
    std::vector<int> entries = {64, 128, 256};
    app.add_option("--section", section, "preintegration (this)");
    app.add_option("--frames", frames, "Timed builds per measurement after warm-up")->capture_default_str();
    app.add_option("--entries", entries, "The table sizes, entries a side")->delimiter(',')->capture_default_str();
    app.add_option("--output,-o", output, "Output folder (writes preintegration.jsonl)")->capture_default_str();
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : static_cast<int>(ExitCode::Usage);
    }
    return reportErrors([&] {
        if (frames < 1) throw UsageError("--frames must be at least 1");
        for (int n : entries)
            if (n < 2 || n > 4096) throw UsageError("--entries must be 2..4096 each");
        std::filesystem::create_directories(output);
        std::filesystem::remove(output / "preintegration.jsonl");
        RecordFile records(output / "preintegration.jsonl", currentRun(commandLine("volscope bench", argc, argv)));
        const TfTable table = spikyTable();
        struct Build {
            const char* variant;
            PreintegrationTable (*build)(const TfTable&, int);
        };
        const Build builds[] = {
            {"block-window, all cores", [](const TfTable& t, int n) { return preintegrate(t, 0.5, n); }},
            {"block-window, 1 thread", [](const TfTable& t, int n) { return preintegrate(t, 0.5, n, 1); }},
            {"sequential reference", [](const TfTable& t, int n) { return preintegrateReference(t, 0.5, n); }},
        };
        std::printf("| entries | build | median ms | min ms |\n|---|---|---|---|\n");
        for (int n : entries)
            for (const Build& b : builds) {
                b.build(table, n);  // warm-up
                const FrameTimes t = timeFrames(std::string("preintegration/") + b.variant + "/" + std::to_string(n),
                                                frames, [&] { b.build(table, n); });
                Record r{.program = "volscope-bench", .section = "preintegration", .scene = "12 spikes",
                         .renderer = "preintegrate", .variant = b.variant, .size = squareSize(n)};
                r.frames = int(t.frameMs.size());
                r.medianMs = t.medianMs;
                r.minMs = t.minMs;
                records.write(r);
                std::printf("| %d | %s | %.3f | %.3f |\n", n, b.variant, t.medianMs, t.minMs);
            }
        std::printf("\nwrote %s\n", records.path().c_str());
        return 0;
    });
}

}  // namespace volscope::bench
