// Shear-warp deluxe's compositing (Sweeney & Mueller, "Shear-Warp Deluxe: The Shear-Warp Algorithm Revisited",
// VisSym 2002): samples are interpolated from the voxels' *values* and gradients, then classified and shaded
// (post-classification, post-shading), instead of interpolating classified voxels; and between two voxel slices
// k - 1 intermediate slices are sampled, each value interpolated trilinearly in the sheared slice pair, with the
// opacity corrected for the shorter spacing (sampleSpacingMm / k, core/optics.h's opacityCorrection). This is what the
// reference does along its rays (the gradient: trilinear interpolation of the grid's central differences, which
// VoxelGrid::gradient equals away from the edges), so the remaining differences are the sample positions (on the
// sheared slices) and the warp's resampling.
//
// Skipping keeps the idea of the RLE: per slice pair and pair of scanlines, the runs of cells (2x2x2 voxels) whose
// value range [min, max] the transfer function can make visible (TfTable's entries over that range, as
// TfTable::maxAlphaOver reads them); a sample in a cell outside the runs is transparent whatever its position, and is
// never taken. The ranges are found once per volume and order of the axes, the runs once per transfer function.
// Inside a run the loop is Lacroute & Levoy's (1994, section 4): opaque intermediate pixels are jumped over by their
// opaque-pixel links, as the pre-classified kernels do; each padded voxel holds its gradient and value in one
// four-wide register, so a sample's trilinear interpolation of both is three four-wide lerps per voxel column (made
// once per column and row, then shared by the samples between two columns) and one per sample; the TF is looked up
// four channels at once, and the normal's cell read from the unnormalized gradient. Matched sampling: where the warp
// would magnify the intermediate image along u or w (the final image has more pixels across the volume than it has
// voxels), the intermediate image is made at the final one's resolution along that axis instead (samplingScale
// pixels a voxel, each axis on its own for anisotropic voxels), as Sweeney & Mueller do on zoom. Where the warp maps
// u and w to the image's columns and rows (a view about the camera's up axis) the grid is moved by a phase so that
// each final pixel's centre is an intermediate pixel's: the warp then copies, and its bilinear blur (up to half a
// pixel, the larger part of the error left) is gone.
//
// The composite is kernels/post_classified_kernels.inl, four intermediate pixels at a time, compiled per kernel set
// (CompositeKernels::compositePostClassified). Parallel projections only: a perspective frame takes the
// pre-classified path (the renderer says so in its stats).
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "core/transfer_function.h"
#include "core/volume.h"
#include "render/shearwarp/composite.h"
#include "render/shearwarp/shear_warp_factorization.h"

namespace volscope::shearwarp {

// The voxels of one order of the axes for post-classification: per padded voxel (edge copies in i and j, as
// ValueSlices) its world-space gradient (the grid's central differences) and value in one register, so that the
// sample's trilinear interpolation of both is four-wide; each cell's value range; and the runs of cells the current TF
// can see.
class PostClassifiedSlices {
public:
    void build(const Volume& volume, const glm::ivec3& axes, int threads);
    bool valid(const Volume* volume) const { return volume_ == volume && volume_ != nullptr; }
    void reset();
    // The runs for `table`; rebuilt only when its entries changed since the last call.
    void updateRuns(const TfTable& table, int threads);

