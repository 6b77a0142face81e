// A parallel loop over [0, count) for the shear-warp renderer: `threads` workers take chunks of `grain` indices from
// a shared counter. Which worker runs an index never changes a result: every index writes only its own outputs.
#pragma once

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

namespace volscope::shearwarp {

inline int resolveThreadCount(int requested) {
    const int hardware = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    return requested > 0 ? requested : hardware;
}

// f(index, worker) for every index; worker in [0, threads).
template <class F>
void parallelFor(int threads, int count, int grain, F&& f) {
    if (count <= 0) return;
    grain = std::max(grain, 1);
    const int chunks = (count + grain - 1) / grain;
    threads = std::clamp(threads, 1, chunks);
    std::atomic<int> next{0};
    auto work = [&](int worker) {
        for (int chunk = next.fetch_add(1); chunk < chunks; chunk = next.fetch_add(1)) {
            const int end = std::min(count, (chunk + 1) * grain);
            for (int i = chunk * grain; i < end; ++i) f(i, worker);
        }
    };
    if (threads == 1) {
        work(0);
        return;
    }
    std::vector<std::thread> pool;
    pool.reserve(threads - 1);
    for (int w = 1; w < threads; ++w) pool.emplace_back(work, w);
    work(0);
    for (std::thread& t : pool) t.join();
}

}  // namespace volscope::shearwarp
