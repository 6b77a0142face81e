// The pre-integration table's build time (core/preintegration.h; a benchmark, not a test): the O(N^2) block-window
// build, on all cores and on one, against the O(N^3) sequential composite it replaced (preintegrateReference), for
// N = 64, 128, 256 entries, on a TF of 12 sharp spikes (as Preintegration.FastTableMatchesTheSequentialReference).
//
//   preintegration_bench [Google Benchmark options, e.g. --benchmark_filter=256 --benchmark_repetitions=3]
#include <random>

#include <benchmark/benchmark.h>

#include "core/preintegration.h"
#include "core/transfer_function.h"

namespace {

using namespace volscope;

const TfTable& spikyTable() {
    static const TfTable table = [] {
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
    }();
    return table;
}

void fast(benchmark::State& state) {
    for (auto _ : state) benchmark::DoNotOptimize(preintegrate(spikyTable(), 0.5, int(state.range(0))));
}
void fastOneThread(benchmark::State& state) {
    for (auto _ : state) benchmark::DoNotOptimize(preintegrate(spikyTable(), 0.5, int(state.range(0)), 1));
}
void reference(benchmark::State& state) {
    for (auto _ : state) benchmark::DoNotOptimize(preintegrateReference(spikyTable(), 0.5, int(state.range(0))));
}

}  // namespace

BENCHMARK(fast)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(fastOneThread)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(reference)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
