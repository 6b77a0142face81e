// The 2D views: a marker at the patient's left-anterior-superior lands on the pixel the radiological convention puts
// it on in each view, for the same anatomy stored with three different direction matrices (through NRRD files),
// which must give identical images; window/level's end points; thick slabs against hand-computed answers.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <functional>

#include "core/slice_view.h"
#include "io/nrrd_writer.h"
#include "io/volume_reader.h"

namespace volscope {
namespace {

namespace fs = std::filesystem;

// Patient grid of the marker phantom: x (toward the patient's left) 0..9, y (posterior) 0..11, z (superior) 0..13,
// 1 mm apart; value 1000 at the marker, 0 elsewhere, plus a dimmer second marker at right-posterior-inferior.
constexpr glm::ivec3 kGrid{10, 12, 14};
const glm::ivec3 kMarker{8, 1, 12};   // left, anterior, superior
const glm::ivec3 kSecond{1, 10, 2};   // right, posterior, inferior

double phantomValue(const glm::ivec3& p) { return p == kMarker ? 1000.0 : p == kSecond ? 500.0 : 0.0; }

// The phantom stored with index axes given by `toIndex` (patient grid point -> voxel index) and the matching
// direction matrix and origin.
Volume storedAs(const glm::ivec3& dims, const glm::dmat3& direction, const glm::dvec3& origin,
                const std::function<glm::ivec3(const glm::ivec3&)>& toIndex) {
    VolumeGeometry g;
    g.dims = dims;
    g.direction = direction;
    g.origin = origin;
    std::vector<std::int16_t> voxels(std::size_t(dims.x) * dims.y * dims.z, 0);
    for (int z = 0; z < kGrid.z; ++z)
        for (int y = 0; y < kGrid.y; ++y)
            for (int x = 0; x < kGrid.x; ++x) {
                const glm::ivec3 i = toIndex({x, y, z});
                voxels[(std::size_t(i.z) * dims.y + i.y) * dims.x + i.x] =
                    static_cast<std::int16_t>(phantomValue({x, y, z}));
            }
    return Volume(g, std::move(voxels));
}

class SliceViewTest : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("volscope_slice_test_" + std::to_string(::getpid()));
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }
    // Through an NRRD file, as the command line would read it.
    Volume roundTrip(const Volume& v, const std::string& name) {
        writeNrrd(v, dir_ / name, false);
        return readVolume(dir_ / name);
    }
    fs::path dir_;
};

std::vector<Volume> sameAnatomyThreeWays(const std::function<Volume(const Volume&, const std::string&)>& io) {
    std::vector<Volume> out;
    // Identity: index = patient grid.
    out.push_back(io(storedAs(kGrid, glm::dmat3(1.0), glm::dvec3(0.0), [](const glm::ivec3& p) { return p; }),
                     "identity.nrrd"));
    // Rotated: i = posterior-to-anterior, j = inferior-to-superior, k = left-to-right (a proper rotation).
    out.push_back(io(storedAs({kGrid.y, kGrid.z, kGrid.x}, glm::dmat3(glm::dvec3(0, -1, 0), glm::dvec3(0, 0, 1), glm::dvec3(-1, 0, 0)),
                              glm::dvec3(kGrid.x - 1, kGrid.y - 1, 0),
                              [](const glm::ivec3& p) { return glm::ivec3(kGrid.y - 1 - p.y, p.z, kGrid.x - 1 - p.x); }),
                     "rotated.nrrd"));
    // Flipped left-right (left-handed, as many NIfTI and .inv3 files are).
    out.push_back(io(storedAs(kGrid, glm::dmat3(glm::dvec3(-1, 0, 0), glm::dvec3(0, 1, 0), glm::dvec3(0, 0, 1)),
                              glm::dvec3(kGrid.x - 1, 0, 0),
                              [](const glm::ivec3& p) { return glm::ivec3(kGrid.x - 1 - p.x, p.y, p.z); }),
                     "flipped.nrrd"));
    return out;
}

