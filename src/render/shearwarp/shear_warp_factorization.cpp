#include "render/shearwarp/shear_warp_factorization.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace volscope {

namespace {

// A perspective slice closer to the eye than this (in slices) is not drawn: its scale 1 / (k - e_k) would blow up.
// The reference clips its rays at the eye (t >= 0), so what is lost is at most this thin slab in front of the eye.
constexpr double kMinSliceDistanceFromEye = 1e-3;

// Perspective: Lacroute puts the reference slice (scale 1, one intermediate pixel a voxel) at the front slice, and the
// slices behind it are sampled more coarsely. With the eye inside the volume, or just outside it, the front slice is
// a fraction of a voxel from the eye and the whole view crosses it within a voxel or two: the image was warped from
// 3x3 intermediate rays. So the reference slice moves back, toward the back slice (at which every slice is sampled at
// least once a voxel), but no farther than where the intermediate image has this many pixels per final pixel
// (linear, at the image centre): 0.5 is a voxel magnified 2x, about what a parallel view of the stress suite's small
// volumes shows. Eyes at frameVolume's distance, whose front slice is nearly as far as the back one, barely change.
constexpr double kMinIntermediatePerImagePixel = 0.5;

// Parallel shears at or below this are zero (a view about a volume axis whose direction carries rounding): a shear of
// 1e-12 voxel a slice moves the last of 10^4 slices by 1e-8 voxel.
constexpr double kNoShear = 1e-12;

glm::dvec3 transformPoint(const glm::dmat4& m, const glm::dvec3& p) {
    const glm::dvec4 h = m * glm::dvec4(p, 1.0);
    return glm::dvec3(h) / h.w;
}

}  // namespace

glm::dmat4 imageFromView(const Camera& camera, int width, int height, double nearPlane, double farPlane) {
    const glm::dmat4 clipFromView = camera.clipFromView(double(width) / double(height), nearPlane, farPlane);
    // Clip to image: x_pixel = (ndc_x + 1) W/2 - 1/2 (rayThroughPixel puts pixel x's centre at ndc 2(x + 1/2)/W - 1),
    // y_pixel = (1 - ndc_y) H/2 - 1/2; kept homogeneous (times clip w).
    glm::dmat4 imageFromClip(0.0);  // glm: [column][row]
    imageFromClip[0][0] = 0.5 * width;
    imageFromClip[3][0] = 0.5 * width - 0.5;
    imageFromClip[1][1] = -0.5 * height;
    imageFromClip[3][1] = 0.5 * height - 0.5;
    imageFromClip[2][2] = 1.0;
    imageFromClip[3][3] = 1.0;
    return imageFromClip * clipFromView;
}

double ShearWarpFactorization::sampleSpacingMmAt(double u, double w) const {
    if (!perspective) return sampleSpacingMm;
    // Along the ray through (u, w) and the eye, slice k is at i = (u - t_i)(1 + s_w (k - k_ref)) - s_i (k - k_ref).
    const glm::dvec3 perSlice((u - translation.x) * perspectiveCoefficient - shearCoefficients.x,
                              (w - translation.y) * perspectiveCoefficient - shearCoefficients.y, 1.0);
    return glm::length(worldFromObject * perSlice);
}

