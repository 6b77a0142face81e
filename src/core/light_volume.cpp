#include "core/light_volume.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "core/camera.h"
#include "core/classify_and_shade.h"
#include "core/error.h"
#include "core/optics.h"
#include "core/voxel_grid.h"

namespace volscope {

namespace {

// One axis of the cone's blur over a slice (n values along it, `stride` apart, from `in` into `out`), by
// coneBlurKernel(variance); beyond the slice's sides the light is whole (1).
void blurAxis(const std::vector<glm::vec3>& in, std::vector<glm::vec3>& out, int n, std::size_t stride,
              std::size_t lines, std::size_t lineStride, double variance) {
    const ConeBlurKernel kernel = coneBlurKernel(variance);
    const int h0 = kernel.h0;
    const double f = kernel.f, w = kernel.w;
    tbb::parallel_for(std::size_t(0), lines, [&](std::size_t line) {
        const std::size_t base = line * lineStride;
        auto at = [&](int i) {
            return i < 0 || i >= n ? glm::dvec3(1.0) : glm::dvec3(in[base + std::size_t(i) * stride]);
        };
        auto read = [&](int i, int sign) { return (1.0 - f) * at(i + sign * h0) + f * at(i + sign * (h0 + 1)); };
        for (int i = 0; i < n; ++i)
            out[base + std::size_t(i) * stride] =
                glm::vec3((1.0 - w) * at(i) + 0.5 * w * (read(i, 1) + read(i, -1)));
    });
}

}  // namespace

ConeBlurKernel coneBlurKernel(double varianceVoxels) {
    const double h = std::max(1.0, std::sqrt(varianceVoxels));
    ConeBlurKernel k;
    k.h0 = int(std::floor(h));
    k.f = h - k.h0;
    k.w = varianceVoxels / (h * h);
    return k;
}

double coneBlurVarianceMm2(int step, double segmentMm) {
    const double tanCone = std::tan(glm::radians(kForwardScatterConeDegrees));
    return tanCone * tanCone * (step + 1) * segmentMm * segmentMm;
}

LightSweepAxes lightSweepAxes(const glm::dvec3& travel) {
    LightSweepAxes s;
    for (int i = 1; i < 3; ++i)
        if (std::abs(travel[i]) > std::abs(travel[s.a])) s.a = i;
    VS_CHECK_GT(std::abs(travel[s.a]), 0.0);
    s.u = (s.a + 1) % 3;
    s.v = (s.a + 2) % 3;
    s.back = -travel / std::abs(travel[s.a]);
    s.segmentMm = 1.0 / std::abs(travel[s.a]);
    s.increasing = travel[s.a] > 0.0;
    return s;
}

LightVolume computeLightVolume(const Scene& scene, const glm::dvec3& toLight, bool forwardScattered) {
    const Volume& volume = scene.volume();
    const VolumeGeometry& g = volume.geometry();
    LightVolume light;
    light.dims = g.dims;
    light.transmittance.assign(std::size_t(g.voxelCount()), 1.0f);
    // Classification only (no lights): the context of a non-composite frame.
    const ClassifyAndShadeContext c = makeClassifyAndShadeContext(scene, Camera{}, false);
    const RayRegion region = scene.rayRegion();
    const glm::dvec3 boxMin = region.boxMin, boxMax = region.boxMax;
    const LightSweepAxes axes = lightSweepAxes(glm::dmat3(g.indexFromWorld()) * -glm::normalize(toLight));
    const int a = axes.a, u = axes.u, v = axes.v;
    const glm::dvec3 back = axes.back;
    const double segmentMm = axes.segmentMm;
    const int n = g.dims[a];
    const bool increasing = axes.increasing;
    const glm::ivec3 dims = g.dims;
    auto at = [&](glm::ivec3 q) -> float& {
        return light.transmittance[(std::size_t(q.z) * dims.y + q.y) * dims.x + q.x];
    };
    visitVoxelGrid(volume, [&](const auto& grid) {
        auto inBox = [&](const glm::dvec3& p) {
            return glm::all(glm::greaterThanEqual(p, boxMin)) && glm::all(glm::lessThanEqual(p, boxMax)) &&
                   region.inHalfSpaces(p);
        };
        // The previous slice's transmittance at p (on it), bilinear; 1 outside the box's sides.
        auto previous = [&](int slice, const glm::dvec3& p) {
            if (p[u] < -0.5 || p[u] > dims[u] - 0.5 || p[v] < -0.5 || p[v] > dims[v] - 0.5) return 1.0;
            const double x = std::clamp(p[u], 0.0, double(dims[u] - 1)), y = std::clamp(p[v], 0.0, double(dims[v] - 1));
            const int x0 = std::min(int(x), std::max(dims[u] - 2, 0)), y0 = std::min(int(y), std::max(dims[v] - 2, 0));
            const int x1 = std::min(x0 + 1, dims[u] - 1), y1 = std::min(y0 + 1, dims[v] - 1);
            const double fx = x - x0, fy = y - y0;
            glm::ivec3 q(0);
            q[a] = slice;
            auto t = [&](int i, int j) {
                q[u] = i;
                q[v] = j;
                return double(at(q));
            };
            return (1 - fy) * ((1 - fx) * t(x0, y0) + fx * t(x1, y0)) + fy * ((1 - fx) * t(x0, y1) + fx * t(x1, y1));
        };
        // The forward-scattered light: the previous slice's, blurred over the cone (u fastest), and this slice's.
        const std::size_t sliceSize = std::size_t(dims[u]) * dims[v];
        std::vector<glm::vec3> blurred, scratch, current;
        if (forwardScattered) {
            light.indirect.assign(light.transmittance.size(), glm::vec3(1.0f));
            blurred.assign(sliceSize, glm::vec3(1.0f));
            scratch = current = blurred;
        }
        auto previousIndirect = [&](const glm::dvec3& p) {
            if (p[u] < -0.5 || p[u] > dims[u] - 0.5 || p[v] < -0.5 || p[v] > dims[v] - 0.5) return glm::dvec3(1.0);
            const double x = std::clamp(p[u], 0.0, double(dims[u] - 1)), y = std::clamp(p[v], 0.0, double(dims[v] - 1));
            const int x0 = std::min(int(x), std::max(dims[u] - 2, 0)), y0 = std::min(int(y), std::max(dims[v] - 2, 0));
            const int x1 = std::min(x0 + 1, dims[u] - 1), y1 = std::min(y0 + 1, dims[v] - 1);
            const double fx = x - x0, fy = y - y0;
            auto t = [&](int i, int j) { return glm::dvec3(blurred[std::size_t(j) * dims[u] + i]); };
            return (1 - fy) * ((1 - fx) * t(x0, y0) + fx * t(x1, y0)) + fy * ((1 - fx) * t(x0, y1) + fx * t(x1, y1));
        };
        for (int s = 0; s < n; ++s) {
            const int slice = increasing ? s : n - 1 - s;
            // The first slice's segment reaches back to the box's face, half a voxel along a.
            const double reach = s == 0 ? 0.5 : 1.0;
            tbb::parallel_for(0, dims[v], [&](int j) {
                glm::ivec3 q(0);
                q[a] = slice;
                q[v] = j;
                for (int i = 0; i < dims[u]; ++i) {
                    q[u] = i;
                    const glm::dvec3 p(q);
                    double t = s == 0 ? 1.0 : previous(increasing ? slice - 1 : slice + 1, p + back);
                    glm::dvec3 scattered = forwardScattered && s > 0 ? previousIndirect(p + back) : glm::dvec3(1.0);
                    auto lit = [&] {
                        return t > kShadowTransmittanceCutoff ||
                               (forwardScattered &&
                                std::max({scattered.r, scattered.g, scattered.b}) > kShadowTransmittanceCutoff);
                    };
                    const double length = reach * segmentMm / kLightVolumeSubsteps;
                    for (int m = 0; m < kLightVolumeSubsteps && lit(); ++m) {
                        const glm::dvec3 x = p + ((m + 0.5) / kLightVolumeSubsteps) * reach * back;
                        if (!inBox(x)) continue;
                        glm::dvec4 classified;
                        glm::dvec3 gradient;
                        bool haveGradient;
                        if (!classifySample(c, grid, x, grid.sample(x), classified, gradient, haveGradient)) continue;
                        const double alpha = opacityCorrection(classified.a, length, c.unitDistance);
                        if (t > kShadowTransmittanceCutoff) t *= 1.0 - alpha;  // as when it ran alone
                        if (forwardScattered) scattered *= indirectSegment(glm::dvec3(classified), alpha);
                    }
                    at(q) = float(t);
                    if (forwardScattered) {
                        current[std::size_t(j) * dims[u] + i] = glm::vec3(scattered);
                        light.indirect[(std::size_t(q.z) * dims.y + q.y) * dims.x + q.x] = glm::vec3(scattered);
                    }
                }
            });
            if (forwardScattered) {
                const double variance = coneBlurVarianceMm2(s, segmentMm);
                blurAxis(current, scratch, dims[u], 1, std::size_t(dims[v]), std::size_t(dims[u]),
                         variance / (g.spacing[u] * g.spacing[u]));
                blurAxis(scratch, blurred, dims[v], std::size_t(dims[u]), std::size_t(dims[u]), 1,
                         variance / (g.spacing[v] * g.spacing[v]));
            }
        }
    });
    return light;
}

}  // namespace volscope
