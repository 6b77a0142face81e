// The DICOM reader: series written here with GDCM's own writer (CT Image Storage / MR Image Storage, one file per slice,
// ImagePositionPatient and ImageOrientationPatient from the volume's geometry, file names shuffled) and read back;
// broken series (a missing slice, uneven spacing, gantry tilt, mixed sizes, truncated files, no DICOM at all); the same
// anatomy stored by NRRD, NIfTI, MetaImage and DICOM in different index orders rendering the same image; and
// the real files Debian's python3-pydicom ships in pydicom/data/test_files.
#include <gtest/gtest.h>

#include <gdcmAttribute.h>
#include <gdcmImage.h>
#include <gdcmImageWriter.h>
#include <gdcmReader.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmWriter.h>
#include <gdcmTrace.h>

#include <signal.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <numeric>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>

#include "core/error.h"
#include "core/generators.h"
#include "io/dicom.h"
#include "io/child_process.h"
#include "io/dicom_structure.h"
#include "io/nrrd_writer.h"
#include "io/volume_reader.h"
#include "render/reference/reference_renderer.h"
#include "test_scenes.h"
#include "test_support.h"

namespace volscope {
namespace {

using test::thrown;

namespace fs = std::filesystem;

// GDCM's writer warns on stderr about defaults it fills in (PhotometricInterpretation ...); the reader silences it
// for itself, the test for the writer.
const bool kQuietGdcm = [] {
    gdcm::Trace::SetWarning(false);
    return true;
}();

class DicomTest : public ::testing::Test {
protected:
    void SetUp() override {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        dir_ = fs::temp_directory_path() / ("volscope_dicom_test_" + std::to_string(::getpid()) + "_" + info->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }
    fs::path folder(const std::string& name) const {
        fs::create_directories(dir_ / name);
        return dir_ / name;
    }

    fs::path dir_;
};

// How a volume is written as a series. Stored value = (data value - intercept) / slope, in the volume's own type
// (or uint16 when `asUInt16`).
struct SeriesSpec {
    std::string uid = "1.2.826.0.1.3680043.9.7433.1.1";
    std::string description = "volscope test series";
    std::string modality = "CT";
    double slope = 1.0, intercept = 0.0;
    bool asUInt16 = false;
    // Position of slice k; by default origin + normal * spacing.z * k.
    std::function<glm::dvec3(int)> position;
    std::function<double(int)> interceptOf;  // per slice, overriding `intercept`
    unsigned seed = 1;  // file-name shuffle
};

// Writes every slice of `v` as one file named IMxxxx in a shuffled order; returns the files by slice index.
std::vector<fs::path> writeSeries(const fs::path& dir, const Volume& v, const SeriesSpec& spec) {
    const VolumeGeometry& g = v.geometry();
    std::vector<int> names(static_cast<std::size_t>(g.dims.z));
    std::iota(names.begin(), names.end(), 0);
    std::shuffle(names.begin(), names.end(), std::mt19937(spec.seed));
    std::vector<fs::path> files;
    const bool ct = spec.modality == "CT";
    for (int k = 0; k < g.dims.z; ++k) {
        gdcm::ImageWriter writer;
        gdcm::Image& image = writer.GetImage();
        image.SetNumberOfDimensions(2);
        image.SetDimension(0, static_cast<unsigned>(g.dims.x));
        image.SetDimension(1, static_cast<unsigned>(g.dims.y));
        const ScalarType type = spec.asUInt16 ? ScalarType::UInt16 : v.scalarType();
        image.SetPixelFormat(type == ScalarType::UInt16  ? gdcm::PixelFormat::UINT16
                             : type == ScalarType::Int16 ? gdcm::PixelFormat::INT16
                                                         : gdcm::PixelFormat::UINT8);
        image.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
        image.SetSpacing(0, g.spacing.x);
        image.SetSpacing(1, g.spacing.y);
        image.SetSpacing(2, g.spacing.z);
        const glm::dvec3 p = spec.position ? spec.position(k) : g.origin + g.direction[2] * (g.spacing.z * k);
        // One coordinate at a time: Image::SetOrigin(const double*) keeps only as many as the image has dimensions.
        for (unsigned c = 0; c < 3; ++c) image.SetOrigin(c, p[static_cast<int>(c)]);
        const double cosines[6] = {g.direction[0].x, g.direction[0].y, g.direction[0].z,
                                   g.direction[1].x, g.direction[1].y, g.direction[1].z};
        image.SetDirectionCosines(cosines);
        const double intercept = spec.interceptOf ? spec.interceptOf(k) : spec.intercept;
        image.SetIntercept(intercept);
        image.SetSlope(spec.slope);

        std::vector<char> bytes;
        const auto append = [&](auto stored) { bytes.insert(bytes.end(), (char*)&stored, (char*)&stored + sizeof stored); };
        for (int j = 0; j < g.dims.y; ++j)
            for (int i = 0; i < g.dims.x; ++i) {
                const double stored = std::round((v.value(i, j, k) - intercept) / spec.slope);
                if (type == ScalarType::UInt16) append(static_cast<std::uint16_t>(stored));
                else if (type == ScalarType::Int16) append(static_cast<std::int16_t>(stored));
                else append(static_cast<std::uint8_t>(stored));
            }
        gdcm::DataElement pixels(gdcm::Tag(0x7fe0, 0x0010));
        pixels.SetByteValue(bytes.data(), static_cast<std::uint32_t>(bytes.size()));
        image.SetDataElement(pixels);

        gdcm::DataSet& ds = writer.GetFile().GetDataSet();
        gdcm::Attribute<0x0008, 0x0016> sopClass;
        sopClass.SetValue(ct ? "1.2.840.10008.5.1.4.1.1.2" : "1.2.840.10008.5.1.4.1.1.4");  // CT / MR Image Storage
        ds.Replace(sopClass.GetAsDataElement());
        gdcm::Attribute<0x0008, 0x0060> modality;
        modality.SetValue(spec.modality);
        ds.Replace(modality.GetAsDataElement());
        gdcm::Attribute<0x0020, 0x000e> series;
        series.SetValue(spec.uid);
        ds.Replace(series.GetAsDataElement());
        gdcm::Attribute<0x0008, 0x103e> description;
        description.SetValue(spec.description);
        ds.Replace(description.GetAsDataElement());

        char name[32];
        std::snprintf(name, sizeof name, "IM%04d", names[static_cast<std::size_t>(k)]);
        const fs::path file = dir / (std::to_string(spec.seed) + name);
        writer.SetFileName(file.c_str());
        EXPECT_TRUE(writer.Write()) << file;
        files.push_back(file);
    }
    return files;
}

void expectSameGeometry(const VolumeGeometry& a, const VolumeGeometry& b) {
    EXPECT_EQ(a.dims, b.dims);
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(a.spacing[c], b.spacing[c], 1e-6) << c;
        EXPECT_NEAR(a.origin[c], b.origin[c], 1e-6) << c;
        for (int r = 0; r < 3; ++r) EXPECT_NEAR(a.direction[c][r], b.direction[c][r], 1e-6) << c << "," << r;
    }
}

// Every voxel of `read` has the value of the voxel of `original` at the same world position, and that position is a
// voxel centre of `original` (1e-6 voxels): the same grid in patient space, however it is indexed.
void expectSameVoxelsInWorld(const Volume& original, const Volume& read) {
    const glm::dmat4 originalFromRead = original.geometry().indexFromWorld() * read.geometry().worldFromIndex();
    long long mismatches = 0;
    for (int k = 0; k < read.dims().z; ++k)
        for (int j = 0; j < read.dims().y; ++j)
            for (int i = 0; i < read.dims().x; ++i) {
                const glm::dvec3 o = glm::dvec3(originalFromRead * glm::dvec4(i, j, k, 1.0));
                const glm::dvec3 r = glm::round(o);
                ASSERT_LT(glm::length(o - r), 1e-6) << i << "," << j << "," << k;
                if (original.value(int(r.x), int(r.y), int(r.z)) != read.value(i, j, k)) ++mismatches;
            }
    EXPECT_EQ(mismatches, 0);
}

// An oblique (rotated 30 degrees about z, then 20 about x) anisotropic Shepp-Logan head, int16.
Volume obliquePhantom(int size = 24) {
    const Volume base = makeSheppLogan(size);
    VolumeGeometry g = base.geometry();
    g.spacing = {0.7, 0.9, 2.5};
    g.origin = {10.25, -20.5, 33.125};
    const glm::dmat4 rotation = glm::rotate(glm::rotate(glm::dmat4(1.0), glm::radians(20.0), glm::dvec3(1, 0, 0)),
                                            glm::radians(30.0), glm::dvec3(0, 0, 1));
    g.direction = glm::dmat3(rotation);
    return Volume(g, base.voxels(), base.valueMapping());
}

fs::path ctHeadPath() {
    for (const fs::path& p : {fs::path("/usr/share/doc/invesalius-examples/examples/Cranium.inv3"),
                             fs::path(VOLSCOPE_SOURCE_DIR) / "data/Cranium.inv3"})
        if (fs::exists(p)) return p;
    return {};
}

// ---------------------------------------------------------------------------------------------------------------
// Round trips

TEST_F(DicomTest, CtHeadRoundTripsThroughAShuffledSeries) {
    const fs::path head = ctHeadPath();
    if (head.empty()) GTEST_SKIP() << "no Cranium.inv3 (apt install invesalius-examples or scripts/fetch-data.sh)";
    const Volume original = readVolume(head);
    const fs::path dir = folder("head");
    SeriesSpec spec;
    spec.intercept = -1024;  // stored uint16 = HU + 1024, as many scanners store CT
    spec.asUInt16 = true;
    spec.description = "CT head";
    writeSeries(dir, original, spec);

    const Volume read = readVolume(dir);
    EXPECT_EQ(read.scalarType(), ScalarType::UInt16);  // the stored type is kept, the rescale is the mapping
    EXPECT_EQ(read.valueMapping().slope, 1.0);
    EXPECT_EQ(read.valueMapping().intercept, -1024.0);
    EXPECT_EQ(read.modality, "CT");
    EXPECT_EQ(read.description, "CT head");
    EXPECT_EQ(read.dims(), original.dims());
    EXPECT_EQ(read.range().min, original.range().min);
    EXPECT_EQ(read.range().max, original.range().max);
    // The .inv3 geometry is left-handed (j toward anterior, k superior). DICOM's slice normal is row x column, so the
    // series comes back right-handed with k reversed: the same grid in patient space, indexed the other way along k.
    const VolumeGeometry& g = read.geometry();
    EXPECT_NEAR(glm::determinant(g.direction), 1.0, 1e-9);
    EXPECT_NEAR(g.spacing.z, original.spacing().z, 1e-6);
    expectSameVoxelsInWorld(original, read);
}

TEST_F(DicomTest, ObliqueAnisotropicPhantomRoundTrips) {
    const Volume original = obliquePhantom();
    const fs::path dir = folder("phantom");
    SeriesSpec spec;
    spec.modality = "MR";
    spec.seed = 7;
    writeSeries(dir, original, spec);
    const Volume read = readVolume(dir);
    EXPECT_EQ(read.scalarType(), ScalarType::Int16);
    EXPECT_EQ(read.modality, "MR");
    expectSameGeometry(read.geometry(), original.geometry());
    EXPECT_TRUE(std::get<std::vector<std::int16_t>>(read.voxels()) ==
                std::get<std::vector<std::int16_t>>(original.voxels()));
}

TEST_F(DicomTest, OneFileOfASeriesIsAOneSliceVolume) {
    const Volume original = obliquePhantom(8);
    const auto files = writeSeries(folder("s"), original, {});
    const Volume slice = readVolume(files[3]);
    EXPECT_EQ(slice.dims(), glm::ivec3(8, 8, 1));
    const glm::dvec3 expected = original.geometry().origin + original.geometry().direction[2] * (2.5 * 3);
    EXPECT_NEAR(glm::length(slice.geometry().origin - expected), 0.0, 1e-6);
    for (int j = 0; j < 8; ++j)
        for (int i = 0; i < 8; ++i) EXPECT_EQ(slice.value(i, j, 0), original.value(i, j, 3));
}

TEST_F(DicomTest, DifferentRescalePerSliceBecomesFloatInDataUnits) {
    const Volume original = obliquePhantom(8);
    SeriesSpec spec;
    spec.interceptOf = [](int k) { return k == 5 ? -100.0 : 0.0; };  // slice 5 stores value + 100
    writeSeries(folder("s"), original, spec);
    const Volume read = readVolume(dir_ / "s");
    EXPECT_EQ(read.scalarType(), ScalarType::Float32);
    EXPECT_EQ(read.valueMapping().slope, 1.0);
    EXPECT_EQ(read.valueMapping().intercept, 0.0);
    for (int k = 0; k < 8; ++k)
        for (int j = 0; j < 8; ++j)
            for (int i = 0; i < 8; ++i) ASSERT_EQ(read.value(i, j, k), original.value(i, j, k)) << i << j << k;
}

// An Enhanced CT object whose frames carry rescales of their own (Pixel Value Transformation in the per-frame
// functional groups), written with its frames in reverse position order: read back sorted, in data units.
TEST_F(DicomTest, EnhancedMultiFramePerFrameRescaleBecomesFloatInDataUnits) {
    const int n = 6, frames = 4;
    const double intercepts[frames] = {-1024.0, -1000.0, -900.0, -1024.0};
    const double slopes[frames] = {1.0, 1.0, 2.0, 1.0};
    const auto dataValue = [](int i, int j, int k) { return -500.0 + 37.0 * i - 11.0 * j + 100.0 * k; };
    const fs::path file = dir_ / "enhanced.dcm";
    {
        gdcm::ImageWriter writer;
        gdcm::Image& image = writer.GetImage();
        image.SetNumberOfDimensions(3);
        for (unsigned d = 0; d < 2; ++d) image.SetDimension(d, n);
        image.SetDimension(2, frames);
        image.SetPixelFormat(gdcm::PixelFormat::INT16);
        image.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
        image.SetSpacing(0, 0.8);
        image.SetSpacing(1, 0.8);
        image.SetSpacing(2, 2.0);
        std::vector<std::int16_t> stored;
        for (int f = 0; f < frames; ++f)  // frame f holds slice k = frames - 1 - f
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i)
                    stored.push_back(static_cast<std::int16_t>(
                        std::lround((dataValue(i, j, frames - 1 - f) - intercepts[f]) / slopes[f])));
        gdcm::DataElement pixels(gdcm::Tag(0x7fe0, 0x0010));
        pixels.SetByteValue(reinterpret_cast<const char*>(stored.data()), static_cast<std::uint32_t>(2 * stored.size()));
        image.SetDataElement(pixels);
        gdcm::Attribute<0x0008, 0x0016> sopClass;
        sopClass.SetValue("1.2.840.10008.5.1.4.1.1.2.1");  // Enhanced CT Image Storage
        writer.GetFile().GetDataSet().Replace(sopClass.GetAsDataElement());
        writer.SetFileName(file.c_str());
        ASSERT_TRUE(writer.Write());
    }
    {
        // GDCM writes the plane positions per frame; put positions in reverse order and a rescale in every frame.
        gdcm::Reader reader;
        reader.SetFileName(file.c_str());
        ASSERT_TRUE(reader.Read());
        gdcm::DataSet& ds = reader.GetFile().GetDataSet();
        gdcm::DataElement groupsElement = ds.GetDataElement(gdcm::Tag(0x5200, 0x9230));
        gdcm::SmartPointer<gdcm::SequenceOfItems> groups = groupsElement.GetValueAsSQ();
        ASSERT_TRUE(groups && groups->GetNumberOfItems() == frames);
        for (int f = 0; f < frames; ++f) {
            gdcm::DataSet& group = groups->GetItem(f + 1).GetNestedDataSet();
            const auto sequenceOf = [](const gdcm::DataSet& item, gdcm::Tag tag) {
                gdcm::SmartPointer<gdcm::SequenceOfItems> sq = new gdcm::SequenceOfItems;
                sq->SetLengthToUndefined();
                gdcm::Item it;
                it.SetVLToUndefined();
                it.SetNestedDataSet(item);
                sq->AddItem(it);
                gdcm::DataElement e(tag);
                e.SetVR(gdcm::VR::SQ);
                e.SetValue(*sq);
                e.SetVLToUndefined();
                return e;
            };
            gdcm::DataSet position;
            gdcm::Attribute<0x0020, 0x0032> ipp;
            ipp.SetValue(0.0, 0);
            ipp.SetValue(0.0, 1);
            ipp.SetValue(2.0 * (frames - 1 - f), 2);
            position.Insert(ipp.GetAsDataElement());
            group.Replace(sequenceOf(position, gdcm::Tag(0x0020, 0x9113)));
            gdcm::DataSet rescale;
            gdcm::Attribute<0x0028, 0x1052> intercept;
            intercept.SetValue(intercepts[f]);
            gdcm::Attribute<0x0028, 0x1053> slope;
            slope.SetValue(slopes[f]);
            rescale.Insert(intercept.GetAsDataElement());
            rescale.Insert(slope.GetAsDataElement());
            group.Replace(sequenceOf(rescale, gdcm::Tag(0x0028, 0x9145)));
        }
        groupsElement.SetValue(*groups);
        ds.Replace(groupsElement);
        gdcm::Writer writer;
        writer.SetFile(reader.GetFile());
        writer.SetFileName(file.c_str());
        ASSERT_TRUE(writer.Write());
    }
    const Volume v = readVolume(file);
    EXPECT_EQ(v.scalarType(), ScalarType::Float32);
    EXPECT_EQ(v.dims(), glm::ivec3(n, n, frames));
    EXPECT_NEAR(v.geometry().spacing.z, 2.0, 1e-9);
    EXPECT_NEAR(v.geometry().origin.z, 0.0, 1e-9);
    for (int k = 0; k < frames; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                // Slope 2 rounds to the nearest even step of the data value.
                const double expected = dataValue(i, j, k);
                ASSERT_NEAR(v.value(i, j, k), expected, k == 1 ? 1.0 : 0.0) << i << "," << j << "," << k;
            }
}

// ---------------------------------------------------------------------------------------------------------------
// The same anatomy from every format: NRRD, NIfTI (sform and qform, RAS), MetaImage and DICOM each store the
// oblique phantom in their own way and with their own index order; read back, each must render the same image.

// `v` stored with new index axis a running along old axis axisOf[a], backwards where reversed[a]: the same voxels
// at the same patient positions, indexed another way.
Volume storedWithAxes(const Volume& v, const glm::ivec3& axisOf, const glm::bvec3& reversed) {
    const VolumeGeometry& g = v.geometry();
    VolumeGeometry out = g;
    for (int a = 0; a < 3; ++a) {
        const int o = axisOf[a];
        out.dims[a] = g.dims[o];
        out.spacing[a] = g.spacing[o];
        out.direction[a] = reversed[a] ? -g.direction[o] : g.direction[o];
    }
    glm::ivec3 first;  // the old index of the new voxel (0,0,0)
    for (int a = 0; a < 3; ++a) first[axisOf[a]] = reversed[a] ? g.dims[axisOf[a]] - 1 : 0;
    out.origin = glm::dvec3(g.worldFromIndex() * glm::dvec4(glm::dvec3(first), 1.0));
    std::vector<std::int16_t> voxels(static_cast<std::size_t>(out.voxelCount()));
    std::size_t n = 0;
    for (int k = 0; k < out.dims.z; ++k)
        for (int j = 0; j < out.dims.y; ++j)
            for (int i = 0; i < out.dims.x; ++i) {
                const glm::ivec3 index(i, j, k);
                glm::ivec3 old;
                for (int a = 0; a < 3; ++a) old[axisOf[a]] = reversed[a] ? out.dims[a] - 1 - index[a] : index[a];
                voxels[n++] = static_cast<std::int16_t>(v.value(old.x, old.y, old.z));
            }
    return Volume(out, std::move(voxels), v.valueMapping());
}

std::string int16Bytes(const Volume& v) {
    const auto& voxels = std::get<std::vector<std::int16_t>>(v.voxels());
    return std::string(reinterpret_cast<const char*>(voxels.data()), voxels.size() * sizeof(std::int16_t));
}

// The unit quaternion (a, b, c, d), a >= 0, of a proper rotation, from its largest component (Shepperd 1978).
std::array<double, 4> quaternionOf(const glm::dmat3& m) {
    const auto r = [&m](int row, int column) { return m[column][row]; };
    const double trace = r(0, 0) + r(1, 1) + r(2, 2);
    std::array<double, 4> q;
    if (trace > r(0, 0) && trace > r(1, 1) && trace > r(2, 2)) {
        const double a = 0.5 * std::sqrt(1.0 + trace);
        q = {a, (r(2, 1) - r(1, 2)) / (4 * a), (r(0, 2) - r(2, 0)) / (4 * a), (r(1, 0) - r(0, 1)) / (4 * a)};
    } else if (r(0, 0) >= r(1, 1) && r(0, 0) >= r(2, 2)) {
        const double b = 0.5 * std::sqrt(1.0 + r(0, 0) - r(1, 1) - r(2, 2));
        q = {(r(2, 1) - r(1, 2)) / (4 * b), b, (r(0, 1) + r(1, 0)) / (4 * b), (r(0, 2) + r(2, 0)) / (4 * b)};
    } else if (r(1, 1) >= r(2, 2)) {
        const double c = 0.5 * std::sqrt(1.0 - r(0, 0) + r(1, 1) - r(2, 2));
        q = {(r(0, 2) - r(2, 0)) / (4 * c), (r(0, 1) + r(1, 0)) / (4 * c), c, (r(1, 2) + r(2, 1)) / (4 * c)};
    } else {
        const double d = 0.5 * std::sqrt(1.0 - r(0, 0) - r(1, 1) + r(2, 2));
        q = {(r(1, 0) - r(0, 1)) / (4 * d), (r(0, 2) + r(2, 0)) / (4 * d), (r(1, 2) + r(2, 1)) / (4 * d), d};
    }
    if (q[0] < 0.0)
        for (double& x : q) x = -x;
    return q;
}

// A NIfTI-1 file (.nii, little-endian int16) with the volume's geometry as the sform (method 3) or as the qform
// quaternion (method 2), both in NIfTI's RAS: x and y of every LPS vector negated.
void writeNifti(const fs::path& path, const Volume& v, bool asQform) {
    const VolumeGeometry& g = v.geometry();
    const glm::dmat3 rasFromLps(glm::dvec3(-1, 0, 0), glm::dvec3(0, -1, 0), glm::dvec3(0, 0, 1));
    const glm::dmat3 direction = rasFromLps * g.direction;
    const glm::dvec3 origin = rasFromLps * g.origin;
    std::string h(352, '\0');
    const auto put = [&h](std::size_t at, auto value) { std::memcpy(&h[at], &value, sizeof value); };
    put(0, std::int32_t{348});
    const std::int16_t dims[8] = {3, std::int16_t(g.dims.x), std::int16_t(g.dims.y), std::int16_t(g.dims.z),
                                  1, 1, 1, 1};
    std::memcpy(&h[40], dims, sizeof dims);
    put(70, std::int16_t{4});   // datatype: int16
    put(72, std::int16_t{16});  // bitpix
    // The qform's rotation is proper; a left-handed grid sets qfac = pixdim[0] = -1, which flips the third axis.
    const double qfac = glm::determinant(direction) < 0.0 ? -1.0 : 1.0;
    const float pixdim[8] = {float(qfac), float(g.spacing.x), float(g.spacing.y), float(g.spacing.z), 1, 1, 1, 1};
    std::memcpy(&h[76], pixdim, sizeof pixdim);
    put(108, 352.0f);  // vox_offset
    put(112, 1.0f);    // scl_slope
    h[123] = 2;        // xyzt_units: mm
    if (asQform) {
        put(252, std::int16_t{1});
        glm::dmat3 rotation = direction;
        rotation[2] *= qfac;
        const auto [a, b, c, d] = quaternionOf(rotation);
        EXPECT_GT(a, 0.1) << path << ": nifti1_io recovers a = sqrt(1 - b^2 - c^2 - d^2), imprecise near 0";
        put(256, float(b)), put(260, float(c)), put(264, float(d));
        put(268, float(origin.x)), put(272, float(origin.y)), put(276, float(origin.z));
    } else {
        put(254, std::int16_t{1});
        for (int r = 0; r < 3; ++r) {
            const float row[4] = {float(direction[0][r] * g.spacing.x), float(direction[1][r] * g.spacing.y),
                                  float(direction[2][r] * g.spacing.z), float(origin[r])};
            std::memcpy(&h[280 + 16 * std::size_t(r)], row, sizeof row);
        }
    }
    std::memcpy(&h[344], "n+1", 4);
    std::ofstream(path, std::ios::binary) << h << int16Bytes(v);
}

// A MetaImage (.mha, header and data in one file) in LPS, TransformMatrix holding each axis's direction in turn.
void writeMetaImage(const fs::path& path, const Volume& v) {
    const VolumeGeometry& g = v.geometry();
    std::ostringstream header;
    header.precision(17);
    header << "ObjectType = Image\nNDims = 3\nDimSize = " << g.dims.x << " " << g.dims.y << " " << g.dims.z
           << "\nElementType = MET_SHORT\nElementSpacing = " << g.spacing.x << " " << g.spacing.y << " "
           << g.spacing.z << "\nOffset = " << g.origin.x << " " << g.origin.y << " " << g.origin.z
           << "\nTransformMatrix =";
    for (int a = 0; a < 3; ++a)
        for (int c = 0; c < 3; ++c) header << " " << g.direction[a][c];
    header << "\nBinaryDataByteOrderMSB = False\nElementDataFile = LOCAL\n";
    std::ofstream(path, std::ios::binary) << header.str() << int16Bytes(v);
}

TEST_F(DicomTest, SameAnatomyRendersTheSameFromEveryFormat) {
    // The oblique phantom with a bright block at one corner, so that a mirrored or turned volume looks different.
    const Volume phantom = obliquePhantom(20);
    VolumeGeometry g = phantom.geometry();
    std::vector<std::int16_t> voxels = std::get<std::vector<std::int16_t>>(phantom.voxels());
    for (int k = 3; k < 7; ++k)
        for (int j = 4; j < 8; ++j)
            for (int i = 12; i < 16; ++i) voxels[phantom.index(i, j, k)] = 1000;
    const Volume original(g, std::move(voxels));

    const Volume reversedI = storedWithAxes(original, {0, 1, 2}, {true, false, false});   // left-handed
    const Volume cycled = storedWithAxes(original, {2, 0, 1}, {false, false, false});      // k, i, j
    const Volume turned = storedWithAxes(original, {1, 0, 2}, {false, true, true});        // j, -i, -k
    struct Stored {
        std::string what;
        fs::path path;
    };
    std::vector<Stored> stored;
    const auto add = [&](const std::string& what, const fs::path& path) { stored.push_back({what, path}); };
    // NIfTI keeps its geometry in float32, which moves positions by about 1e-6 mm and the image by about as much;
    // the other formats carry it in full (decimal text with 17 digits, or DICOM's DS strings of 16 characters).
    const auto tolerance = [](const Stored& s) { return s.path.extension() == ".nii" ? 1e-5 : 1e-12; };
    writeNrrd(original, dir_ / "original.nrrd", false);
    add("NRRD", dir_ / "original.nrrd");
    writeNrrd(turned, dir_ / "turned.nrrd", true);
    add("NRRD, axes j,-i,-k", dir_ / "turned.nrrd");
    writeNifti(dir_ / "reversed-sform.nii", reversedI, false);
    add("NIfTI sform, i reversed", dir_ / "reversed-sform.nii");
    writeNifti(dir_ / "reversed-qform.nii", reversedI, true);
    add("NIfTI qform (qfac -1), i reversed", dir_ / "reversed-qform.nii");
    writeNifti(dir_ / "cycled-qform.nii", cycled, true);
    add("NIfTI qform, axes k,i,j", dir_ / "cycled-qform.nii");
    writeMetaImage(dir_ / "cycled.mha", cycled);
    add("MetaImage, axes k,i,j", dir_ / "cycled.mha");
    writeMetaImage(dir_ / "turned.mha", turned);
    add("MetaImage, axes j,-i,-k", dir_ / "turned.mha");
    writeSeries(folder("series"), original, {});
    add("DICOM series", dir_ / "series");
    SeriesSpec againstNormal;
    againstNormal.seed = 3;
    writeSeries(folder("reversed-series"), reversedI, againstNormal);  // positions run against row x column
    add("DICOM series, i reversed", dir_ / "reversed-series");

    // Shaded and semi-transparent, so that the gradient's direction (the lighting) must come through too.
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {150.0, 0.0}, {400.0, 0.08}, {1000.0, 0.4}};
    tf.colorPoints = {{0.0, {0.2, 0.3, 0.9}}, {400.0, {0.9, 0.6, 0.3}}, {1000.0, {1.0, 1.0, 1.0}}};
    RenderSettings settings;
    settings.width = settings.height = 40;
    settings.stepVoxels = 0.5;
    settings.threads = 2;
    const auto render = [&](const Volume& v, const Camera& camera) {
        Scene scene(std::make_shared<const Volume>(v), tf);
        RenderStats stats;
        return ReferenceRenderer().render(scene, camera, settings, stats);
    };
    for (const auto& [azimuth, elevation] : {std::pair{0.0, 0.0}, std::pair{130.0, -35.0}}) {
        // The anatomical framing (frameVolume: the patient's front, superior up) depends on the patient box only.
        const Camera camera = test::orbitCamera(g, azimuth, elevation);
        const Image expected = render(original, camera);
        // The test can fail: the phantom mirrored left-right in patient space renders visibly differently.
        const Volume mirrored(g, reversedI.voxels());
        const double mirroredRmse = compareImages(render(mirrored, camera), expected).rmse;
        EXPECT_GT(mirroredRmse, 0.01);
        for (const Stored& s : stored) {
            const Volume read = readVolume(s.path);
            const ImageDifference d = compareImages(render(read, camera), expected);
            std::printf("az %g el %g, %-34s RMSE %.3g, max %.3g (mirrored: RMSE %.3g)\n", azimuth, elevation,
                        s.what.c_str(), d.rmse, d.maxAbs, mirroredRmse);
            EXPECT_LT(d.rmse, tolerance(s)) << s.what;
            EXPECT_LT(d.maxAbs, 10 * tolerance(s)) << s.what;
        }
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Several series, broken series

TEST_F(DicomTest, TwoSeriesInOneFolder) {
    const fs::path dir = folder("two");
    SeriesSpec big;
    big.uid = "1.2.3.4.1";
    big.description = "big";
    writeSeries(dir, obliquePhantom(12), big);
    SeriesSpec small;
    small.uid = "1.2.3.4.2";
    small.description = "small";
    small.seed = 2;
    writeSeries(dir, makeSheppLogan(6), small);

    const auto series = listDicomSeries(dir);
    ASSERT_EQ(series.size(), 2u);
    EXPECT_EQ(series[0].uid, "1.2.3.4.1");  // largest first
    EXPECT_EQ(series[0].sliceCount, 12);
    EXPECT_EQ(series[0].rows, 12);
    EXPECT_EQ(series[0].description, "big");
    EXPECT_EQ(series[1].uid, "1.2.3.4.2");
    EXPECT_EQ(series[1].sliceCount, 6);
    EXPECT_EQ(series[1].modality, "CT");

    EXPECT_EQ(readVolume(dir).dims().z, 12);
    ReadOptions options;
    options.dicomSeries = "1.2.3.4.2";
    const Volume small6 = readVolume(dir, options);
    EXPECT_EQ(small6.dims(), glm::ivec3(6));
    EXPECT_EQ(small6.description, "small");
    options.dicomSeries = "9.9";
    EXPECT_NE(thrown<FileError>([&] { readVolume(dir, options); }).find("no series with SeriesInstanceUID 9.9"),
              std::string::npos);
}

TEST_F(DicomTest, MissingSliceIsNamed) {
    const fs::path dir = folder("gap");
    const auto files = writeSeries(dir, obliquePhantom(10), {});
    fs::remove(files[4]);
    const std::string message = thrown<DamagedFile>([&] { readVolume(dir); });
    EXPECT_NE(message.find("missing slice"), std::string::npos) << message;
    EXPECT_NE(message.find(files[3].filename().string() + " and " + files[5].filename().string()), std::string::npos)
        << message;
    EXPECT_NE(message.find("1 slice missing"), std::string::npos) << message;
}

TEST_F(DicomTest, NonUniformSpacingIsRefused) {
    const Volume v = obliquePhantom(10);
    SeriesSpec spec;
    // Slices 6.. are 0.4 mm further on: one gap of 2.9 mm among 2.5 mm gaps.
    spec.position = [&](int k) { return v.geometry().origin + v.geometry().direction[2] * (2.5 * k + (k >= 6 ? 0.4 : 0.0)); };
    const auto files = writeSeries(folder("uneven"), v, spec);
    const std::string message = thrown<DamagedFile>([&] { readVolume(dir_ / "uneven"); });
    EXPECT_NE(message.find("non-uniform slice spacing: 2.9"), std::string::npos) << message;
    EXPECT_NE(message.find(files[5].filename().string() + " and " + files[6].filename().string()), std::string::npos)
        << message;
}

// A series acquired with the gantry tilted 15 degrees: each slice steps 2.5 mm along the normal and
// tan(15 deg) * 2.5 mm along the column direction. The slices sample a field linear in patient space, so the
// resampled volume must hold that field at each of its own voxel centres (bilinear interpolation is exact for a
// linear field; only the int16 rounding remains, at most 1 stored unit), and voxels no slice covers hold air.
TEST_F(DicomTest, GantryTiltIsResampledAlongTheNormal) {
    const Volume base = obliquePhantom(12);
    const VolumeGeometry& g = base.geometry();
    const double step = 2.5, shift = step * std::tan(glm::radians(15.0));
    const auto slicePosition = [&](int k) { return g.origin + g.direction[2] * (step * k) + g.direction[1] * (shift * k); };
    const auto field = [](const glm::dvec3& p) { return 3.0 * p.x - 2.0 * p.y + 5.0 * p.z + 100.0; };
    std::vector<std::int16_t> voxels;
    for (int k = 0; k < g.dims.z; ++k)
        for (int j = 0; j < g.dims.y; ++j)
            for (int i = 0; i < g.dims.x; ++i)
                voxels.push_back(static_cast<std::int16_t>(std::lround(
                    field(slicePosition(k) + g.direction[0] * (g.spacing.x * i) + g.direction[1] * (g.spacing.y * j)))));
    const Volume acquired(g, std::move(voxels), ValueMapping{});
    SeriesSpec spec;
    spec.position = slicePosition;
    writeSeries(folder("tilt"), acquired, spec);

    const Volume v = readVolume(dir_ / "tilt");
    const VolumeGeometry& r = v.geometry();
    ASSERT_EQ(v.notes.size(), 1u);
    EXPECT_NE(v.notes.front().find("gantry tilt of 15 degrees resampled"), std::string::npos) << v.notes.front();
    EXPECT_NEAR(r.spacing.z, step, 1e-6);
    for (int c = 0; c < 3; ++c)
        for (int e = 0; e < 3; ++e) EXPECT_NEAR(r.direction[c][e], g.direction[c][e], 1e-6);
    // The last slice is shifted 11 * 0.67 mm = 8.2 pixels of 0.9 mm along the columns: 9 more rows.
    EXPECT_EQ(r.dims, glm::ivec3(g.dims.x, g.dims.y + 9, g.dims.z));
    const double lowest = acquired.range().min;
    int covered = 0, padded = 0;
    for (int k = 0; k < r.dims.z; ++k)
        for (int j = 0; j < r.dims.y; ++j)
            for (int i = 0; i < r.dims.x; ++i) {
                const glm::dvec3 p = glm::dvec3(r.worldFromIndex() * glm::dvec4(i, j, k, 1.0));
                // Where this voxel sits in its own acquired slice, in pixels along the column direction.
                const double row = glm::dot(p - slicePosition(k), g.direction[1]) / g.spacing.y;
                if (row < -0.5 || row > g.dims.y - 0.5) {
                    EXPECT_EQ(v.value(i, j, k), lowest) << i << "," << j << "," << k;
                    ++padded;
                } else if (row >= 0 && row <= g.dims.y - 1) {
                    EXPECT_NEAR(v.value(i, j, k), field(p), 1.0 + 1e-6) << i << "," << j << "," << k;
                    ++covered;
                }
            }
    EXPECT_GT(covered, g.dims.x * g.dims.y * g.dims.z * 9 / 10);
    EXPECT_GT(padded, 0);
}

// Positions that drift sideways but not along one line are not a tilted acquisition: refused, naming the slice.
TEST_F(DicomTest, SlicesOffAStraightLineAreRefused) {
    const Volume v = obliquePhantom(10);
    SeriesSpec spec;
    spec.position = [&](int k) {
        const VolumeGeometry& g = v.geometry();
        return g.origin + g.direction[2] * (2.5 * k) + g.direction[1] * (k == 4 ? 3.0 : 0.0);
    };
    writeSeries(folder("crooked"), v, spec);
    const std::string message = thrown<DamagedFile>([&] { readVolume(dir_ / "crooked"); });
    EXPECT_NE(message.find("slice positions do not lie on a straight line"), std::string::npos) << message;
    EXPECT_NE(message.find("3 mm off the line"), std::string::npos) << message;
}

TEST_F(DicomTest, MixedSizesAreRefused) {
    const fs::path dir = folder("mixed");
    writeSeries(dir, makeSheppLogan(8), {});
    SeriesSpec other;
    other.seed = 3;
    other.position = [](int k) { return glm::dvec3(0, 0, 100.0 + k); };
    writeSeries(dir, makeSheppLogan(6), other);
    EXPECT_NE(thrown<DamagedFile>([&] { readVolume(dir); }).find("mixed image sizes"), std::string::npos);
}

TEST_F(DicomTest, FolderWithoutDicom) {
    const fs::path empty = folder("empty");
    EXPECT_EQ(thrown<FileError>([&] { readVolume(empty); }), empty.string() + ": no DICOM image files");
    const fs::path text = folder("text");
    std::ofstream(text / "README.txt") << "not an image\n";
    std::ofstream(text / "notes.dcm") << "not DICOM either, whatever the name says\n";
    EXPECT_EQ(thrown<FileError>([&] { readVolume(text); }), text.string() + ": no DICOM image files");
    EXPECT_EQ(thrown<FileError>([&] { listDicomSeries(text); }), text.string() + ": no DICOM image files");
    // A file named .dcm that is not DICOM: no reader takes it.
    EXPECT_NE(thrown<NotMyFormat>([&] { readVolume(text / "notes.dcm"); }).find("not a volume volscope can read"),
              std::string::npos);
}

TEST_F(DicomTest, TruncatedFilesAreNamed) {
    const fs::path dir = folder("cut");
    const auto files = writeSeries(dir, obliquePhantom(10), {});
    fs::resize_file(files[2], fs::file_size(files[2]) - 50);  // inside the pixel data
    std::string message = thrown<DamagedFile>([&] { readVolume(dir); });
    EXPECT_EQ(message.find(files[2].string() + ": pixel data is truncated"), 0u) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos);
    fs::remove(files[2]);
    fs::resize_file(files[7], 200);  // inside the header: the preamble is all that is left
    message = thrown<DamagedFile>([&] { readVolume(dir); });
    EXPECT_EQ(message.find(files[7].string() + ": "), 0u) << message;
    message = thrown<DamagedFile>([&] { readVolume(files[7]); });
    EXPECT_EQ(message.find(files[7].string() + ": "), 0u) << message;
}

// ---------------------------------------------------------------------------------------------------------------
// pydicom's test files

const fs::path kPydicomFiles = "/usr/lib/python3/dist-packages/pydicom/data/test_files";

#define REQUIRE_PYDICOM_FILES()                                                                         \
    if (!fs::exists(kPydicomFiles))                                                                     \
    GTEST_SKIP() << kPydicomFiles << " is absent (apt install python3-pydicom, scripts/install-deps.sh)"

// Expected numbers from the raw PixelData bytes, unpacked with pydicom and struct (Debian's python3 has no numpy):
//   d = pydicom.dcmread(f); v = struct.unpack('<%dh' % (len(d.PixelData) // 2), d.PixelData)
// CT_small: 128 x 128 int16, stored 128..2191, first 175, 180, last 909, RescaleIntercept -1024.
// MR_small: 64 x 64 int16, stored 127..2145, first 905, 1019, last 862, no rescale.
// rtdose:   10 x 10 x 15 uint32, stored 795000..1254000, first 1249000, last 799000, DoseGridScaling 1e-6,
//           PixelSpacing 10 10, GridFrameOffsetVector 0, 5, ... 70.
TEST(PydicomFiles, CtSmall) {
    REQUIRE_PYDICOM_FILES();
    const Volume v = readVolume(kPydicomFiles / "CT_small.dcm");
    EXPECT_EQ(v.dims(), glm::ivec3(128, 128, 1));
    EXPECT_EQ(v.scalarType(), ScalarType::Int16);
    EXPECT_EQ(v.modality, "CT");
    EXPECT_EQ(v.value(0, 0, 0), 175 - 1024);
    EXPECT_EQ(v.value(1, 0, 0), 180 - 1024);
    EXPECT_EQ(v.value(127, 127, 0), 909 - 1024);
    EXPECT_EQ(v.range().min, 128 - 1024);
    EXPECT_EQ(v.range().max, 2191 - 1024);
    EXPECT_NEAR(v.spacing().x, 0.661468, 1e-9);
    EXPECT_NEAR(v.geometry().origin.x, -158.135803, 1e-9);
    EXPECT_NEAR(v.geometry().origin.z, -75.699997, 1e-9);
}

TEST(PydicomFiles, MrSmallInEveryTransferSyntax) {
    REQUIRE_PYDICOM_FILES();
    const Volume reference = readVolume(kPydicomFiles / "MR_small.dcm");
    EXPECT_EQ(reference.dims(), glm::ivec3(64, 64, 1));
    EXPECT_EQ(reference.value(0, 0, 0), 905);
    EXPECT_EQ(reference.value(1, 0, 0), 1019);
    EXPECT_EQ(reference.value(63, 63, 0), 862);
    EXPECT_EQ(reference.range().min, 127);
    EXPECT_EQ(reference.range().max, 2145);
    EXPECT_NEAR(reference.spacing().y, 0.3125, 1e-12);
    // Big-endian, implicit VR, RLE, JPEG 2000 lossless, JPEG-LS lossless, deflate-free padding: the same pixels.
    for (const char* name : {"MR_small_bigendian.dcm", "MR_small_expb.dcm", "MR_small_implicit.dcm", "MR_small_RLE.dcm",
                             "MR_small_jp2klossless.dcm", "MR_small_jpeg_ls_lossless.dcm", "MR_small_padded.dcm"}) {
        SCOPED_TRACE(name);
        const Volume v = readVolume(kPydicomFiles / name);
        expectSameGeometry(v.geometry(), reference.geometry());
        EXPECT_TRUE(std::get<std::vector<std::int16_t>>(v.voxels()) ==
                    std::get<std::vector<std::int16_t>>(reference.voxels()));
    }
}

TEST(PydicomFiles, RtDoseMultiFrame) {
    REQUIRE_PYDICOM_FILES();
    const Volume v = readVolume(kPydicomFiles / "rtdose.dcm");
    EXPECT_EQ(v.dims(), glm::ivec3(10, 10, 15));
    EXPECT_EQ(v.scalarType(), ScalarType::Float32);  // uint32 kept as float32: every value is exact below 2^24
    EXPECT_DOUBLE_EQ(v.valueMapping().slope, 1e-6);
    EXPECT_DOUBLE_EQ(v.value(0, 0, 0), 1249000 * 1e-6);
    EXPECT_DOUBLE_EQ(v.value(9, 9, 14), 799000 * 1e-6);
    EXPECT_NEAR(v.spacing().z, 5.0, 1e-9);
    EXPECT_NEAR(v.spacing().x, 10.0, 1e-9);
    EXPECT_NEAR(v.geometry().origin.z, -761.87, 1e-9);
    for (const char* name : {"rtdose_expb.dcm", "rtdose_rle.dcm"}) {
        SCOPED_TRACE(name);
        const Volume other = readVolume(kPydicomFiles / name);
        expectSameGeometry(other.geometry(), v.geometry());
        EXPECT_TRUE(std::get<std::vector<float>>(other.voxels()) == std::get<std::vector<float>>(v.voxels()));
    }
}

TEST(PydicomFiles, CompressedCtSlices) {
    REQUIRE_PYDICOM_FILES();
    // JPEG 2000 (14 of 16 bits, signed, RescaleIntercept -1024): only the size and rescale can be checked here
    // without a second JPEG 2000 decoder.
    const Volume v = readVolume(kPydicomFiles / "693_J2KI.dcm");
    EXPECT_EQ(v.dims(), glm::ivec3(512, 512, 1));
    EXPECT_EQ(v.valueMapping().intercept, -1024);
    EXPECT_EQ(v.modality, "CT");
}

TEST(PydicomFiles, NonImagesAndDamageAreRefusedByName) {
    REQUIRE_PYDICOM_FILES();
    const std::pair<const char*, const char*> cases[] = {
        {"rtplan.dcm", "not an image (RT Plan Storage"},
        {"rtstruct.dcm", "not an image"},
        {"test-SR.dcm", "not an image"},
        {"waveform_ecg.dcm", "not an image"},
        {"SC_rgb.dcm", "colour image"},
        {"SC_rgb_jpeg_dcmtk.dcm", "colour image"},
        {"SC_rgb_rle_2frame.dcm", "colour image"},
        {"MR_truncated.dcm", "pixel data is truncated: expected 8192 bytes, found 8130"},
        {"rtdose_1frame.dcm", "RT Dose without NumberOfFrames"},
        {"liver_1frame.dcm", "SINGLEBIT"},
        {"rtplan_truncated.dcm", "(300a,00b0) at byte 1418 declares 976 bytes, but the file has only 711 left"},
    };
    for (const auto& [name, problem] : cases) {
        const fs::path path = kPydicomFiles / name;
        if (!fs::exists(path)) continue;  // Debian trims some of pydicom's files
        SCOPED_TRACE(name);
        const std::string message = thrown<FileError>([&] { readVolume(path); });
        EXPECT_EQ(message.find(path.string() + ": "), 0u) << message;
        EXPECT_NE(message.find(problem), std::string::npos) << message;
        EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
}


// The structure walk (io/dicom_structure.h) on bytes built here: a writer of data elements in one encoding.
class DicomBytes {
public:
    explicit DicomBytes(io::DicomEncoding e = {}) : e_(e) {}
    DicomBytes& preamble() {
        bytes_.assign(128, '\0');
        bytes_ += "DICM";
        return *this;
    }
    // The file meta group (always explicit VR little endian) naming the data set's transfer syntax.
    DicomBytes& fileMeta(std::string uid) {
        const io::DicomEncoding data = e_;
        e_ = {};
        if (uid.size() % 2) uid += '\0';
        element(0x0002, 0x0000, "UL", std::string("\x0c\0\0\0", 4));  // the length of what follows
        element(0x0002, 0x0010, "UI", uid);
        e_ = data;
        return *this;
    }
    // A header with the given length (0xffffffff: undefined), followed by nothing.
    DicomBytes& header(std::uint16_t g, std::uint16_t el, const std::string& vr, std::uint32_t length) {
        u16(g), u16(el);
        const bool item = g == 0xfffe;
        if (!e_.explicitVr || item) return u32(length);
        bytes_ += vr;
        const bool longForm = vr == "OB" || vr == "OW" || vr == "SQ" || vr == "UN" || vr == "UT";
        return longForm ? (u16(0), u32(length)) : u16(static_cast<std::uint16_t>(length));
    }
    DicomBytes& element(std::uint16_t g, std::uint16_t el, const std::string& vr, const std::string& value) {
        header(g, el, vr, static_cast<std::uint32_t>(value.size()));
        bytes_ += value;
        return *this;
    }
    DicomBytes& item(std::uint32_t length = kUndefined) { return header(0xfffe, 0xe000, "", length); }
    DicomBytes& itemEnd() { return header(0xfffe, 0xe00d, "", 0); }
    DicomBytes& sequenceEnd() { return header(0xfffe, 0xe0dd, "", 0); }
    DicomBytes& raw(const std::string& b) {
        bytes_ += b;
        return *this;
    }
    std::size_t size() const { return bytes_.size(); }
    const std::string& bytes() const { return bytes_; }

    // The walk's verdict: "" when the structure is sound.
    std::string problem() const {
        std::istringstream in(bytes_);
        const io::DicomStructure s = io::walkDicomStructure(in, bytes_.size());
        return s.problem.value_or("");
    }

    static constexpr std::uint32_t kUndefined = 0xffffffffu;

private:
    DicomBytes& u16(std::uint16_t v) {
        const char b[2] = {static_cast<char>(v & 0xff), static_cast<char>(v >> 8)};
        bytes_ += e_.bigEndian ? std::string{b[1], b[0]} : std::string{b[0], b[1]};
        return *this;
    }
    DicomBytes& u32(std::uint32_t v) {
        return e_.bigEndian ? (u16(static_cast<std::uint16_t>(v >> 16)), u16(static_cast<std::uint16_t>(v)))
                            : (u16(static_cast<std::uint16_t>(v)), u16(static_cast<std::uint16_t>(v >> 16)));
    }
    io::DicomEncoding e_;
    std::string bytes_;
};

const std::string kExplicitLittle = "1.2.840.10008.1.2.1", kImplicitLittle = "1.2.840.10008.1.2",
                  kExplicitBig = "1.2.840.10008.1.2.2", kJpegBaseline = "1.2.840.10008.1.2.4.50";

// Nested sequences of defined and undefined length, a private UN sequence and native pixel data, in one encoding.
DicomBytes soundDataSet(io::DicomEncoding e, const std::string& uid) {
    DicomBytes d(e);
    d.preamble().fileMeta(uid).element(0x0008, 0x0060, "CS", "CT");
    // A defined-length sequence holding one defined-length item of one element (8 + 10 bytes).
    d.header(0x0008, 0x1140, "SQ", 8 + 8 + 2 + (e.explicitVr ? 0 : 2)).item(8 + 2 + (e.explicitVr ? 0 : 2));
    d.element(0x0008, 0x1150, "UI", e.explicitVr ? "12" : "1234");
    // An undefined-length sequence of two undefined-length items, the second holding a sequence of its own.
    d.header(0x0040, 0x0275, "SQ", DicomBytes::kUndefined);
    d.item().element(0x0040, 0x0007, "LO", "AB").itemEnd();
    d.item().header(0x0040, 0x0008, "SQ", DicomBytes::kUndefined).item().itemEnd().sequenceEnd().itemEnd();
    d.sequenceEnd();
    d.element(0x7fe0, 0x0010, "OW", std::string(8, '\x01'));
    return d;
}

// A raw deflate stream (RFC 1951), as the Deflated Explicit VR Little Endian syntax stores its data set.
std::string rawDeflate(const std::string& bytes) {
    z_stream z{};
    deflateInit2(&z, Z_BEST_COMPRESSION, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY);
    std::string out(deflateBound(&z, static_cast<uLong>(bytes.size())), '\0');
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
    z.avail_in = static_cast<uInt>(bytes.size());
    z.next_out = reinterpret_cast<Bytef*>(out.data());
    z.avail_out = static_cast<uInt>(out.size());
    deflate(&z, Z_FINISH);
    out.resize(z.total_out);
    deflateEnd(&z);
    return out;
}

// A sound structure whose native pixel data is shorter than Rows x Columns says: GDCM would copy the image's size
// out of the shorter element (found by fuzzing, as a heap overflow under AddressSanitizer).
TEST_F(DicomTest, PixelDataShorterThanTheImageIsRefused) {
    const auto us = [](std::uint16_t v) { return std::string{static_cast<char>(v & 0xff), static_cast<char>(v >> 8)}; };
    DicomBytes d;
    d.preamble().fileMeta(kExplicitLittle);
    d.element(0x0008, 0x0016, "UI", std::string("1.2.840.10008.5.1.4.1.1.2") + '\0').element(0x0008, 0x0060, "CS", "CT");
    d.element(0x0028, 0x0002, "US", us(1)).element(0x0028, 0x0004, "CS", "MONOCHROME2 ");
    d.element(0x0028, 0x0010, "US", us(260)).element(0x0028, 0x0011, "US", us(3));
    d.element(0x0028, 0x0100, "US", us(16)).element(0x0028, 0x0101, "US", us(16));
    d.element(0x0028, 0x0102, "US", us(15)).element(0x0028, 0x0103, "US", us(1));
    d.element(0x7fe0, 0x0010, "OW", std::string(24, '\x02'));
    ASSERT_EQ(d.problem(), "");
    const fs::path path = folder("short") / "short.dcm";
    std::ofstream(path, std::ios::binary) << d.bytes();
    EXPECT_EQ(thrown<DamagedFile>([&] { readVolume(path); }),
              path.string() + ": pixel data is truncated: expected 1560 bytes for 3 x 260 x 1, found 24");
}

TEST(DicomStructure, SoundFilesPassInEveryEncoding) {
    EXPECT_EQ(soundDataSet({true, false, false}, kExplicitLittle).problem(), "");
    EXPECT_EQ(soundDataSet({false, false, false}, kImplicitLittle).problem(), "");
    EXPECT_EQ(soundDataSet({true, true, false}, kExplicitBig).problem(), "");
    // Encapsulated pixel data: an empty offset table and two fragments up to the sequence delimiter.
    DicomBytes jpeg;
    jpeg.preamble().fileMeta(kJpegBaseline).element(0x0008, 0x0060, "CS", "CT");
    jpeg.header(0x7fe0, 0x0010, "OB", DicomBytes::kUndefined).item(0).item(4).raw("abcd").item(2).raw("ef").sequenceEnd();
    EXPECT_EQ(jpeg.problem(), "");
    // An undefined-length UN holds an implicit VR sequence, whatever the file's syntax (PS3.5 §6.2.2).
    DicomBytes un;
    un.preamble().fileMeta(kExplicitLittle).header(0x0009, 0x1010, "UN", DicomBytes::kUndefined);
    un.raw(DicomBytes({false, false, false}).item().element(0x0009, 0x1011, "", "ab").itemEnd().sequenceEnd().bytes());
    EXPECT_EQ(un.problem(), "");
}

// Every problem below reached GDCM before this walk existed; the first two made it abort or allocate 1.4 GB.
TEST(DicomStructure, BrokenStructureIsRefusedWithWhereAndWhat) {
    const std::string sound = soundDataSet({true, false, false}, kExplicitLittle).bytes();
    const auto walk = [](const std::string& bytes) {
        std::istringstream in(bytes);
        return io::walkDicomStructure(in, bytes.size()).problem.value_or("");
    };
    // The file meta group cut short, or with nothing after it: GDCM 3.0.21 asserts.
    EXPECT_CONTAINS(walk(sound.substr(0, 150)), "cut short");
    EXPECT_CONTAINS(walk(DicomBytes().preamble().fileMeta(kExplicitLittle).bytes()),
                    "no data set after the file meta information");
    EXPECT_CONTAINS(walk(DicomBytes().preamble().raw(std::string(8, 'x')).bytes()), "no file meta information");
    // A length past the end of the file, of its item, of its sequence.
    DicomBytes huge;
    huge.preamble().fileMeta(kExplicitLittle).header(0x0010, 0x0010, "UT", 1431655765u).raw("Doe^John");
    EXPECT_EQ(huge.problem(), "(0010,0010) at byte " + std::to_string(huge.size() - 8) +
                                  " declares 1431655765 bytes, but the file has only 8 left");
    DicomBytes longItem;
    longItem.preamble().fileMeta(kExplicitLittle).header(0x0008, 0x1140, "SQ", 16).item(400).raw(std::string(8, 'a'));
    EXPECT_CONTAINS(longItem.problem(), "(fffe,e000) at byte");
    EXPECT_CONTAINS(longItem.problem(), "declares 400 bytes, but its sequence has only 8 left");
    DicomBytes pixels;
    pixels.preamble().fileMeta(kExplicitLittle).header(0x7fe0, 0x0010, "OW", 8192).raw(std::string(100, 'p'));
    EXPECT_EQ(pixels.problem(), "pixel data is truncated: expected 8192 bytes, found 100");
    // The same inside a deflated data set, which is inflated and walked (GDCM allocated 1.9 GB for a fuzzed one).
    const std::string deflated = "1.2.840.10008.1.2.1.99";
    const std::string inner = DicomBytes().element(0x0008, 0x0060, "CS", "CT").header(0x0010, 0x0010, "UT", 1900000000u)
                                  .raw("Doe^John").bytes();
    EXPECT_EQ(DicomBytes().preamble().fileMeta(deflated).raw(rawDeflate(inner)).problem(),
              "(0010,0010) at byte 22 declares 1900000000 bytes, but the file has only 8 left");
    EXPECT_EQ(DicomBytes().preamble().fileMeta(deflated).raw(rawDeflate(inner.substr(0, 10))).problem(), "");
    EXPECT_CONTAINS(DicomBytes().preamble().fileMeta(deflated).raw(rawDeflate(inner).substr(0, 12)).problem(),
                    "the deflated data set cannot be inflated");
    // Undefined length where only sequences and pixel data may have it; items and delimiters out of place.
    DicomBytes undefined;
    undefined.preamble().fileMeta(kExplicitLittle).header(0x0010, 0x0010, "UT", DicomBytes::kUndefined).raw("abcdefgh");
    EXPECT_CONTAINS(undefined.problem(), "(0010,0010) (UT) at byte");
    EXPECT_CONTAINS(undefined.problem(), "has undefined length, which only sequences and pixel data may have");
    DicomBytes stray;
    stray.preamble().fileMeta(kExplicitLittle).item(0).element(0x0008, 0x0060, "CS", "CT");
    EXPECT_CONTAINS(stray.problem(), "an item or delimiter (fffe,e000) at byte 172 outside a sequence");
    DicomBytes open;
    open.preamble().fileMeta(kExplicitLittle).header(0x0040, 0x0275, "SQ", DicomBytes::kUndefined).item();
    open.element(0x0040, 0x0007, "LO", "AB");
    EXPECT_CONTAINS(open.problem(), "has no item delimiter");
    // An explicit VR big endian data set whose first element has no VR (GDCM then reads it as little endian and
    // allocates what the misread length says); little endian falls back to implicit VR, as GDCM does.
    DicomBytes noVr({false, true, false});
    noVr.preamble().fileMeta(kExplicitBig).element(0x0008, 0x0060, "", "CT");
    EXPECT_CONTAINS(noVr.problem(), "the first element of the explicit VR big endian data set, at byte 172, has no value");
    EXPECT_EQ(DicomBytes({false, false, false}).preamble().fileMeta(kExplicitLittle).element(0x0008, 0x0060, "", "CT")
                  .problem(), "");
    // An item delimiter with a length (a fuzzed copy of pydicom's nested_priv_SQ.dcm made GDCM assert).
    DicomBytes delimiter;
    delimiter.preamble().fileMeta(kExplicitLittle).header(0x0040, 0x0275, "SQ", DicomBytes::kUndefined).item();
    delimiter.element(0x0040, 0x0007, "LO", "AB").header(0xfffe, 0xe00d, "", 6912).sequenceEnd();
    EXPECT_CONTAINS(delimiter.problem(), "the delimiter (fffe,e00d) at byte");
    EXPECT_CONTAINS(delimiter.problem(), "has length 6912 instead of 0");
    DicomBytes notAnItem;
    notAnItem.preamble().fileMeta(kExplicitLittle).header(0x0040, 0x0275, "SQ", DicomBytes::kUndefined);
    notAnItem.element(0x0040, 0x0007, "LO", "AB").sequenceEnd();
    EXPECT_CONTAINS(notAnItem.problem(), "a sequence holds (0040,0007) at byte");
    DicomBytes fragment;
    fragment.preamble().fileMeta(kJpegBaseline).header(0x7fe0, 0x0010, "OB", DicomBytes::kUndefined).item(0);
    fragment.item(DicomBytes::kUndefined).sequenceEnd();
    EXPECT_CONTAINS(fragment.problem(), "encapsulated pixel data holds (fffe,e000)");
    // An invalid value representation, and a meta group with a sequence in it.
    DicomBytes badVr;
    badVr.preamble().fileMeta(kExplicitLittle).element(0x0008, 0x0060, "CS", "CT").element(0x0008, 0x0070, "zz", "ab");
    EXPECT_CONTAINS(badVr.problem(), "data element (0008,0070) at byte 182 has no valid value representation");
    DicomBytes metaSequence;
    metaSequence.preamble().fileMeta(kExplicitLittle).header(0x0002, 0x0100, "SQ", 0).element(0x0008, 0x0060, "CS", "CT");
    EXPECT_CONTAINS(metaSequence.problem(), "the file meta information holds (0002,0100) as a sequence");
    // Image Pixel attributes GDCM asserts on, in either byte order.
    for (const bool big : {false, true}) {
        const io::DicomEncoding e{true, big, false};
        const std::string uid = big ? kExplicitBig : kExplicitLittle;
        const std::string seventyOne = big ? std::string("\0G", 2) : std::string("G\0", 2);
        EXPECT_EQ(DicomBytes(e).preamble().fileMeta(uid).element(0x0028, 0x0002, "US", seventyOne).problem(),
                  "SamplesPerPixel (0028,0002) is 71, which no image can have");
        const std::string sixteen = big ? std::string("\0\x10", 2) : std::string("\x10\0", 2);
        const std::string twelve = big ? std::string("\0\x0c", 2) : std::string("\x0c\0", 2);
        EXPECT_EQ(DicomBytes(e).preamble().fileMeta(uid).element(0x0028, 0x0100, "US", twelve)
                      .element(0x0028, 0x0101, "US", sixteen).problem(),
                  "BitsStored (0028,0101) is 16 with BitsAllocated 12");
    }
    EXPECT_EQ(DicomBytes().preamble().fileMeta(kExplicitLittle).element(0x0028, 0x0103, "US", std::string("\x01\0\x01\0", 4)).problem(),
              "PixelRepresentation (0028,0103) is not one 16-bit value");
    // Nesting deeper than kDicomMaxSequenceDepth.
    DicomBytes deep;
    deep.preamble().fileMeta(kExplicitLittle);
    for (int level = 0; level <= io::kDicomMaxSequenceDepth; ++level)
        deep.header(0x0040, 0x0275, "SQ", DicomBytes::kUndefined).item();
    EXPECT_CONTAINS(deep.problem(), "sequences nested deeper than 64");
}

// No false refusals: every file of pydicom's test set that GDCM itself reads passes the walk, except the ones the
// walk exists to catch (a truncated pixel data element GDCM pads, a DICOMDIR whose item runs past its sequence,
// on which GDCM aborts).
TEST(PydicomFiles, EveryFileGdcmReadsPassesTheStructureWalk) {
    REQUIRE_PYDICOM_FILES();
    int walked = 0;
    for (const auto& entry : fs::recursive_directory_iterator(kPydicomFiles)) {
        const fs::path& path = entry.path();
        if (!entry.is_regular_file() || path.extension() == ".txt" || path.extension() == ".json" ||
            path.extension() == ".dump" || path.filename() == "DICOMDIR-nooffset")
            continue;
        std::ifstream in(path, std::ios::binary);
        const io::DicomStructure s = io::walkDicomStructure(in, fs::file_size(path));
        gdcm::Reader reader;
        reader.SetFileName(path.c_str());
        const bool gdcmReads = reader.Read();
        SCOPED_TRACE(path.string() + ": " + s.problem.value_or("sound"));
        if (path.filename() == "MR_truncated.dcm") {
            EXPECT_TRUE(gdcmReads);
            EXPECT_TRUE(s.problem);
        } else if (gdcmReads) {
            EXPECT_FALSE(s.problem);
            ++walked;
        }
    }
    EXPECT_GT(walked, 40);
    const fs::path nooffset = kPydicomFiles / "dicomdirtests" / "DICOMDIR-nooffset";
    if (fs::exists(nooffset)) {
        std::ifstream in(nooffset, std::ios::binary);
        EXPECT_CONTAINS(io::walkDicomStructure(in, fs::file_size(nooffset)).problem.value_or(""),
                        "declares 248 bytes, but its sequence has only 224 left");
    }
}


// Reading in a child process (io/child_process.h): what the child returns or throws arrives whole in the parent, a
// failed assertion in the child (as GDCM's are) is the file's damage, and a crash stays a bug.
TEST(ChildProcess, VolumesSeriesAndErrorsArriveWhole) {
    Volume v = makeMarschnerLobb(9);
    v.description = "Marschner-Lobb";
    v.modality = "MR";
    v.notes = {"first note", "second"};
    const Volume back = io::readInChildProcess("ml.dcm", "GDCM", std::function<Volume()>([&] { return v; }));
    EXPECT_EQ(back.dims(), v.dims());
    EXPECT_EQ(back.geometry().direction, v.geometry().direction);
    EXPECT_EQ(back.geometry().origin, v.geometry().origin);
    EXPECT_EQ(back.scalarType(), v.scalarType());
    EXPECT_TRUE(back.voxels() == v.voxels());
    EXPECT_EQ(back.description, v.description);
    EXPECT_EQ(back.modality, "MR");
    EXPECT_EQ(back.notes, v.notes);

    DicomSeriesInfo info{"1.2.3", "head", "CT", 108, 256, 256, {"a.dcm", "b.dcm"}};
    const auto series = io::readInChildProcess(
        "dir", "GDCM", std::function<std::vector<DicomSeriesInfo>()>([&] { return std::vector{info, info}; }));
    ASSERT_EQ(series.size(), 2u);
    EXPECT_EQ(series[1].uid, "1.2.3");
    EXPECT_EQ(series[1].sliceCount, 108);
    EXPECT_EQ(series[1].files, info.files);

    const std::string damaged = thrown<DamagedFile>([] {
        io::readInChildProcess("x.dcm", "GDCM", std::function<Volume()>([]() -> Volume {
            throw DamagedFile("x.dcm", "pixel data is truncated");
        }));
    });
    EXPECT_EQ(damaged, "x.dcm: pixel data is truncated");
    EXPECT_EQ(thrown<NotMyFormat>([] {
                  io::readInChildProcess("y", "GDCM", std::function<Volume()>([]() -> Volume {
                      throw NotMyFormat("y", "not a DICOM file");
                  }));
              }),
              "y: not a DICOM file");
}

}  // namespace
}  // namespace volscope