namespace {

glm::dvec3 permuted(const ShearWarpFactorization& f, const glm::dvec3& v) {
    return glm::dvec3(v[f.axes.x], v[f.axes.y], v[f.axes.z]);
}

// M_shear, and the warp from it: M_shear without its translation gives the warp that finds what of the intermediate
// plane is seen.
glm::dmat4 shearMatrix(const ShearWarpFactorization& f, const glm::dvec2& t) {
    // (i, j, k, 1) -> (i + s_i (k - kr) + t_i W, j + s_j (k - kr) + t_j W, k, W), W = 1 + s_w (k - kr).
    glm::dmat4 m(1.0);
    const double kr = f.referenceSlice, s_w = f.perspectiveCoefficient;
    const glm::dvec4 rowW(0.0, 0.0, s_w, 1.0 - s_w * kr);
    const glm::dvec4 rowU = glm::dvec4(1.0, 0.0, f.shearCoefficients.x, -f.shearCoefficients.x * kr) + t.x * rowW;
    const glm::dvec4 rowV = glm::dvec4(0.0, 1.0, f.shearCoefficients.y, -f.shearCoefficients.y * kr) + t.y * rowW;
    for (int col = 0; col < 4; ++col) {
        m[col][0] = rowU[col];
        m[col][1] = rowV[col];
        m[col][2] = col == 2 ? 1.0 : 0.0;
        m[col][3] = rowW[col];
    }
    return m;
}
glm::dmat4 warpFor(const ShearWarpFactorization& f, const glm::dmat4& shear) {
    return f.imageFromIndex * glm::inverse(f.permutation) * glm::inverse(shear);
}
glm::dmat3 warp2D(const glm::dmat4& warp) {
    glm::dmat3 m;
    const int rows[3] = {0, 1, 3}, cols[3] = {0, 1, 3};
    for (int col = 0; col < 3; ++col)
        for (int row = 0; row < 3; ++row) m[col][row] = warp[cols[col]][rows[row]];
    return m;
}
// The untranslated intermediate plane's positions of the final image's pixels.
glm::dmat3 untranslatedFromImage(const ShearWarpFactorization& f) {
    return glm::inverse(warp2D(warpFor(f, shearMatrix(f, glm::dvec2(0.0)))));
}

// The viewing direction in index space: for perspective from outside the box, from the eye toward its centre. From
// inside, the box is all around the eye and only the slices ahead are drawn: the axis comes from the viewing direction
// (the centre may even be behind the eye).
glm::dvec3 viewDirection(const Camera& camera, const glm::dmat4& indexFromWorld, const glm::dvec3& eyeIndex,
                         const glm::dvec3& boxMin, const glm::dvec3& boxMax) {
    const glm::dvec3 centerIndex = 0.5 * (boxMin + boxMax);
    const glm::dvec3 forwardWorld = glm::dvec3(glm::inverse(camera.viewFromWorld()) * glm::dvec4(0, 0, -1, 0));
    const glm::dvec3 direction = glm::dvec3(indexFromWorld * glm::dvec4(forwardWorld, 0.0));
    const bool eyeInBox = glm::all(glm::greaterThan(eyeIndex, boxMin)) && glm::all(glm::lessThan(eyeIndex, boxMax));
    return camera.projection == Projection::Perspective && !eyeInBox ? centerIndex - eyeIndex : direction;
}

// Step 1: the principal axis (k) and the order of the other two (i along the scanlines, j), and the permutation.
void chooseAxes(ShearWarpFactorization& f, const glm::dvec3& direction, const glm::dvec3& imageRight,
                const VolumeGeometry& geometry, const glm::dvec3& boxMin, const glm::dvec3& boxMax,
                const ScanlineRule& scanlines) {
    // Principal axis: the largest component of the direction in index space. Ties go to the lower axis, so the
    // choice is deterministic; the image is continuous across the switch either way.
    int c = 0;
    for (int a = 1; a < 3; ++a)
        if (std::abs(direction[a]) > std::abs(direction[c])) c = a;
    f.principalAxis = c;
    f.axes = glm::ivec3((c + 1) % 3, (c + 2) % 3, c);
    // A parallel view sheared along j only (about the i axis) takes its scanlines along j instead: i and j swapped, so
    // that the only shear is along the scanlines and every intermediate row falls on one voxel scanline. One sheared
    // along both takes them along the slice's longer axis, in voxels of the box: fewer scanlines, and fewer runs for
    // the same voxels. One not sheared at all takes them along the image's rows: a turn about the camera's up axis,
    // the usual orbit, then shears along them, and its first step keeps this order's run-length copy.
    auto sheared = [&](int a) { return std::abs(direction[a]) > kNoShear * std::abs(direction[c]); };
    const bool shearI = sheared(f.axes.x), shearJ = sheared(f.axes.y);
    const glm::dvec3 extent = boxMax - boxMin;
    const bool longerJ = extent[f.axes.y] > extent[f.axes.x];
    const bool rowsAlongJ = std::abs(imageRight[f.axes.y]) > std::abs(imageRight[f.axes.x]);
    const bool alongShear = !shearI && (shearJ || rowsAlongJ);
    if (!f.perspective && (scanlines.swapped || (scanlines.alongOnlyShear && alongShear) ||
                           (scanlines.alongLongerAxis && shearI && shearJ && longerJ)))
        std::swap(f.axes.x, f.axes.y);
    f.dims = glm::ivec3(geometry.dims[f.axes.x], geometry.dims[f.axes.y], geometry.dims[f.axes.z]);
    f.permutation = glm::dmat4(0.0);
    for (int r = 0; r < 3; ++r) f.permutation[f.axes[r]][r] = 1.0;
    f.permutation[3][3] = 1.0;
    const glm::dmat4 worldFromIndex = geometry.worldFromIndex();
    for (int r = 0; r < 3; ++r) f.worldFromObject[r] = glm::dvec3(worldFromIndex[f.axes[r]]);
}

// Step 2: the slices whose centres lie inside the box along k (and, in perspective, ahead of the eye), front to back.
void chooseSlices(ShearWarpFactorization& f, const glm::dvec3& d, const glm::dvec3& eyeIndex, const glm::dvec3& boxMin,
                  const glm::dvec3& boxMax) {
    const int c = f.principalAxis;
    VS_CHECK(d.z != 0.0);
    f.sliceStep = d.z > 0.0 ? 1 : -1;
    const int kLo = std::max(0, static_cast<int>(std::ceil(boxMin[c]))),
              kHi = std::min(f.dims.z - 1, static_cast<int>(std::floor(boxMax[c])));
    int kFront = f.sliceStep > 0 ? kLo : kHi;
    int kBack = f.sliceStep > 0 ? kHi : kLo;
    if (f.perspective) {
        f.eyeObject = permuted(f, eyeIndex);
        // Only slices ahead of the eye.
        const double eyeK = f.eyeObject.z + f.sliceStep * kMinSliceDistanceFromEye;
        if (f.sliceStep > 0)
            kFront = std::max(kFront, static_cast<int>(std::floor(eyeK)) + 1);
        else
            kFront = std::min(kFront, static_cast<int>(std::ceil(eyeK)) - 1);
    }
    f.firstSlice = kFront;
    f.sliceCount = std::max(0, (kBack - kFront) * f.sliceStep + 1);
    if (f.perspective && f.eyeObject.z > boxMin[c] && f.eyeObject.z < boxMax[c])
        f.firstSliceThickness = (f.firstSlice + 0.5 * f.sliceStep - f.eyeObject.z) * f.sliceStep;
}

// Perspective: the reference slice kr, at distance (kr - e_k) along k from the eye; s_w = 1 / (kr - e_k), and the
// eye's foot point is at (0, 0) of the untranslated intermediate plane.
void setReferenceSlice(ShearWarpFactorization& f, double kr) {
    f.referenceSlice = kr;
    const double s_w = 1.0 / (kr - f.eyeObject.z);
    f.perspectiveCoefficient = s_w;
    f.shearCoefficients = glm::dvec2(f.eyeObject.x, f.eyeObject.y) * s_w;
}

// Step 3: the shear (and, in perspective, the scale) per slice.
void chooseShear(ShearWarpFactorization& f, const glm::dvec3& d, int width, int height) {
    if (!f.perspective) {
        f.referenceSlice = 0.0;
        f.perspectiveCoefficient = 0.0;
        f.shearCoefficients = glm::dvec2(-d.x / d.z, -d.y / d.z);
        // A shear that rounding alone made non-zero is zero: every slice then lands on whole pixels along that axis.
        for (int a = 0; a < 2; ++a)
            if (std::abs(f.shearCoefficients[a]) <= kNoShear) f.shearCoefficients[a] = 0.0;
        f.sampleSpacingMm = glm::length(f.worldFromObject * glm::dvec3(-f.shearCoefficients, 1.0));
        return;
    }
    setReferenceSlice(f, f.firstSlice);
    // Intermediate pixels per final pixel at the image centre: sqrt |det d(u, w) / d(x, y)| of the perspective map.
    // The plane at kr scales with its distance from the eye, so this figure does too.
    const glm::dmat3 fromImage = untranslatedFromImage(f);
    bool allInFront = true;  // else the view's preimage is unbounded: keep Lacroute's front slice
    for (const glm::dvec2 corner : {glm::dvec2(-0.5, -0.5), glm::dvec2(width - 0.5, -0.5),
                                    glm::dvec2(-0.5, height - 0.5), glm::dvec2(width - 0.5, height - 0.5)})
        allInFront = allInFront && (fromImage * glm::dvec3(corner, 1.0)).z > 0.0;
    const glm::dvec3 h = fromImage * glm::dvec3(0.5 * (width - 1), 0.5 * (height - 1), 1.0);
    if (!(allInFront && f.sliceCount > 0 && h.z > 0.0)) return;
    // d(u/h.z)/dx = (dx.x - u dx.z) / h.z, for x and y.
    const glm::dvec3 dx = fromImage[0], dy = fromImage[1];
    const double u = h.x / h.z, w = h.y / h.z;
    const double det =
        ((dx.x - u * dx.z) * (dy.y - w * dy.z) - (dx.y - w * dx.z) * (dy.x - u * dy.z)) / (h.z * h.z);
    const double perPixel = std::sqrt(std::abs(det));
    // Distances from the eye along k, in slices.
    const double front = (f.firstSlice - f.eyeObject.z) * f.sliceStep, back = front + (f.sliceCount - 1);
    if (perPixel > 0.0 && perPixel < kMinIntermediatePerImagePixel) {
        const double fine = front * kMinIntermediatePerImagePixel / perPixel;
        setReferenceSlice(f, f.eyeObject.z + std::min(fine, back) * f.sliceStep);
    }
}

// Step 4: the intermediate image, the slices' extent in the plane clipped to what the final image sees, and the
// translation that puts its corner at (0, 0).
void fitIntermediateImage(ShearWarpFactorization& f, const glm::dvec3& boxMin, const glm::dvec3& boxMax, int width,
                          int height) {
    // Extent of the slices in the untranslated intermediate plane.
    double uLo = std::numeric_limits<double>::infinity(), uHi = -uLo, wLo = uLo, wHi = -uLo;
    const glm::dvec3 lo = permuted(f, boxMin), hi = permuted(f, boxMax);
    for (int n = 0; n < f.sliceCount; n += std::max(1, f.sliceCount - 1)) {  // extremes: first and last slice
        const int k = f.firstSlice + n * f.sliceStep;
        const double scale = f.sliceScale(k);
        const glm::dvec2 offset = f.sliceOffset(k);
        uLo = std::min(uLo, scale * lo.x + offset.x);
        uHi = std::max(uHi, scale * hi.x + offset.x);
        wLo = std::min(wLo, scale * lo.y + offset.y);
        wHi = std::max(wHi, scale * hi.y + offset.y);
    }
    if (f.sliceCount > 0) {
        // Clip to the preimage of the final image (a convex quadrilateral while all its corners are in front).
        const glm::dmat3 fromImage = untranslatedFromImage(f);
        double cuLo = std::numeric_limits<double>::infinity(), cuHi = -cuLo, cwLo = cuLo, cwHi = -cuLo;
        bool allInFront = true;
        for (const glm::dvec2 corner : {glm::dvec2(-0.5, -0.5), glm::dvec2(width - 0.5, -0.5),
                                        glm::dvec2(-0.5, height - 0.5), glm::dvec2(width - 0.5, height - 0.5)}) {
            const glm::dvec3 h = fromImage * glm::dvec3(corner, 1.0);
            if (!(h.z > 0.0)) allInFront = false;
            cuLo = std::min(cuLo, h.x / h.z);
            cuHi = std::max(cuHi, h.x / h.z);
            cwLo = std::min(cwLo, h.y / h.z);
            cwHi = std::max(cwHi, h.y / h.z);
        }
        if (allInFront) {
            // One pixel of margin: the warp's bilinear filter reads the neighbours of what it shows.
            uLo = std::max(uLo, cuLo - 1.0);
            uHi = std::min(uHi, cuHi + 1.0);
            wLo = std::max(wLo, cwLo - 1.0);
            wHi = std::min(wHi, cwHi + 1.0);
        }
    }
    if (f.sliceCount > 0 && uHi >= uLo && wHi >= wLo) {
        f.translation = glm::dvec2(-std::floor(uLo), -std::floor(wLo));
        f.intermediateSize = glm::ivec2(static_cast<int>(std::floor(uHi) - std::floor(uLo)) + 1,
                                        static_cast<int>(std::floor(wHi) - std::floor(wLo)) + 1);
    } else {
        f.sliceCount = 0;
        f.intermediateSize = glm::ivec2(0);
    }
}

}  // namespace

