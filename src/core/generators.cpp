#include "core/generators.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace volscope {

using std::numbers::pi;

double MarschnerLobb::value(const glm::dvec3& p) const {
    const double r = std::sqrt(p.x * p.x + p.y * p.y);
    const double rhoR = std::cos(2.0 * pi * fM * std::cos(pi * r / 2.0));
    return (1.0 - std::sin(pi * p.z / 2.0) + alpha * (1.0 + rhoR)) / (2.0 * (1.0 + alpha));
}

glm::dvec3 MarschnerLobb::gradient(const glm::dvec3& p) const {
    const double r = std::sqrt(p.x * p.x + p.y * p.y);
    const double k = 1.0 / (2.0 * (1.0 + alpha));
    // d rho_r / d r = sin(2 pi fM cos(pi r/2)) * 2 pi fM * sin(pi r / 2) * pi / 2
    const double dRhoR = std::sin(2.0 * pi * fM * std::cos(pi * r / 2.0)) * 2.0 * pi * fM *
                         std::sin(pi * r / 2.0) * (pi / 2.0);
    // d r / dx = x / r; at r = 0, sin(pi r / 2) / r -> pi / 2 keeps the product finite (and it is 0 there).
    const double dRhoROverR = r > 1e-12 ? dRhoR / r : 0.0;
    return {k * alpha * dRhoROverR * p.x, k * alpha * dRhoROverR * p.y, -k * std::cos(pi * p.z / 2.0) * (pi / 2.0)};
}

Volume makeMarschnerLobb(int size, double extentMm) {
    VolumeGeometry g;
    g.dims = glm::ivec3(size);
    const double spacing = extentMm / (size - 1);
    g.spacing = glm::dvec3(spacing);
    g.origin = glm::dvec3(-0.5 * extentMm);
    std::vector<float> voxels(std::size_t(size) * size * size);
    const MarschnerLobb ml;
    for (int k = 0; k < size; ++k)
        for (int j = 0; j < size; ++j)
            for (int i = 0; i < size; ++i) {
                const glm::dvec3 signal = glm::dvec3(i, j, k) * (2.0 / (size - 1)) - 1.0;
                voxels[(std::size_t(k) * size + j) * size + i] = static_cast<float>(ml.value(signal));
            }
    Volume v(g, std::move(voxels));
    v.description = "Marschner-Lobb test signal, f_M = 6, alpha = 0.25";
    return v;
}

namespace {

struct Ellipsoid {
    glm::dvec3 center, semiAxes;
    double phiDegrees;  // rotation about z
    double intensity;
};

// Kak & Slaney's ellipsoids in 3D (Shepp & Logan 1974 extended), intensities after Toft (modified Shepp-Logan).
constexpr Ellipsoid kSheppLogan[] = {
    {{0.0, 0.0, 0.0}, {0.69, 0.92, 0.81}, 0.0, 1.0},
    {{0.0, -0.0184, 0.0}, {0.6624, 0.874, 0.78}, 0.0, -0.8},
    {{0.22, 0.0, 0.0}, {0.11, 0.31, 0.22}, -18.0, -0.2},
    {{-0.22, 0.0, 0.0}, {0.16, 0.41, 0.28}, 18.0, -0.2},
    {{0.0, 0.35, -0.15}, {0.21, 0.25, 0.41}, 0.0, 0.1},
    {{0.0, 0.1, 0.25}, {0.046, 0.046, 0.05}, 0.0, 0.1},
    {{0.0, -0.1, 0.25}, {0.046, 0.046, 0.05}, 0.0, 0.1},
    {{-0.08, -0.605, 0.0}, {0.046, 0.023, 0.05}, 0.0, 0.1},
    {{0.0, -0.606, 0.0}, {0.023, 0.023, 0.02}, 0.0, 0.1},
    {{0.06, -0.605, 0.0}, {0.023, 0.046, 0.02}, 0.0, 0.1},
};

}  // namespace

Volume makeSheppLogan(int size) {
    VolumeGeometry g;
    g.dims = glm::ivec3(size);
    g.origin = glm::dvec3(-0.5 * (size - 1));
    std::vector<std::int16_t> voxels(std::size_t(size) * size * size);
    for (int k = 0; k < size; ++k)
        for (int j = 0; j < size; ++j)
            for (int i = 0; i < size; ++i) {
                // The phantom's y runs anterior to posterior in its tables' figure; index y grows posterior in LPS.
                const glm::dvec3 p = glm::dvec3(i, j, k) * (2.0 / (size - 1)) - 1.0;
                double value = 0.0;
                for (const Ellipsoid& e : kSheppLogan) {
                    const double phi = e.phiDegrees * pi / 180.0;
                    const glm::dvec3 d = p - e.center;
                    const double x = std::cos(phi) * d.x + std::sin(phi) * d.y;
                    const double y = -std::sin(phi) * d.x + std::cos(phi) * d.y;
                    const glm::dvec3 q = glm::dvec3(x, y, d.z) / e.semiAxes;
                    if (glm::dot(q, q) <= 1.0) value += e.intensity;
                }
                voxels[(std::size_t(k) * size + j) * size + i] = static_cast<std::int16_t>(std::lround(value * 1000.0));
            }
    Volume v(g, std::move(voxels));
    v.description = "3D Shepp-Logan phantom (modified intensities), values x1000";
    return v;
}

Volume makeBox(int size, std::uint8_t value) {
    VolumeGeometry g;
    g.dims = glm::ivec3(size);
    std::vector<std::uint8_t> voxels(std::size_t(size) * size * size, value);
    Volume v(g, std::move(voxels));
    v.description = "uniform box";
    return v;
}

Volume makeBall(int size) {
    VolumeGeometry g;
    g.dims = glm::ivec3(size);
    g.origin = glm::dvec3(-0.5 * (size - 1));
    const double radius = 0.4 * size;
    const glm::dvec3 c(0.5 * (size - 1));
    std::vector<std::uint8_t> voxels(std::size_t(size) * size * size);
    for (int k = 0; k < size; ++k)
        for (int j = 0; j < size; ++j)
            for (int i = 0; i < size; ++i) {
                const double d = glm::length(glm::dvec3(i, j, k) - c);
                const double inside = std::clamp(radius + 0.5 - d, 0.0, 1.0);  // one-voxel linear edge
                voxels[(std::size_t(k) * size + j) * size + i] = static_cast<std::uint8_t>(std::lround(200.0 * inside));
            }
    Volume v(g, std::move(voxels));
    v.description = "ball";
    return v;
}

}  // namespace volscope
