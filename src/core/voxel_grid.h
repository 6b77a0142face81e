// Typed, branch-free access to a Volume's voxels for inner loops. visitVoxelGrid() picks the voxel type once
// per render, so the per-sample code is a plain template with no variant dispatch.
//
// The sampling and gradient formulas here are the ones every CPU renderer uses; shaders/sampling.glsl and
// shaders/gradient.glsl mirror them (sampleVolume, gradientAt, secondDerivativeAt).
#pragma once

#include <algorithm>
#include <cmath>
#include <variant>

#include "core/volume.h"

namespace volscope {

template <class T>
struct VoxelGrid {
    const T* data = nullptr;
    glm::ivec3 dims{1};
    glm::dvec3 spacing{1.0};
    glm::dmat3 direction{1.0};
    ValueMapping mapping;

    double stored(int i, int j, int k) const {
        i = std::clamp(i, 0, dims.x - 1);
        j = std::clamp(j, 0, dims.y - 1);
        k = std::clamp(k, 0, dims.z - 1);
        return static_cast<double>(data[(static_cast<std::size_t>(k) * dims.y + j) * dims.x + i]);
    }

    // Trilinear interpolation at an index-space position, clamped to the edge, in data units.
    double sample(const glm::dvec3& p) const {
        const glm::dvec3 q = glm::clamp(p, glm::dvec3(0.0), glm::dvec3(dims - 1));
        const glm::ivec3 base = glm::min(glm::ivec3(glm::floor(q)), glm::max(dims - 2, glm::ivec3(0)));
        const glm::dvec3 f = q - glm::dvec3(base);
        const int x1 = std::min(base.x + 1, dims.x - 1), y1 = std::min(base.y + 1, dims.y - 1),
                  z1 = std::min(base.z + 1, dims.z - 1);
        const std::size_t sx = dims.x, sxy = std::size_t(dims.x) * dims.y;
        const std::size_t r00 = base.z * sxy + base.y * sx, r01 = base.z * sxy + y1 * sx;
        const std::size_t r10 = z1 * sxy + base.y * sx, r11 = z1 * sxy + y1 * sx;
        auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
        const double c00 = lerp(data[r00 + base.x], data[r00 + x1], f.x);
        const double c01 = lerp(data[r01 + base.x], data[r01 + x1], f.x);
        const double c10 = lerp(data[r10 + base.x], data[r10 + x1], f.x);
        const double c11 = lerp(data[r11 + base.x], data[r11 + x1], f.x);
        const double v = lerp(lerp(c00, c01, f.y), lerp(c10, c11, f.y), f.z);
        return mapping.apply(v);
    }

    // Gradient of the trilinear field in world units by central differences with one-voxel offsets along each
    // index axis. Away from the edges this equals trilinear interpolation of the grid's central differences.
    glm::dvec3 gradient(const glm::dvec3& p) const {
        const glm::dvec3 g{(sample(p + glm::dvec3(1, 0, 0)) - sample(p - glm::dvec3(1, 0, 0))) / (2.0 * spacing.x),
                           (sample(p + glm::dvec3(0, 1, 0)) - sample(p - glm::dvec3(0, 1, 0))) / (2.0 * spacing.y),
                           (sample(p + glm::dvec3(0, 0, 1)) - sample(p - glm::dvec3(0, 0, 1))) / (2.0 * spacing.z)};
        return direction * g;  // direction is orthonormal, so its inverse transpose is itself
    }

    // Grid central difference at voxel (i,j,k) in world units (one-sided at the border through clamping).
    glm::dvec3 gridGradient(int i, int j, int k) const {
        const glm::dvec3 g{(stored(i + 1, j, k) - stored(i - 1, j, k)) / (2.0 * spacing.x),
                           (stored(i, j + 1, k) - stored(i, j - 1, k)) / (2.0 * spacing.y),
                           (stored(i, j, k + 1) - stored(i, j, k - 1)) / (2.0 * spacing.z)};
        return direction * (mapping.slope * g);
    }