// Where the radiological convention puts patient grid point p in each view (slice_view.h): axial from the feet
// (left on the image's right, anterior up), coronal from the front (left on the right, superior up), sagittal from
// the patient's left (anterior on the left, superior up); slice indices from inferior, anterior, right.
struct Expected {
    SliceAxis axis;
    int index;
    int u, v;
};
Expected expectedPixel(SliceAxis axis, const glm::ivec3& p) {
    switch (axis) {
        case SliceAxis::Axial: return {axis, p.z, p.x, p.y};
        case SliceAxis::Coronal: return {axis, p.y, p.x, kGrid.z - 1 - p.z};
        case SliceAxis::Sagittal: return {axis, p.x, p.y, kGrid.z - 1 - p.z};
    }
    return {};
}

TEST_F(SliceViewTest, MarkersLandWhereRadiologistsLookForThem) {
    const auto volumes = sameAnatomyThreeWays([this](const Volume& v, const std::string& n) { return roundTrip(v, n); });
    const WindowLevel wl{1000.0, 500.0};  // 0 -> black, 1000 -> white, 500 -> grey 0.5
    for (const SliceAxis axis : {SliceAxis::Axial, SliceAxis::Coronal, SliceAxis::Sagittal}) {
        SCOPED_TRACE(static_cast<int>(axis));
        for (const glm::ivec3& marker : {kMarker, kSecond}) {
            const Expected e = expectedPixel(axis, marker);
            std::vector<Image> images;
            for (const Volume& v : volumes) {
                const SlicePlane plane = slicePlane(v.geometry(), axis);
                EXPECT_EQ(plane.pixelMm, 1.0);
                ASSERT_LT(e.index, plane.sliceCount);
                const std::vector<double> values = extractSlice(v, plane, e.index);
                const double want = phantomValue(marker);
                EXPECT_EQ(values[std::size_t(e.v) * plane.width + e.u], want) << e.u << "," << e.v;
                double sum = 0;
                for (double x : values) sum += x;
                EXPECT_EQ(sum, want);  // and nowhere else in that slice
                images.push_back(renderSliceImage(values, plane, wl, true));
            }
            for (std::size_t n = 1; n < images.size(); ++n) {
                ASSERT_EQ(images[n].width, images[0].width);
                ASSERT_EQ(images[n].height, images[0].height);
                EXPECT_TRUE(images[n].pixels == images[0].pixels) << "volume " << n << " differs from the identity";
            }
        }
    }
}

TEST_F(SliceViewTest, LabelsFollowTheConvention) {
    const VolumeGeometry g = sameAnatomyThreeWays([](const Volume& v, const std::string&) { return v; })[1].geometry();
    const auto labels = [&](SliceAxis axis) {
        const SlicePlane p = slicePlane(g, axis);
        return std::string(p.labels[0]) + p.labels[1] + p.labels[2] + p.labels[3];
    };
    EXPECT_EQ(labels(SliceAxis::Axial), "RLAP");
    EXPECT_EQ(labels(SliceAxis::Coronal), "RLSI");
    EXPECT_EQ(labels(SliceAxis::Sagittal), "APSI");
}

TEST_F(SliceViewTest, LabelsAreDrawnOnlyWhenAsked) {
    VolumeGeometry g;
    g.dims = {64, 64, 3};
    const Volume v(g, std::vector<std::uint8_t>(64 * 64 * 3, 0));
    const SlicePlane plane = slicePlane(v.geometry(), SliceAxis::Axial);
    const std::vector<double> values = extractSlice(v, plane, 1);
    const auto lit = [](const Image& image) {
        long n = 0;
        for (const glm::dvec4& p : image.pixels) n += p.r > 0.5;
        return n;
    };
    EXPECT_EQ(lit(renderSliceImage(values, plane, {100, 50}, false)), 0);
    const Image labelled = renderSliceImage(values, plane, {100, 50}, true);
    EXPECT_GT(lit(labelled), 4 * 10);  // four letters of at least ten pixels each
    // "R" at the left edge's middle: its top-left font pixel is lit (R's first row is 11110).
    EXPECT_GT(labelled.at(2, (64 - 7) / 2).r, 0.5);
}