    int stride() const { return stride_; }  // ni + 2
    // Padded voxel (p, q) of slice k at [q * stride + p]: (gradient x, y, z, value).
    const V4* voxels(int k) const { return voxels_.data() + std::size_t(k) * sliceSize_; }
    // Runs of visible cells in cell row q (cells p, p + 1 of padded scanlines q, q + 1) of slice pair (k, k + 1):
    // [begin, end) pairs.
    const std::int32_t* runsBegin(int k, int q) const { return runs_.data() + runStart_[rowIndex(k, q)]; }
    const std::int32_t* runsEnd(int k, int q) const { return runs_.data() + runStart_[rowIndex(k, q) + 1]; }
    int pairs() const { return pairs_; }
    // A 2D table (value x gradient magnitude) that is a product, colour(v) and opacity(v) times a factor of the
    // gradient (1D points with gradient opacity, as VTK's), factored at updateRuns: per value entry (colour, opacity)
    // and per gradient entry the factor, which interpolated bilinearly give the table's bilinear interpolation but for
    // float rounding (each entry within kFactoredTolerance). Both fit in L2, where the 2D table (8 MiB at 4096 x 128)
    // does not. nullptr when the table is 1D or not a product.
    const glm::vec4* factoredValues() const { return factoredValues_.empty() ? nullptr : factoredValues_.data(); }
    const float* gradientFactors() const { return gradientFactors_.data(); }
    static constexpr float kFactoredTolerance = 0x1p-20f;

private:
    std::size_t rowIndex(int k, int q) const { return std::size_t(k) * cellRows_ + q; }
    const Volume* volume_ = nullptr;
    std::vector<V4> voxels_;
    std::vector<glm::vec2> cellRange_;  // (min, max) per cell: pairs_ x cellRows_ x cellsPerRow_
    int stride_ = 0, cellsPerRow_ = 0, cellRows_ = 0, pairs_ = 0;
    std::size_t sliceSize_ = 0;
    std::vector<glm::vec4> runsTable_;  // the TF entries the runs were made for
    std::vector<std::size_t> runStart_;
    std::vector<std::int32_t> runs_;
    std::vector<glm::vec4> factoredValues_;
    std::vector<float> gradientFactors_;
    void factor(const TfTable& table);
};

// What the post-classified composite reads, fixed for one frame.
struct PostClassifiedFrame {
    const ShearWarpFactorization* f = nullptr;
    const PostClassifiedSlices* slices = nullptr;
    const TfTable* table = nullptr;
    const ShadeEntry* shade = nullptr;  // per quantized normal, nullptr when unshaded
    const GreyShade* greyShade = nullptr;  // instead of `shade` under grey lights: a quarter of the bytes
    double minGradient = 0.0;           // at or below: kZeroNormal (as the pre-classified voxels' normals)
    const float* alphaCorrection = nullptr;  // the table for one sub-slice's spacing (composite.h)
    double spacingRatio = 1.0;               // sub-slice spacing over the unit distance
    // The first and last slices' samples (k > 1), which also stand for the half slice to the box's face: their
    // spacing ratio, 1/2 + 1/2k slices (k slices when there is one slice), and its table.
    const float* endCorrection = nullptr;
    double endSpacingRatio = 1.0;
    double unitDistance = 1.0;
    int intermediateSlices = 1;  // k
    // Matched sampling (Sweeney & Mueller 2002): intermediate pixels per voxel along i and along j, > 1 where the
    // final image is zoomed in, so that the warp does not magnify (each axis on its own: anisotropic voxels).
    glm::dvec2 samplingScale{1.0};
    int width = 0;  // of the intermediate image (at samplingScale)
    glm::dvec3 boxMin{0.0}, boxMax{0.0};  // in (i, j, k)
    std::vector<glm::dvec4> halfSpaces;  // the clip planes in (i, j, k) (permutedHalfSpaces)
    float opaqueAlpha = 1.0f;
    bool fourPixels = true;  // Tuning::compositeFourPixels
    // The TF's coordinates and |g|^2 in float (cheaper four lanes wide) rather than double: where the table's value
    // range and steps, the largest gradient and its square are all ordinary floats (floatCoordinatesSuffice).
    bool floatCoordinates = false;
};

// Whether float holds what the TF's coordinates meet: every magnitude within [1e-18, 1e18] (or 0), so that their
// squares and inverses are normal floats. Any CT or MR scan; not a volume of values near 1e30 (|g|^2 overflows
// float) or of denormal values (the table step's inverse does).
bool floatCoordinatesSuffice(const TfTable& table, double maxGradient, double minGradient);

}  // namespace volscope::shearwarp
