// The shear-warp factorization of the viewing transformation (Lacroute & Levoy, "Fast Volume Rendering Using a
// Shear-Warp Factorization of the Viewing Transformation", SIGGRAPH 1994; Lacroute's thesis, Stanford 1995, ch. 3):
//
//     M_view = M_warp * M_shear * P
//
// - M_view (imageFromIndex) takes index space (voxel centres at integers) to image space: pixel (x, y)'s centre at
//   (x, y), row 0 at the top, in homogeneous form for perspective (image = (X/W, Y/W)). It is built from the
//   camera's own matrices (viewFromWorld, clipFromView) and the volume's worldFromIndex, so it agrees with
//   Camera::rayThroughPixel.
// - P permutes index axes into standard object space (i, j, k): k is the principal axis (the index axis most
//   parallel to the viewing direction, so |shear| <= 1 and every ray crosses every slice it meets once), i and j
//   follow cyclically, so voxel scanlines run along i. Parallel views may swap i and j (ScanlineRule; the swap
//   transposes the intermediate image, which the warp undoes): a view sheared along j only, so that the one shear
//   runs along the scanlines and every intermediate row falls on a voxel scanline (the renderer then composites each
//   row from one scanline, in one pass); and a view sheared along both, when j has more voxels than i, so that the
//   scanlines are the slice's longer ones; a view not sheared at all, when j runs closer to the image's rows, so that
//   the first step of an orbit about the camera's up axis keeps the same run-length copy.
// - M_shear takes slice k to sheared object space: for a parallel projection it translates slice k by
//   (s_i, s_j) * (k - k_ref) (the shearCoefficients, from the permuted view direction: s = -v_ij / v_k); for a
//   perspective one it also scales it by 1 / (1 + s_w (k - k_ref)) about the eye's foot point, so that all rays
//   through the eye become parallel to k. A translation puts the intermediate image's pixel 0 at its first column.
// - M_warp is then a 2D map: its k column is zero in the X, Y and W rows (the tests check it), so compositing the
//   slices into the intermediate image and warping that 2D image gives the final picture.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/volume.h"

namespace volscope {

struct ShearWarpFactorization {
    bool perspective = false;
    int principalAxis = 2;             // index-space axis of k (0 x, 1 y, 2 z)
    glm::ivec3 axes{0, 1, 2};          // index-space axis of i, j, k (k + 1, k + 2, k mod 3, or i and j swapped)
    glm::ivec3 dims{1};                // volume size along i, j, k

    glm::dmat4 imageFromIndex{1.0};    // M_view
    glm::dmat4 permutation{1.0};       // P: (i, j, k) from index (x, y, z)
    glm::dmat4 shear{1.0};             // M_shear: intermediate (u, w, k) from (i, j, k), homogeneous for perspective
    glm::dmat4 warp{1.0};              // M_warp: image from intermediate
    glm::dmat3 imageFromIntermediate{1.0};  // M_warp without its (zero) k column: (X, Y, W) from (u, w, 1)
    glm::dmat3 intermediateFromImage{1.0};

    glm::dvec2 shearCoefficients{0.0};  // s_i, s_j
    double perspectiveCoefficient = 0.0;  // s_w (0 for parallel projections)
    // k_ref: the slice M_shear does not scale. Perspective: the front slice, or where the front slice is so near the
    // eye that the intermediate image would be coarser than half the final one (the eye inside or at the volume),
    // farther back, at most to the back slice; it need not be a whole slice.
    double referenceSlice = 0.0;
    glm::dvec2 translation{0.0};          // added to (u, w) after the shear
    glm::ivec2 intermediateSize{0};       // pixels; pixel (u, w)'s centre at intermediate coordinates (u, w)

    // Slices composited, front to back: k = firstSlice, firstSlice + sliceStep, ... (sliceCount of them).
    int firstSlice = 0;
    int sliceStep = 1;
    int sliceCount = 0;
    // Slices' worth of ray the first slice's sample stands for. Each slice stands for the slab within half a slice of
    // it; with a perspective eye inside the box's range along k the ray starts at the eye, so the first slice drawn
    // stands for the ray from the eye to the far side of its slab: (k_first + step / 2 - e_k) * step, in (0.5, 1.5]
    // (up to half a slab behind the eye, whose slice cannot be drawn, is folded into it). 1 otherwise.
    double firstSliceThickness = 1.0;

