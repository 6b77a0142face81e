// libFuzzer target for one volume reader: the input becomes a file named VOLSCOPE_FUZZ_INPUT (input.nrrd,
// input.mha, ...), which readVolume() hands to the reader that claims that name, as `volscope info` would. A small
// file data.raw beside it lets detached headers (NRRD's "data file:", MetaImage's ElementDataFile) name real data.
// CMake builds this file once per reader (tests/fuzz/CMakeLists.txt).
#include <cstdint>
#include <vector>

#include "fuzz_support.h"
#include "io/volume_reader.h"

#ifndef VOLSCOPE_FUZZ_INPUT
#error "VOLSCOPE_FUZZ_INPUT names the input file, e.g. \"input.nrrd\""
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace volscope;
    static const bool dataFileWritten = [] {
        // 4 KiB of a byte ramp: 4096 uint8, 2048 int16 or 1024 float32 voxels.
        std::vector<std::uint8_t> ramp(4096);
        for (std::size_t i = 0; i < ramp.size(); ++i) ramp[i] = static_cast<std::uint8_t>(i * 7);
        fuzz::writeInput("data.raw", ramp.data(), ramp.size());
        return true;
    }();
    (void)dataFileWritten;
    const auto path = fuzz::writeInput(VOLSCOPE_FUZZ_INPUT, data, size);
    fuzz::expectOnlyInputErrors([&] {
        const Volume volume = readVolume(path);
        // What `info` prints next: the histogram pass reads every voxel.
        (void)volume.stats();
    });
    return 0;
}
