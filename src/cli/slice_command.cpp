// `volscope slice`: a 2D view (core/slice_view.h) of a volume, windowed to grey, written as an image.
#include <cmath>

#include "cli/commands.h"
#include "core/error.h"
#include "core/slice_view.h"
#include "io/atomic_write.h"
#include "io/image_io.h"

namespace volscope::cli {

void runSlice(const SliceOptions& o) {
    const auto axis = parseSliceAxis(o.axis);
    if (!axis) throw UsageError("--axis must be axial, coronal or sagittal, got '" + o.axis + "'");
    const auto mode = parseSlabMode(o.slabMode);
    if (!mode) throw UsageError("--slab-mode must be mip, minip or average, got '" + o.slabMode + "'");
    if (!(o.slabMm >= 0.0) || !std::isfinite(o.slabMm)) throw UsageError("--slab must be a thickness >= 0 mm");
    std::optional<WindowLevel> preset;
    if (o.windowPreset) {
        preset = windowPreset(*o.windowPreset);
        if (!preset) {
            std::string names;
            for (const std::string& n : windowPresetNames()) names += (names.empty() ? "" : ", ") + n;
            throw UsageError("unknown --window-preset '" + *o.windowPreset + "' (" + names + ")");
        }
    }
    if (o.window && !(*o.window > 0.0)) throw UsageError("--window must be > 0");
    checkWritableDestination(o.output);

    const Volume volume = readVolumeShowingProgress(o.input.path, o.input.read);
    // The window: --window/--level override the preset's; without either, the volume's whole range.
    WindowLevel wl = preset.value_or(WindowLevel{std::max(volume.range().width(), 1e-12),
                                                 0.5 * (volume.range().min + volume.range().max)});
    if (o.window) wl.window = *o.window;
    if (o.level) wl.level = *o.level;

    const SlicePlane plane = slicePlane(volume.geometry(), *axis);
    const int index = o.index.value_or(plane.sliceCount / 2);
    if (index < 0 || index >= plane.sliceCount)
        throw UsageError("--index " + std::to_string(index) + " is outside 0.." + std::to_string(plane.sliceCount - 1) +
                         " for the " + o.axis + " view of " + o.input.path.string());
    const std::vector<double> values = extractSlice(volume, plane, index, o.slabMm, *mode);
    writeImage(renderSliceImage(values, plane, wl, o.labels), o.output);
}

}  // namespace volscope::cli