    // Parallel projections: millimetres a ray travels from one slice to the next (sqrt(1 + s_i^2 + s_j^2) slices
    // for 1 mm cubic voxels).
    double sampleSpacingMm = 1.0;
    // Linear part of worldFromIndex with its columns permuted to (i, j, k): millimetres per unit step along i, j, k.
    glm::dmat3 worldFromObject{1.0};
    glm::dvec3 eyeObject{0.0};  // perspective: the eye in (i, j, k)

    // Slice k lands in the intermediate image as u = scale * i + offset.x, w = scale * j + offset.y.
    double sliceScale(int k) const { return 1.0 / (1.0 + perspectiveCoefficient * (k - referenceSlice)); }
    glm::dvec2 sliceOffset(int k) const {
        return shearCoefficients * ((k - referenceSlice) * sliceScale(k)) + translation;
    }
    // Perspective: millimetres between slices along the ray through intermediate pixel (u, w).
    double sampleSpacingMmAt(double u, double w) const;
};

// Image space (pixel centres at integers, row 0 on top) from view space, homogeneous. `nearPlane` only sets the
// depth row.
glm::dmat4 imageFromView(const Camera& camera, int width, int height, double nearPlane, double farPlane);

// Which in-slice axis a parallel view's voxel scanlines run along: i after the principal axis, cyclically, unless a
// rule swaps i and j. Perspective views keep the cyclic order: their rays diverge, and no row falls on a scanline.
struct ScanlineRule {
    // Sheared along j only (a view about the i axis): swap, so that the one shear runs along the scanlines. Not
    // sheared: swap when j runs closer to the image's rows, along which an orbit about the camera's up axis shears.
    bool alongOnlyShear = true;
    // Sheared along both: swap when the box is longer along j than along i (in voxels), so that the scanlines run
    // along the longer axis.
    bool alongLongerAxis = true;
    // Swap whatever the view (a preview drawn from the copy already encoded for the other order).
    bool swapped = false;
};

// Factorizes the view of the index-space box [boxMin, boxMax] (Scene::indexBox) of a volume with this geometry, seen
// by `camera` in a width x height image. The intermediate image covers the box's slices, clipped to what the final
// image shows. `scanlines` picks the order of i and j (see above); ScanlineRule{false, false} keeps the cyclic order
// (for tests to compare).
ShearWarpFactorization factorizeView(const Camera& camera, const VolumeGeometry& geometry, int width, int height,
                                     const glm::dvec3& boxMin, const glm::dvec3& boxMax,
                                     const ScanlineRule& scanlines = {});

// The clip planes' half-spaces (Scene::rayRegion, index space: a.p + w >= 0) in the factorization's (i, j, k).
inline std::vector<glm::dvec4> permutedHalfSpaces(const ShearWarpFactorization& f,
                                                  const std::vector<glm::dvec4>& halfSpaces) {
    std::vector<glm::dvec4> out;
    for (const glm::dvec4& h : halfSpaces) out.emplace_back(h[f.axes.x], h[f.axes.y], h[f.axes.z], h.w);
    return out;
}

// Narrows the pixels [uFirst, uLast] of a row, whose samples sit at voxel row j of slice k and at i with
// u = uScale i + uOffset, to those whose sample lies in every half-space (in (i, j, k)): the clip planes cut each
// scanline in one interval, as the crop box's faces do.
inline void clipRowToHalfSpaces(const std::vector<glm::dvec4>& halfSpaces, double j, double k, double uScale,
                                double uOffset, int& uFirst, int& uLast) {
    constexpr double kFar = 1e9;  // beyond any intermediate image, and inside int
    for (const glm::dvec4& h : halfSpaces) {
        const double rest = h.y * j + h.z * k + h.w;
        if (h.x == 0.0) {
            if (rest < 0.0) uLast = uFirst - 1;
            continue;
        }
        const double u = std::clamp(uScale * (-rest / h.x) + uOffset, -kFar, kFar);
        if (std::isnan(u)) continue;  // a plane too far off for double (an offset of 1e308 mm): no cut
        if (h.x > 0.0) uFirst = std::max(uFirst, static_cast<int>(std::ceil(u)));
        else uLast = std::min(uLast, static_cast<int>(std::floor(u)));
    }
}

}  // namespace volscope