// What assert() calls when its check fails, as GDCM's do (glibc declares it only without NDEBUG).
extern "C" [[noreturn]] void __assert_fail(const char* assertion, const char* file, unsigned int line,
                                           const char* function) noexcept;

namespace volscope {
namespace {

TEST(ChildProcess, AFailedAssertionIsTheFilesDamageAndACrashIsABug) {
    const std::string asserted = thrown<DamagedFile>([] {
        io::readInChildProcess("z.dcm", "GDCM", std::function<Volume()>([]() -> Volume {
            __assert_fail("pi != PhotometricInterpretation::UNKNOW", "/build/gdcmPixmapReader.cxx", 633, "ReadImage");
        }));
    });
    EXPECT_EQ(asserted, "z.dcm: GDCM cannot read it: its check `pi != PhotometricInterpretation::UNKNOW` "
                        "(gdcmPixmapReader.cxx:633) failed, so the file is damaged or holds values GDCM does not take");
    try {
        io::readInChildProcess("w.dcm", "GDCM", std::function<Volume()>([]() -> Volume {
            ::signal(SIGSEGV, SIG_DFL);
            ::raise(SIGSEGV);
            _exit(0);
        }));
        ADD_FAILURE() << "a crashed child read as a volume";
    } catch (const FileError& e) {
        ADD_FAILURE() << "a crash taken for the file's fault: " << e.what();
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Internal);
        EXPECT_CONTAINS(e.what(), "w.dcm: GDCM's reader crashed (signal ");
    }
}

}  // namespace
}  // namespace volscope