    // The second directional derivative along the gradient at voxel (i,j,k), f'' = g^T H g / |g|^2 in data units
    // per mm^2 (Kindlmann & Durkin 1998, eq. 4; Kniss et al. 2002), from the grid: g by central differences
    // (gridGradient), H by second central differences (diagonal: f(+1) - 2 f(0) + f(-1); mixed: the four diagonal
    // neighbours). Both are exact for quadratics. It is a Rayleigh quotient of H, bounded by H's largest
    // eigenvalue magnitude however small g is, so only g = 0 exactly (a constant neighbourhood: no boundary, and no
    // direction) needs the convention f'' = 0. The rotation to world axes cancels (g^T D^T D H D^T D g), so this
    // works in the spacing-scaled index axes.
    double gridSecondDerivative(int i, int j, int k) const {
        const double f0 = stored(i, j, k);
        const double xp = stored(i + 1, j, k), xm = stored(i - 1, j, k);
        const double yp = stored(i, j + 1, k), ym = stored(i, j - 1, k);
        const double zp = stored(i, j, k + 1), zm = stored(i, j, k - 1);
        const double gx = (xp - xm) / (2.0 * spacing.x), gy = (yp - ym) / (2.0 * spacing.y),
                     gz = (zp - zm) / (2.0 * spacing.z);
        const double g2 = gx * gx + gy * gy + gz * gz;
        if (!(g2 > 0.0)) return 0.0;
        const double hxx = (xp - 2.0 * f0 + xm) / (spacing.x * spacing.x);
        const double hyy = (yp - 2.0 * f0 + ym) / (spacing.y * spacing.y);
        const double hzz = (zp - 2.0 * f0 + zm) / (spacing.z * spacing.z);
        auto mixed = [&](int di, int dj, int dk, int ei, int ej, int ek, double s) {
            return (stored(i + di + ei, j + dj + ej, k + dk + ek) - stored(i + di - ei, j + dj - ej, k + dk - ek) -
                    stored(i - di + ei, j - dj + ej, k - dk + ek) + stored(i - di - ei, j - dj - ej, k - dk - ek)) /
                   (4.0 * s);
        };
        const double hxy = mixed(1, 0, 0, 0, 1, 0, spacing.x * spacing.y);
        const double hxz = mixed(1, 0, 0, 0, 0, 1, spacing.x * spacing.z);
        const double hyz = mixed(0, 1, 0, 0, 0, 1, spacing.y * spacing.z);
        const double gHg = gx * gx * hxx + gy * gy * hyy + gz * gz * hzz +
                           2.0 * (gx * gy * hxy + gx * gz * hxz + gy * gz * hyz);
        return mapping.slope * gHg / g2;  // g and H both scale with the slope: their quotient once
    }

    // f'' at an index-space position: trilinear interpolation of gridSecondDerivative with the clamping of
    // sample(). Interpolating the per-voxel values (rather than forming g^T H g / |g|^2 from interpolated g and H)
    // is what a precomputed derivative volume gives (Kniss et al. 2002 store f'' in a texture), so the GL
    // ray-marcher's R32F texture of these values (secondDerivativeVolume, core/second_derivative.h) and this agree
    // to float rounding.
    double secondDerivative(const glm::dvec3& p) const {
        const glm::dvec3 q = glm::clamp(p, glm::dvec3(0.0), glm::dvec3(dims - 1));
        const glm::ivec3 base = glm::min(glm::ivec3(glm::floor(q)), glm::max(dims - 2, glm::ivec3(0)));
        const glm::dvec3 f = q - glm::dvec3(base);
        const glm::ivec3 b1 = glm::min(base + 1, dims - 1);
        auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
        auto at = [&](int i, int j, int k) { return gridSecondDerivative(i, j, k); };
        const double c00 = lerp(at(base.x, base.y, base.z), at(b1.x, base.y, base.z), f.x);
        const double c01 = lerp(at(base.x, b1.y, base.z), at(b1.x, b1.y, base.z), f.x);
        const double c10 = lerp(at(base.x, base.y, b1.z), at(b1.x, base.y, b1.z), f.x);
        const double c11 = lerp(at(base.x, b1.y, b1.z), at(b1.x, b1.y, b1.z), f.x);
        return lerp(lerp(c00, c01, f.y), lerp(c10, c11, f.y), f.z);
    }
};

template <class F>
decltype(auto) visitVoxelGrid(const Volume& volume, F&& f) {
    return std::visit(
        [&](const auto& voxels) -> decltype(auto) {
            using T = typename std::decay_t<decltype(voxels)>::value_type;
            VoxelGrid<T> grid{voxels.data(), volume.dims(), volume.spacing(), volume.geometry().direction,
                              volume.valueMapping()};
            return f(grid);
        },
        volume.voxels());
}

}  // namespace volscope
