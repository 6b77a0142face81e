// `volscope bench --scaling`: how each renderer's costs grow with the volume and with the image (issue 26, point 7;
// docs/BENCHMARKS.md, "Scaling"). The CT head is resampled (core/resample.h) to a series of grids, kept in a cache
// folder outside the source tree and made once; every renderer renders each size at one image size, and one volume
// at a series of image sizes, each cell in a child process of its own (this program again, as `volscope render`
// would run) so that its peak RSS is its own (wait4's ru_maxrss) and a cell over its time or memory budget can be
// stopped. VTK's fixed-point and GPU ray casters (bench/vtk_peer.py under xvfb-run) run the same sizes.
//
// A cell measures: read (the file from the page cache), preprocessing (the scene's tables, then the first frame's
// upload / classify / list / spectrum stages), the first frame, the steady frame (median of up to three more), the
// TF-edit latency (every colour and opacity point of ct-bone moved by +20 HU, then one frame: the definition the
// shear-warp work uses) and the camera-move latency (azimuth +5 degrees, then one frame).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "render/renderers.h"

namespace volscope::bench {

struct ScalingConfig {
    std::vector<glm::ivec3> sizes;      // the volume sweep, smallest first
    std::vector<std::string> renderers; // makeRenderer() names
    int imageSize = 512;                // the volume sweep's image, square
    std::vector<int> pixelSizes;        // the image sweep, square; empty: none
    glm::ivec3 pixelVolume{512, 512, 216};
    double budgetSeconds = 90.0;        // per cell: a cell is stopped (or, predicted from a smaller one, not started)
    double maxMinutes = 30.0;           // the whole run: cells past it are skipped
    double maxRssMib = 6144.0;          // per cell: stopped when its processes hold more
    bool peers = true;                  // VTK's two mappers where python3-vtk9 and xvfb-run are
    bool plot = true;
    std::filesystem::path ctPath;       // the source volume; empty: defaultCtPath()
    std::filesystem::path cache;        // the resampled volumes; empty: $XDG_CACHE_HOME or ~/.cache, volscope/scaling
    std::filesystem::path output = "bench_scaling";
    gl::GlBackend gl = gl::GlBackend::Auto;
    std::string commandLine;
};

// The default sizes, renderers and image sizes of the full run.
std::vector<glm::ivec3> defaultScalingSizes();
std::vector<std::string> scalingRenderers();
std::vector<int> defaultPixelSizes();

// Runs the sweeps, writes OUTPUT/scaling.csv, scaling.md (and scaling.png through scripts/bench_plot.py --scaling)
// and returns the Markdown. Throws UsageError for bad options.
std::string runScaling(const ScalingConfig& config);

// `volscope bench --section scaling ...`: parses the options (and the internal --x-cell ones of a child) and runs.
int scalingMain(int argc, char** argv);

}  // namespace volscope::bench
