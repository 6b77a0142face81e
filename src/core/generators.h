// Synthetic volumes with known answers, for tests, benchmarks and `volscope generate`.
#pragma once

#include "core/volume.h"

namespace volscope {

// Marschner & Lobb, "An Evaluation of Reconstruction Filters for Volume Rendering", IEEE Visualization 1994:
// rho(x,y,z) = (1 - sin(pi z / 2) + alpha (1 + rho_r(sqrt(x^2 + y^2)))) / (2 (1 + alpha)),
// rho_r(r) = cos(2 pi f_M cos(pi r / 2)), on [-1,1]^3, values in [0, 1]; f_M = 6, alpha = 0.25.
struct MarschnerLobb {
    double fM = 6.0;
    double alpha = 0.25;
    double value(const glm::dvec3& p) const;
    glm::dvec3 gradient(const glm::dvec3& p) const;  // analytic, d rho / d(x,y,z)
};

// The test signal sampled at size^3 points spanning [-1,1]^3 (voxel centres on both ends), float32.
// World = the signal's own coordinates scaled to mm by `extentMm / 2` and centred at the origin.
Volume makeMarschnerLobb(int size = 41, double extentMm = 2.0);
// World position (mm) of a signal coordinate in [-1,1]^3 for a volume made by makeMarschnerLobb.
inline glm::dvec3 marschnerLobbWorld(const glm::dvec3& signal, double extentMm = 2.0) {
    return signal * (0.5 * extentMm);
}

// A 3D Shepp-Logan head phantom (the ten ellipsoids of Kak & Slaney, "Principles of Computerized Tomographic
// Imaging", 1988, table 3.1 extended to 3D), with the higher-contrast intensities of Toft (1996) so that the
// inner structures are visible; int16 values scaled by 1000; 1 mm voxels.
Volume makeSheppLogan(int size = 128);

// A uniform box filling the whole grid (every voxel `value`); uint8.
Volume makeBox(int size = 32, std::uint8_t value = 200);

// A solid ball of radius 0.4 * size voxels at the centre (value 200 inside, 0 outside, with a one-voxel linear
// edge so that gradients are defined); uint8.
Volume makeBall(int size = 64);

}  // namespace volscope