ShearWarpFactorization factorizeView(const Camera& camera, const VolumeGeometry& geometry, int width, int height,
                                     const glm::dvec3& boxMin, const glm::dvec3& boxMax,
                                     const ScanlineRule& scanlines) {
    VS_CHECK_GT(width, 0);
    VS_CHECK_GT(height, 0);
    ShearWarpFactorization f;
    f.perspective = camera.projection == Projection::Perspective;
    const glm::dmat4 indexFromWorld = geometry.indexFromWorld();
    const double far = camera.distance + geometry.diagonalLength() + 1.0;
    const double near = f.perspective ? 1e-3 * camera.distance : -far;
    f.imageFromIndex =
        imageFromView(camera, width, height, near, far) * camera.viewFromWorld() * geometry.worldFromIndex();
    const glm::dvec3 eyeIndex = transformPoint(indexFromWorld, camera.eye());
    const glm::dvec3 direction = viewDirection(camera, indexFromWorld, eyeIndex, boxMin, boxMax);
    const glm::dvec3 rightWorld = glm::dvec3(glm::inverse(camera.viewFromWorld()) * glm::dvec4(1, 0, 0, 0));
    const glm::dvec3 imageRight = glm::dvec3(indexFromWorld * glm::dvec4(rightWorld, 0.0));
    chooseAxes(f, direction, imageRight, geometry, boxMin, boxMax, scanlines);
    const glm::dvec3 d = permuted(f, direction);
    chooseSlices(f, d, eyeIndex, boxMin, boxMax);
    chooseShear(f, d, width, height);
    fitIntermediateImage(f, boxMin, boxMax, width, height);
    f.shear = shearMatrix(f, f.translation);
    f.warp = warpFor(f, f.shear);
    f.imageFromIntermediate = warp2D(f.warp);
    f.intermediateFromImage = glm::inverse(f.imageFromIntermediate);
    return f;
}

}  // namespace volscope
