// libFuzzer target for transfer-function presets: the input is a volscope JSON preset (tf_presets/*.json), read as
// `render --tf FILE` reads it, then rasterised as a render would, and written back and read again (a preset that
// reads must round-trip).
#include <cstdint>

#include "core/transfer_function.h"
#include "fuzz_support.h"
#include "io/preset_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace volscope;
    const auto path = fuzz::writeInput("preset.json", data, size);
    fuzz::expectOnlyInputErrors([&] {
        const Preset preset = readPresetFile(path);
        const TransferFunction& tf = preset.transferFunction;
        tf.validate(path.string());
        (void)rasterize(tf, -1024.0, 3071.0, 1000.0, 1.0, 256, tf.usesGradient() ? 16 : 1);
        const auto again = fuzz::scratchDirectory() / "again.json";
        writePresetFile(preset, again);
        fuzz::expectNoError("the preset written back", [&] { (void)readPresetFile(again); });
    });
    return 0;
}