TEST(WindowLevel, MapsTheWindowEndsExactly) {
    for (const WindowLevel wl : {WindowLevel{80, 40}, WindowLevel{1500, -600}, WindowLevel{2000, 500}, WindowLevel{1, 0.25}}) {
        EXPECT_EQ(wl.map(wl.level - wl.window / 2), 0.0);
        EXPECT_EQ(wl.map(wl.level + wl.window / 2), 1.0);
        EXPECT_EQ(wl.map(wl.level), 0.5);
        EXPECT_EQ(wl.map(wl.level - wl.window), 0.0);  // clamped
        EXPECT_EQ(wl.map(wl.level + wl.window), 1.0);
        EXPECT_DOUBLE_EQ(wl.map(wl.level + wl.window / 4), 0.75);
    }
    const auto preset = [](const char* name) { return *windowPreset(name); };
    EXPECT_EQ(preset("brain").window, 80);
    EXPECT_EQ(preset("brain").level, 40);
    EXPECT_EQ(preset("soft-tissue").window, 400);
    EXPECT_EQ(preset("soft-tissue").level, 40);
    EXPECT_EQ(preset("lung").window, 1500);
    EXPECT_EQ(preset("lung").level, -600);
    EXPECT_EQ(preset("bone").window, 2000);
    EXPECT_EQ(preset("bone").level, 500);
    EXPECT_FALSE(windowPreset("liver"));
}

TEST(Slab, MipMinIpAndAverageOfKnownSlices) {
    // Axial slice k holds 10 * k everywhere, and voxel (2, 3) of slice 6 holds 1000; 1 mm slices.
    VolumeGeometry g;
    g.dims = {5, 6, 10};
    std::vector<float> voxels(5 * 6 * 10);
    for (int k = 0; k < 10; ++k)
        for (int n = 0; n < 30; ++n) voxels[std::size_t(k) * 30 + n] = 10.0f * k;
    voxels[6 * 30 + 3 * 5 + 2] = 1000.0f;
    const Volume v(g, std::move(voxels));
    const SlicePlane plane = slicePlane(v.geometry(), SliceAxis::Axial);
    const auto at = [&](double slab, SlabMode mode, int index, int u, int vv) {
        return extractSlice(v, plane, index, slab, mode)[std::size_t(vv) * plane.width + u];
    };
    // A 3 mm slab around slice 5 holds slices 4, 5, 6.
    EXPECT_EQ(at(3.0, SlabMode::Mip, 5, 0, 0), 60.0);
    EXPECT_EQ(at(3.0, SlabMode::Mip, 5, 2, 3), 1000.0);
    EXPECT_EQ(at(3.0, SlabMode::MinIp, 5, 2, 3), 40.0);
    EXPECT_DOUBLE_EQ(at(3.0, SlabMode::Average, 5, 0, 0), 50.0);
    EXPECT_DOUBLE_EQ(at(3.0, SlabMode::Average, 5, 2, 3), (40.0 + 50.0 + 1000.0) / 3.0);
    // Thinner than two slices: the slice alone. Past the volume's end: only the slices inside count.
    EXPECT_EQ(at(1.9, SlabMode::Mip, 5, 2, 3), 50.0);
    EXPECT_DOUBLE_EQ(at(3.0, SlabMode::Average, 0, 0, 0), 5.0);
    // A 7 mm slab around slice 5 reaches 2..8.
    EXPECT_EQ(at(7.0, SlabMode::Mip, 5, 0, 0), 80.0);
    EXPECT_EQ(at(7.0, SlabMode::MinIp, 5, 0, 0), 20.0);
}

TEST(SlicePlane, AnisotropicVolumesKeepSquarePixelsAndTheirExtent) {
    VolumeGeometry g;
    g.dims = {256, 256, 108};
    g.spacing = {0.957031, 0.957031, 1.5};
    const SlicePlane coronal = slicePlane(g, SliceAxis::Coronal);
    EXPECT_EQ(coronal.pixelMm, 0.957031);
    EXPECT_EQ(coronal.width, 256);
    EXPECT_EQ(coronal.height, static_cast<int>(std::ceil(108 * 1.5 / 0.957031)));  // 162 mm tall, not 108 pixels
    EXPECT_EQ(coronal.sliceCount, 256);
    EXPECT_EQ(slicePlane(g, SliceAxis::Axial).sliceCount, 108);
    EXPECT_EQ(slicePlane(g, SliceAxis::Axial).normalStepMm, 1.5);
}

}  // namespace
}  // namespace volscope
