// The resampler (core/resample.h): a linear ramp resamples to the exact ramp at every new voxel's world position,
// the box and orientation are kept, the same size is a copy, integers round and clamp, and bad sizes are refused.
#include <cmath>
#include <cstdint>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/resample.h"

namespace volscope {
namespace {

// A rotated, offset, anisotropic grid, so that a mix-up of axes, spacing or origin shows.
VolumeGeometry tiltedGeometry(glm::ivec3 dims) {
    VolumeGeometry g;
    g.dims = dims;
    g.spacing = {0.8, 1.1, 2.0};
    g.origin = {10.0, -5.0, 3.0};
    g.direction = glm::dmat3(glm::dvec3(0, 1, 0), glm::dvec3(-1, 0, 0), glm::dvec3(0, 0, 1));  // columns: i, j, k
    return g;
}

double ramp(const glm::dvec3& index) { return 2.0 * index.x - 3.0 * index.y + 0.5 * index.z + 7.0; }

Volume rampVolume(glm::ivec3 dims) {
    std::vector<float> v;
    for (int k = 0; k < dims.z; ++k)
        for (int j = 0; j < dims.y; ++j)
            for (int i = 0; i < dims.x; ++i) v.push_back(float(ramp({i, j, k})));
    return Volume(tiltedGeometry(dims), std::move(v));
}

// Every new voxel against the ramp at its world position in the old grid's index space, clamped to the old grid
// (Volume::sample's edge rule). Returns how many new voxels sampled inside without clamping.
int expectRampEverywhere(const Volume& from, const Volume& to) {
    const glm::dmat4 oldIndexFromNewIndex = from.geometry().indexFromWorld() * to.geometry().worldFromIndex();
    const auto& voxels = std::get<std::vector<float>>(to.voxels());
    int inside = 0;
    for (int k = 0; k < to.dims().z; ++k)
        for (int j = 0; j < to.dims().y; ++j)
            for (int i = 0; i < to.dims().x; ++i) {
                const glm::dvec3 p(oldIndexFromNewIndex * glm::dvec4(i, j, k, 1.0));
                const glm::dvec3 q = glm::clamp(p, glm::dvec3(0.0), glm::dvec3(from.dims() - 1));
                inside += p == q;
                if (std::abs(voxels[to.index(i, j, k)] - ramp(q)) > 1e-4) {  // float32 rounding of values ~50
                    ADD_FAILURE() << "voxel " << i << "," << j << "," << k << ": " << voxels[to.index(i, j, k)]
                                  << " against the ramp's " << ramp(q);
                    return -1;
                }
            }
    return inside;
}

TEST(Resample, LinearRampDownsamplesToTheExactRamp) {
    const Volume from = rampVolume({20, 12, 9});
    const Volume to = resampleTrilinear(from, {10, 6, 3});
    EXPECT_EQ(to.dims(), glm::ivec3(10, 6, 3));
    EXPECT_EQ(to.scalarType(), ScalarType::Float32);
    // Halving (and a third) keeps every sample inside the old grid: no clamping, the ramp exactly.
    EXPECT_EQ(expectRampEverywhere(from, to), 10 * 6 * 3);
}

TEST(Resample, LinearRampUpsamplesToTheRampClampedAtTheEdge) {
    const Volume from = rampVolume({8, 8, 5});
    const Volume to = resampleTrilinear(from, {20, 13, 12});
    const int inside = expectRampEverywhere(from, to);
    EXPECT_GT(inside, 0);
    EXPECT_LT(inside, 20 * 13 * 12);  // the outer half cell clamps, as Volume::sample does
}

TEST(Resample, KeepsTheBoxAndTheOrientation) {
    const Volume from = rampVolume({20, 12, 9});
    const Volume to = resampleTrilinear(from, {7, 30, 4});
    const VolumeGeometry &a = from.geometry(), &b = to.geometry();
    for (const glm::dvec3 corner : {glm::dvec3(0, 0, 0), glm::dvec3(1, 0, 1), glm::dvec3(1, 1, 1)}) {
        auto world = [&](const VolumeGeometry& g) {
            const glm::dvec3 index = g.boxMinIndex() + corner * (g.boxMaxIndex() - g.boxMinIndex());
            return glm::dvec3(g.worldFromIndex() * glm::dvec4(index, 1.0));
        };
        const glm::dvec3 d = world(a) - world(b);
        EXPECT_LT(glm::length(d), 1e-12) << "box corner " << corner.x << corner.y << corner.z;
    }
    EXPECT_EQ(b.direction, a.direction);
    EXPECT_NEAR(b.spacing.x, 0.8 * 20 / 7, 1e-12);
    EXPECT_NEAR(b.spacing.y, 1.1 * 12 / 30, 1e-12);
    EXPECT_NEAR(b.spacing.z, 2.0 * 9 / 4, 1e-12);
    EXPECT_NEAR(glm::length(b.centerWorld() - a.centerWorld()), 0.0, 1e-12);
}

TEST(Resample, TheSameSizeIsACopy) {
    std::mt19937 random(26);
    std::uniform_int_distribution<int> values(-1024, 3071);
    std::vector<std::int16_t> v(11 * 7 * 5);
    for (std::int16_t& x : v) x = std::int16_t(values(random));
    Volume from(tiltedGeometry({11, 7, 5}), v, ValueMapping{2.0, -1024.0});
    from.modality = "CT";
    const Volume to = resampleTrilinear(from, from.dims());
    EXPECT_EQ(std::get<std::vector<std::int16_t>>(to.voxels()), v);
    EXPECT_EQ(to.geometry().origin, from.geometry().origin);
    EXPECT_EQ(to.geometry().spacing, from.geometry().spacing);
    EXPECT_EQ(to.valueMapping().slope, 2.0);
    EXPECT_EQ(to.modality, "CT");
    EXPECT_TRUE(to.notes.empty());
}

TEST(Resample, IntegersRoundToNearestAndClampToTheType) {
    // Two voxels 0 and 255 to four: old index (i + 0.5) / 2 - 0.5 = -0.25, 0.25, 0.75, 1.25, clamped to [0, 1].
    VolumeGeometry g;
    g.dims = {2, 1, 1};
    const Volume from(g, std::vector<std::uint8_t>{0, 255});
    const Volume to = resampleTrilinear(from, {4, 1, 1});
    EXPECT_EQ(std::get<std::vector<std::uint8_t>>(to.voxels()), (std::vector<std::uint8_t>{0, 64, 191, 255}));
    EXPECT_EQ(to.notes.size(), 1u);  // "resampled trilinearly from 2x1x1 to 4x1x1"
}

TEST(Resample, RefusesSizesOutOfRange) {
    const Volume from = rampVolume({4, 4, 4});
    EXPECT_THROW(resampleTrilinear(from, {0, 4, 4}), UsageError);
    EXPECT_THROW(resampleTrilinear(from, {4, -1, 4}), UsageError);
    EXPECT_THROW(resampledGeometry(from.geometry(), {kMaxDimension + 1, 1, 1}), UsageError);
    EXPECT_THROW(resampledGeometry(from.geometry(), {65536, 65536, 257}), UsageError);  // over kMaxVoxelCount
}

}  // namespace
}  // namespace volscope
