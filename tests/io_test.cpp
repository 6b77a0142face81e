// The volume readers and the NRRD writer. Every file is written by hand here (into a temp directory), byte by byte
// as the format's specification lays it out, so a reader that misreads a field fails against numbers chosen in
// the test rather than against its own writer.
#include <gtest/gtest.h>
#include <zlib.h>

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/nrrd_writer.h"
#include "io/progress_bar.h"
#include "io/volume_reader.h"
#include "test_support.h"

namespace volscope {
namespace {

using test::thrown;

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------------------------
// Helpers

class IoTest : public ::testing::Test {
protected:
    void SetUp() override {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        dir_ = fs::temp_directory_path() / ("volscope_io_test_" + std::to_string(::getpid()) + "_" + info->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }
    fs::path file(const std::string& name) const { return dir_ / name; }

    fs::path dir_;
};

void writeFile(const fs::path& path, std::string_view bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    ASSERT_TRUE(out.good()) << path;
}

template <class T>
std::string bytesOf(const std::vector<T>& values, bool bigEndian = false) {
    std::string out(values.size() * sizeof(T), '\0');
    std::memcpy(out.data(), values.data(), out.size());
    if (bigEndian != (std::endian::native == std::endian::big))
        for (std::size_t i = 0; i < values.size(); ++i)
            std::reverse(out.begin() + static_cast<std::ptrdiff_t>(i * sizeof(T)),
                         out.begin() + static_cast<std::ptrdiff_t>((i + 1) * sizeof(T)));
    return out;
}

// zlib (MetaImage's CompressedData) or gzip (NRRD, .nii.gz) compression.
std::string compress(std::string_view data, bool gzip) {
    z_stream z{};
    EXPECT_EQ(deflateInit2(&z, 6, Z_DEFLATED, gzip ? 15 + 16 : 15, 8, Z_DEFAULT_STRATEGY), Z_OK);
    std::string out(deflateBound(&z, static_cast<uLong>(data.size())) + 64, '\0');
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
    z.avail_in = static_cast<uInt>(data.size());
    z.next_out = reinterpret_cast<Bytef*>(out.data());
    z.avail_out = static_cast<uInt>(out.size());
    EXPECT_EQ(deflate(&z, Z_FINISH), Z_STREAM_END);
    out.resize(z.total_out);
    deflateEnd(&z);
    return out;
}

void expectNear(const glm::dvec3& a, const glm::dvec3& b, double tolerance) {
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], b[i], tolerance) << "component " << i;
}

void expectNear(const glm::dmat3& a, const glm::dmat3& b, double tolerance) {
    for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) EXPECT_NEAR(a[c][r], b[c][r], tolerance) << "column " << c << " row " << r;
}

// Values of a small test volume: distinct per voxel, negative ones included.
double pattern(int i, int j, int k) { return i + 10 * j + 100 * k - 50; }

template <class T>
std::vector<T> patternVoxels(glm::ivec3 n, double scale = 1.0, double shift = 0.0) {
    std::vector<T> v;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) v.push_back(static_cast<T>(pattern(i, j, k) * scale + shift));
    return v;
}

// Checks every voxel of `volume` against pattern() * scale + shift, in data units.
void expectPattern(const Volume& volume, double scale = 1.0, double shift = 0.0, double tolerance = 1e-6) {
    const glm::ivec3 n = volume.dims();
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i)
                ASSERT_NEAR(volume.value(i, j, k), pattern(i, j, k) * scale + shift, tolerance)
                    << "voxel " << i << "," << j << "," << k;
}

const glm::ivec3 kDims{4, 3, 2};

// Sets the readers' test hooks for one test and restores them after it.
struct MemoryLimit {
    explicit MemoryLimit(std::uint64_t bytes) { io::testing::setVolumeMemoryLimit(bytes); }
    ~MemoryLimit() { io::testing::setVolumeMemoryLimit(std::nullopt); }
};
struct ReadTaskBytes {
    explicit ReadTaskBytes(std::size_t bytes) { io::testing::setReadTaskBytes(bytes); }
    ~ReadTaskBytes() { io::testing::setReadTaskBytes(0); }
};

// ---------------------------------------------------------------------------------------------------------------
// NRRD writer round trips

VoxelStorage roundTripVoxels(ScalarType type, glm::ivec3 n) {
    switch (type) {
        case ScalarType::UInt8: return patternVoxels<std::uint8_t>(n, 1.0, 60.0);
        case ScalarType::Int16: return patternVoxels<std::int16_t>(n, 7.0);
        case ScalarType::UInt16: return patternVoxels<std::uint16_t>(n, 300.0, 20000.0);
        case ScalarType::Float32: return patternVoxels<float>(n, 0.37, 0.001);
    }
    return {};
}

TEST_F(IoTest, NrrdRoundTripKeepsVoxelsGeometryAndMapping) {
    VolumeGeometry g;
    g.dims = {5, 4, 3};
    g.spacing = {0.5, 0.75, 2.25};
    g.origin = {-120.125, 33.5, 7.0 / 3.0};
    // A rotation by 30 degrees about z followed by a flip of the k axis: orthonormal, left-handed.
    const double c = std::cos(std::numbers::pi / 6), s = std::sin(std::numbers::pi / 6);
    g.direction = glm::dmat3(glm::dvec3(c, s, 0), glm::dvec3(-s, c, 0), glm::dvec3(0, 0, -1));
    for (ScalarType type : {ScalarType::UInt8, ScalarType::Int16, ScalarType::UInt16, ScalarType::Float32})
        for (bool gzip : {false, true}) {
            SCOPED_TRACE(std::string(scalarTypeName(type)) + (gzip ? " gzip" : " raw"));
            const ValueMapping mapping = type == ScalarType::Int16    ? ValueMapping{1.0, -1024.0}
                                         : type == ScalarType::UInt16 ? ValueMapping{0.125, 3.5}
                                                                      : ValueMapping{};
            Volume written(g, roundTripVoxels(type, g.dims), mapping);
            written.description = "round trip\nof " + std::string(scalarTypeName(type));
            written.modality = "CT";
            const fs::path path = file(std::string("rt_") + std::string(scalarTypeName(type)) + ".nrrd");
            writeNrrd(written, path, gzip);
            EXPECT_FALSE(fs::exists(fs::path(path.string() + ".part")));

            const Volume read = readVolume(path);
            EXPECT_EQ(read.scalarType(), type);
            EXPECT_EQ(read.dims(), g.dims);
            EXPECT_TRUE(read.voxels() == written.voxels());
            expectNear(read.spacing(), g.spacing, 1e-9);
            expectNear(read.geometry().origin, g.origin, 1e-9);
            expectNear(read.geometry().direction, g.direction, 1e-9);
            EXPECT_EQ(read.valueMapping().slope, mapping.slope);
            EXPECT_EQ(read.valueMapping().intercept, mapping.intercept);
            EXPECT_EQ(read.description, "round trip of " + std::string(scalarTypeName(type)));
            EXPECT_EQ(read.modality, "CT");
        }
}

TEST_F(IoTest, NrrdWriterRefusesAnUnwritableDirectory) {
    const Volume volume(VolumeGeometry{}, std::vector<std::uint8_t>{1});
    const fs::path missing = file("no/such/dir/out.nrrd");
    EXPECT_CONTAINS(thrown<OutputError>([&] { writeNrrd(volume, missing); }), missing.string());
    EXPECT_FALSE(fs::exists(missing));

    // A directory without write permission (root ignores permissions, so only check when they apply).
    const fs::path locked = file("locked");
    fs::create_directories(locked);
    fs::permissions(locked, fs::perms::owner_read | fs::perms::owner_exec);
    if (::access(locked.c_str(), W_OK) != 0) {
        const fs::path target = locked / "out.nrrd";
        EXPECT_CONTAINS(thrown<OutputError>([&] { writeNrrd(volume, target); }), target.string());
        EXPECT_FALSE(fs::exists(target));
        EXPECT_FALSE(fs::exists(locked / "out.nrrd.part"));
    }
    fs::permissions(locked, fs::perms::owner_all);
}

// ---------------------------------------------------------------------------------------------------------------
// NRRD by hand

TEST_F(IoTest, NrrdAttachedRawBigEndianInRasSpace) {
    const fs::path path = file("ras.nrrd");
    writeFile(path,
              "NRRD0004\n# a comment\ntype: signed short\ndimension: 3\nspace: right-anterior-superior\n"
              "sizes: 4 3 2\nspace directions: (0,0.5,0) (-0.75,0,0) (0,0,2)\nendian: big\nencoding: raw\n"
              "space origin: (10,-20,30)\n\n" +
                  bytesOf(patternVoxels<std::int16_t>(kDims), true));
    const Volume v = readVolume(path);
    EXPECT_EQ(v.scalarType(), ScalarType::Int16);
    EXPECT_EQ(v.dims(), kDims);
    expectPattern(v);
    // RAS -> LPS negates x and y of every direction and of the origin.
    expectNear(v.spacing(), {0.5, 0.75, 2.0}, 1e-12);
    expectNear(v.geometry().direction, glm::dmat3(glm::dvec3(0, -1, 0), glm::dvec3(1, 0, 0), glm::dvec3(0, 0, 1)),
               1e-12);
    expectNear(v.geometry().origin, {-10, 20, 30}, 1e-12);
}

TEST_F(IoTest, NrrdAttachedGzipLittleEndianWithSpacings) {
    const fs::path path = file("gz.nrrd");
    writeFile(path,
              "NRRD0005\ntype: float\ndimension: 3\nsizes: 4 3 2\nspacings: 0.25 0.5 3\nendian: little\n"
              "encoding: gzip\n\n" +
                  compress(bytesOf(patternVoxels<float>(kDims, 0.5)), true));
    const Volume v = readVolume(path);
    EXPECT_EQ(v.scalarType(), ScalarType::Float32);
    expectPattern(v, 0.5);
    expectNear(v.spacing(), {0.25, 0.5, 3.0}, 1e-12);
    expectNear(v.geometry().direction, glm::dmat3(1.0), 0.0);
}

TEST_F(IoTest, NrrdDetachedRawAndGzipWithSkips) {
    const std::string data = bytesOf(patternVoxels<std::uint16_t>(kDims, 1.0, 1000.0), true);
    writeFile(file("raw.dat"), "two lines\nof preamble\nXYZ" + data);
    writeFile(file("raw.nhdr"),
              "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 4 3 2\nendian: big\nencoding: raw\n"
              "data file: raw.dat\nline skip: 2\nbyte skip: 3\n");
    expectPattern(readVolume(file("raw.nhdr")), 1.0, 1000.0);

    writeFile(file("gz.dat.gz"), compress("16 skipped bytes" + data, true));
    writeFile(file("gz.nhdr"),
              "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 4 3 2\nendian: big\n"
              "encoding: gz\ndatafile: gz.dat.gz\nbyte skip: 16\n");
    expectPattern(readVolume(file("gz.nhdr")), 1.0, 1000.0);

    // byte skip -1: the data is the end of the file.
    writeFile(file("tail.nhdr"),
              "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 4 3 2\nendian: big\n"
              "encoding: raw\ndata file: raw.dat\nbyte skip: -1\n");
    expectPattern(readVolume(file("tail.nhdr")), 1.0, 1000.0);
}

TEST_F(IoTest, NrrdTypeSpellingsAndConversions) {
    struct Case {
        const char* spelling;
        ScalarType expected;
        std::string data;
    };
    const std::vector<Case> cases = {
        {"uchar", ScalarType::UInt8, bytesOf(patternVoxels<std::uint8_t>(kDims, 1.0, 50.0))},
        {"unsigned char", ScalarType::UInt8, bytesOf(patternVoxels<std::uint8_t>(kDims, 1.0, 50.0))},
        {"short", ScalarType::Int16, bytesOf(patternVoxels<std::int16_t>(kDims, 1.0, 50.0))},
        {"int16_t", ScalarType::Int16, bytesOf(patternVoxels<std::int16_t>(kDims, 1.0, 50.0))},
        {"unsigned short int", ScalarType::UInt16, bytesOf(patternVoxels<std::uint16_t>(kDims, 1.0, 50.0))},
        {"float", ScalarType::Float32, bytesOf(patternVoxels<float>(kDims, 1.0, 50.0))},
        // Converted: int8 -> int16, int32/uint32 -> float32 when exact, double -> float32.
        {"signed char", ScalarType::Int16, bytesOf(patternVoxels<std::int8_t>(kDims, 0.5, 50.0))},
        {"int", ScalarType::Float32, bytesOf(patternVoxels<std::int32_t>(kDims, 1000.0, 50.0))},
        {"unsigned int", ScalarType::Float32, bytesOf(patternVoxels<std::uint32_t>(kDims, 1000.0, 60000.0))},
        {"double", ScalarType::Float32, bytesOf(patternVoxels<double>(kDims, 0.25, 50.0))},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.spelling);
        const fs::path path = file("t.nrrd");
        writeFile(path, std::string("NRRD0004\ntype: ") + c.spelling +
                            "\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n\n" + c.data);
        const Volume v = readVolume(path);
        EXPECT_EQ(v.scalarType(), c.expected);
        const std::string s = c.spelling;
        const double scale = s == "signed char"                  ? 0.5
                             : s == "int" || s == "unsigned int" ? 1000.0
                             : s == "double"                     ? 0.25
                                                                 : 1.0;
        const double shift = s == "unsigned int" ? 60000.0 : 50.0;
        // int8 truncates toward zero where pattern * 0.5 is not whole; compare with the same cast.
        if (s == "signed char") {
            const auto expected = patternVoxels<std::int8_t>(kDims, 0.5, 50.0);
            const auto& got = std::get<std::vector<std::int16_t>>(v.voxels());
            for (std::size_t i = 0; i < expected.size(); ++i) ASSERT_EQ(got[i], expected[i]);
        } else {
            expectPattern(v, scale, shift);
        }
    }

    // An int32 that float32 cannot hold exactly (2^24 + 1) is refused, not rounded.
    std::vector<std::int32_t> big(24, 7);
    big[5] = (1 << 24) + 1;
    writeFile(file("big.nrrd"),
              "NRRD0004\ntype: int32\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n\n" + bytesOf(big));
    const std::string m = thrown<DamagedFile>([&] { readVolume(file("big.nrrd")); });
    EXPECT_CONTAINS(m, "big.nrrd");
    EXPECT_CONTAINS(m, "16777217");
}

TEST_F(IoTest, NrrdTwoDimensionalIsOneSlice) {
    writeFile(file("2d.nrrd"),
              "NRRD0004\ntype: uint8\ndimension: 2\nsizes: 3 2\nspacings: 0.5 0.25\n"
              "encoding: raw\n\n" +
                  std::string("\1\2\3\4\5\6", 6));
    const Volume v = readVolume(file("2d.nrrd"));
    EXPECT_EQ(v.dims(), glm::ivec3(3, 2, 1));
    EXPECT_EQ(v.value(2, 1, 0), 6.0);
    expectNear(v.spacing(), {0.5, 0.25, 1.0}, 0.0);
}

TEST_F(IoTest, NrrdRefusesMultiComponentButAcceptsAUnitComponentAxis) {
    writeFile(file("rgb.nrrd"),
              "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 3 4 3 2\nspace: LPS\n"
              "space directions: none (1,0,0) (0,1,0) (0,0,1)\nencoding: raw\n\n" +
                  std::string(72, '\1'));
    const std::string m = thrown<DamagedFile>([&] { readVolume(file("rgb.nrrd")); });
    EXPECT_CONTAINS(m, "rgb.nrrd");
    EXPECT_CONTAINS(m, "multi-component");

    writeFile(file("one.nrrd"),
              "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 1 4 3 2\nspace: LPS\n"
              "space directions: none (2,0,0) (0,1,0) (0,0,1)\nencoding: raw\n\n" +
                  std::string(24, '\1'));
    const Volume v = readVolume(file("one.nrrd"));
    EXPECT_EQ(v.dims(), kDims);
    EXPECT_EQ(v.spacing().x, 2.0);
}

// ---------------------------------------------------------------------------------------------------------------
// MetaImage by hand

TEST_F(IoTest, MetaImageLocalCompressedMsbWithTransformMatrix) {
    const fs::path path = file("img.mha");
    const std::string data = compress(bytesOf(patternVoxels<std::int16_t>(kDims, 3.0), true), false);
    writeFile(path,
              "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = True\n"
              "CompressedData = True\nCompressedDataSize = " +
                  std::to_string(data.size()) +
                  "\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 1 2 3\nElementSpacing = 0.5 0.6 0.7\n"
                  "DimSize = 4 3 2\nModality = MET_MOD_CT\nElementType = MET_SHORT\nElementDataFile = LOCAL\n" +
                  data);
    const Volume v = readVolume(path);
    EXPECT_EQ(v.scalarType(), ScalarType::Int16);
    expectPattern(v, 3.0);
    EXPECT_EQ(v.modality, "CT");
    expectNear(v.spacing(), {0.5, 0.6, 0.7}, 1e-12);
    expectNear(v.geometry().origin, {1, 2, 3}, 1e-12);
    // Each group of three in TransformMatrix is one axis' direction (ITK's MetaImageIO), i.e. one column.
    expectNear(v.geometry().direction, glm::dmat3(glm::dvec3(0, 1, 0), glm::dvec3(-1, 0, 0), glm::dvec3(0, 0, 1)),
               1e-12);
}

TEST_F(IoTest, MetaImageDetachedWithHeaderSizeAndDouble) {
    writeFile(file("img.raw"), std::string(100, 'h') + bytesOf(patternVoxels<double>(kDims, 0.5)));
    writeFile(file("img.mhd"),
              "ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementSpacing = 1 1 1.5\n"
              "Position = -5 -6 -7\nElementByteOrderMSB = False\nHeaderSize = 100\n"
              "ElementType = MET_DOUBLE\nElementDataFile = img.raw\n");
    const Volume v = readVolume(file("img.mhd"));
    EXPECT_EQ(v.scalarType(), ScalarType::Float32);  // float64 is read as float32
    expectPattern(v, 0.5);
    expectNear(v.geometry().origin, {-5, -6, -7}, 0.0);

    // HeaderSize -1: the data is the end of the file.
    writeFile(file("tail.mhd"),
              "NDims = 3\nDimSize = 4 3 2\nElementType = MET_DOUBLE\nHeaderSize = -1\n"
              "ElementDataFile = img.raw\n");
    expectPattern(readVolume(file("tail.mhd")), 0.5);
}

// ---------------------------------------------------------------------------------------------------------------
// NIfTI-1 by hand

class NiftiHeader {
public:
    explicit NiftiHeader(bool bigEndian = false) : bytes_(352, '\0'), big_(bigEndian) {
        put<std::int32_t>(0, 348);
        put<float>(108, 352.0f);  // vox_offset: header plus the 4-byte extension flag
        std::memcpy(bytes_.data() + 344, "n+1", 4);
        dims(kDims, 4);
        put<float>(76, 1.0f);
        for (int a = 1; a <= 3; ++a) put<float>(76 + 4 * a, 1.0f);
        put<char>(123, 2);  // NIFTI_UNITS_MM
    }
    template <class T>
    NiftiHeader& put(std::size_t at, T value) {
        std::string b = bytesOf(std::vector<T>{value}, big_);
        std::memcpy(bytes_.data() + at, b.data(), sizeof(T));
        return *this;
    }
    NiftiHeader& dims(glm::ivec3 n, std::int16_t datatype) {
        put<std::int16_t>(40, 3);
        for (int a = 0; a < 3; ++a) put<std::int16_t>(42 + 2 * a, static_cast<std::int16_t>(n[a]));
        for (int a = 4; a <= 7; ++a) put<std::int16_t>(40 + 2 * a, 1);
        put<std::int16_t>(70, datatype);
        return *this;
    }
    NiftiHeader& pixdim(float qfac, glm::vec3 d) {
        put<float>(76, qfac);
        for (int a = 0; a < 3; ++a) put<float>(80 + 4 * a, d[a]);
        return *this;
    }
    NiftiHeader& sform(const float (&rows)[3][4]) {
        put<std::int16_t>(254, 2);  // NIFTI_XFORM_ALIGNED_ANAT
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) put<float>(280 + 16 * r + 4 * c, rows[r][c]);
        return *this;
    }
    const std::string& bytes() const { return bytes_; }

private:
    std::string bytes_;
    bool big_;
};

TEST_F(IoTest, NiftiSformWithScaling) {
    NiftiHeader h;
    const float rows[3][4] = {{0.5f, 0, 0, 10}, {0, 0, 2.0f, -20}, {0, -0.75f, 0, 30}};
    h.sform(rows).put<float>(112, 2.0f).put<float>(116, -100.0f);
    std::memcpy(const_cast<char*>(h.bytes().data()) + 148, "test description", 16);
    writeFile(file("s.nii"), h.bytes() + bytesOf(patternVoxels<std::int16_t>(kDims)));
    const Volume v = readVolume(file("s.nii"));
    EXPECT_EQ(v.scalarType(), ScalarType::Int16);
    EXPECT_EQ(v.valueMapping().slope, 2.0);
    EXPECT_EQ(v.valueMapping().intercept, -100.0);
    expectPattern(v, 2.0, -100.0);  // value() applies scl_slope/scl_inter
    EXPECT_EQ(v.description, "test description");
    // RAS columns (0.5,0,0), (0,0,-0.75), (0,2,0) and origin (10,-20,30), with x and y negated for LPS.
    expectNear(v.spacing(), {0.5, 0.75, 2.0}, 1e-6);
    expectNear(v.geometry().direction, glm::dmat3(glm::dvec3(-1, 0, 0), glm::dvec3(0, 0, -1), glm::dvec3(0, -1, 0)),
               1e-6);
    expectNear(v.geometry().origin, {-10, 20, 30}, 1e-6);
}

TEST_F(IoTest, NiftiGzipQformWithQfacAndMicrometres) {
    NiftiHeader h;
    // 90 degrees about z: b = c = 0, d = sin(45 deg); qfac -1 flips k. Spacing in micrometres.
    h.put<std::int16_t>(252, 1).put<float>(264, static_cast<float>(std::sqrt(0.5)));
    h.pixdim(-1.0f, {500.0f, 600.0f, 700.0f}).put<char>(123, 3);
    h.put<float>(268, 1000.0f).put<float>(272, 2000.0f).put<float>(276, 3000.0f);
    h.dims(kDims, 16);  // float32
    writeFile(file("q.nii.gz"), compress(h.bytes() + bytesOf(patternVoxels<float>(kDims, 0.25)), true));
    const Volume v = readVolume(file("q.nii.gz"));
    EXPECT_EQ(v.scalarType(), ScalarType::Float32);
    expectPattern(v, 0.25);
    // RAS axes: (0,0.5,0), (-0.6,0,0), (0,0,-0.7) mm; origin (1,2,3) mm. LPS negates x and y.
    expectNear(v.spacing(), {0.5, 0.6, 0.7}, 1e-6);
    expectNear(v.geometry().direction, glm::dmat3(glm::dvec3(0, -1, 0), glm::dvec3(1, 0, 0), glm::dvec3(0, 0, -1)),
               1e-6);
    expectNear(v.geometry().origin, {-1, -2, 3}, 1e-6);
}

TEST_F(IoTest, NiftiBigEndianPixdimOnlyAndUInt16) {
    NiftiHeader h(true);
    h.dims(kDims, 512).pixdim(0.0f, {1.5f, 2.5f, 3.5f});
    writeFile(file("be.nii"), h.bytes() + bytesOf(patternVoxels<std::uint16_t>(kDims, 1.0, 100.0), true));
    const Volume v = readVolume(file("be.nii"));
    EXPECT_EQ(v.scalarType(), ScalarType::UInt16);
    expectPattern(v, 1.0, 100.0);
    EXPECT_EQ(v.valueMapping().slope, 1.0);  // scl_slope 0: no scaling
    expectNear(v.spacing(), {1.5, 2.5, 3.5}, 1e-6);
    expectNear(v.geometry().direction, glm::dmat3(glm::dvec3(-1, 0, 0), glm::dvec3(0, -1, 0), glm::dvec3(0, 0, 1)),
               0.0);
}

TEST_F(IoTest, NiftiRefusesAShearedSformAnd4D) {
    NiftiHeader h;
    const float rows[3][4] = {{1, 0.5f, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
    h.sform(rows);
    writeFile(file("shear.nii"), h.bytes() + bytesOf(patternVoxels<std::int16_t>(kDims)));
    const std::string m = thrown<DamagedFile>([&] { readVolume(file("shear.nii")); });
    EXPECT_CONTAINS(m, "shear.nii");
    EXPECT_CONTAINS(m, "sheared");

    NiftiHeader t;
    t.put<std::int16_t>(40, 4).put<std::int16_t>(48, 2);
    writeFile(file("4d.nii"),
              t.bytes() + bytesOf(patternVoxels<std::int16_t>(kDims)) + bytesOf(patternVoxels<std::int16_t>(kDims)));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("4d.nii")); }), "4D");
}

// ---------------------------------------------------------------------------------------------------------------
// Headerless raw

TEST_F(IoTest, RawWithLayout) {
    writeFile(file("v.bin"), "HDR!" + bytesOf(patternVoxels<std::int16_t>(kDims), true));
    RawLayout layout{kDims, ScalarType::Int16, {0.5, 0.5, 2.0}, Endian::Big, 4};
    const Volume v = readVolume(file("v.bin"), {.raw = layout});
    expectPattern(v);
    expectNear(v.spacing(), {0.5, 0.5, 2.0}, 0.0);

    layout.headerOffset = 0;  // the size now disagrees by 4 bytes
    const std::string m = thrown<DamagedFile>([&] { readVolume(file("v.bin"), {.raw = layout}); });
    EXPECT_CONTAINS(m, "v.bin");
    EXPECT_CONTAINS(m, "52 bytes");
    EXPECT_CONTAINS(m, "48");
}

// ---------------------------------------------------------------------------------------------------------------
// The real InVesalius project

TEST_F(IoTest, InVesaliusCranium) {
    fs::path path = "/usr/share/doc/invesalius-examples/examples/Cranium.inv3";
    if (!fs::exists(path)) path = fs::path(VOLSCOPE_SOURCE_DIR) / "data/Cranium.inv3";
    if (!fs::exists(path))
        GTEST_SKIP() << "Cranium.inv3 not found (install invesalius-examples or run scripts/fetch-data.sh)";
    const Volume v = readVolume(path);
    EXPECT_EQ(v.dims(), glm::ivec3(256, 256, 108));
    EXPECT_EQ(v.scalarType(), ScalarType::Int16);
    expectNear(v.spacing(), {0.9570312, 0.9570312, 1.5}, 1e-6);
    EXPECT_EQ(v.modality, "CT");
    EXPECT_EQ(v.description, "ProMED CT 0051");
    // What the voxels hold (the plist's scalar_range says 3033, which is not what the data has).
    EXPECT_EQ(v.range().min, -1024.0);
    EXPECT_EQ(v.range().max, 2986.0);
    expectNear(v.geometry().direction, glm::dmat3(glm::dvec3(1, 0, 0), glm::dvec3(0, -1, 0), glm::dvec3(0, 0, 1)), 0.0);
}

// ---------------------------------------------------------------------------------------------------------------
// Bad input

std::string nrrdHeader(const std::string& fields) { return "NRRD0004\n" + fields + "\n"; }

TEST_F(IoTest, TruncatedData) {
    writeFile(file("short.nrrd"), nrrdHeader("type: short\ndimension: 3\nsizes: 4 3 2\nendian: little\n"
                                             "encoding: raw\n") +
                                      std::string(10, '\0'));
    const std::string m = thrown<DamagedFile>([&] { readVolume(file("short.nrrd")); });
    EXPECT_CONTAINS(m, "short.nrrd: data is truncated: expected 48 bytes, found 10");

    const std::string packed = compress(bytesOf(patternVoxels<std::int16_t>(kDims)), true);
    writeFile(file("short_gz.nrrd"), nrrdHeader("type: short\ndimension: 3\nsizes: 4 3 2\nendian: little\n"
                                                "encoding: gzip\n") +
                                         packed.substr(0, packed.size() / 2));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("short_gz.nrrd")); }),
                    "short_gz.nrrd: data is truncated");

    writeFile(file("short.nii"), NiftiHeader().bytes() + std::string(20, '\0'));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("short.nii")); }),
                    "short.nii: data is truncated: expected 48 bytes, found 20");

    writeFile(file("hdr.nii"), NiftiHeader().bytes().substr(0, 200));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("hdr.nii")); }), "hdr.nii: NIfTI header is truncated");
}

TEST_F(IoTest, HeaderSizeDisagreeingWithTheFile) {
    // HeaderSize says 10 bytes precede the data, but the file has 48 bytes of data and no header.
    writeFile(file("d.raw"), bytesOf(patternVoxels<std::int16_t>(kDims)));
    writeFile(file("d.mhd"),
              "NDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\nHeaderSize = 10\n"
              "ElementDataFile = d.raw\n");
    const std::string m = thrown<DamagedFile>([&] { readVolume(file("d.mhd")); });
    EXPECT_CONTAINS(m, "d.mhd: data file d.raw: data is truncated: expected 48 bytes, found 38");
    // A detached header whose data file is missing is damaged.
    writeFile(file("lost.nhdr"),
              "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: raw\n"
              "data file: lost.raw\n");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("lost.nhdr")); }),
                    "lost.nhdr: data file lost.raw: no such file");

    // More data than the sizes describe means the header is wrong, not that the file has a bonus.
    writeFile(file("long.nrrd"), nrrdHeader("type: short\ndimension: 3\nsizes: 4 3 1\nendian: little\n"
                                            "encoding: raw\n") +
                                     bytesOf(patternVoxels<std::int16_t>(kDims)));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("long.nrrd")); }), "long.nrrd: data is 48 bytes");
}

TEST_F(IoTest, AbsurdDimensionsAreRefusedBeforeAllocating) {
    // 100000^3 int16 would be 2 PB: the reader must refuse from the header alone (the data is 4 bytes).
    writeFile(file("huge.nrrd"), nrrdHeader("type: short\ndimension: 3\nsizes: 100000 100000 100000\n"
                                            "endian: little\nencoding: raw\n") +
                                     "abcd");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("huge.nrrd")); }), "huge.nrrd: dimension 0 is 100000");
    // Within the per-axis limit but beyond the voxel count limit (NIfTI-1 dims are int16).
    NiftiHeader h;
    h.dims({30000, 30000, 30000}, 4);
    writeFile(file("huge.nii"), h.bytes() + "abcd");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("huge.nii")); }),
                    "huge.nii: volume of 30000x30000x30000");
    writeFile(file("huge.mha"),
              "NDims = 3\nDimSize = 2000 2000 100000\nElementType = MET_UCHAR\n"
              "ElementDataFile = LOCAL\nabcd");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("huge.mha")); }), "huge.mha: dimension 2 is 100000");
}

// A compressed stream cannot be checked against the header before it is inflated: the reader must grow its voxels
// with the data, not allocate what the header claims. Regression: 1024^3 float voxels claimed by a few bytes of gzip
// were allocated (4 GiB) before the first read, which the fuzz targets' -malloc_limit_mb=512 forbids (the inputs
// are tests/fuzz/corpus/{nrrd,metaimage}/regression-*). The truncation is reported with the header's total, across
// the reader's 16 MiB chunks.
TEST_F(IoTest, CompressedDataClaimingGigabytesFailsAtItsEnd) {
    // The claim is 4 GiB: within the memory limit of the machine is not what this test is about.
    MemoryLimit limit(std::uint64_t{64} << 30);
    const std::string packed = compress(std::string(20u << 20, '\x07'), true);  // 20 MiB of data: two chunks
    writeFile(file("claims.nrrd"), nrrdHeader("type: float\ndimension: 3\nsizes: 1024 1024 1024\nendian: little\n"
                                              "encoding: gzip\n") +
                                       packed);
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("claims.nrrd")); }),
                    "claims.nrrd: data is truncated: expected 4294967296 bytes, found 20971520");
    writeFile(file("claims64.nrrd"), nrrdHeader("type: double\ndimension: 3\nsizes: 1024 1024 1024\n"
                                                "endian: little\nencoding: gzip\n") +
                                         packed);
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("claims64.nrrd")); }),
                    "claims64.nrrd: data is truncated: expected 8589934592 bytes, found 20971520");
}

TEST_F(IoTest, UnknownTypeAndEncoding) {
    writeFile(file("type.nrrd"), nrrdHeader("type: quaternion\ndimension: 3\nsizes: 4 3 2\nencoding: raw\n"));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("type.nrrd")); }), "type.nrrd: type 'quaternion'");
    writeFile(file("enc.nrrd"), nrrdHeader("type: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: zip\n"));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("enc.nrrd")); }), "enc.nrrd: unknown encoding 'zip'");
    writeFile(file("bz.nrrd"), nrrdHeader("type: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: bzip2\n"));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("bz.nrrd")); }), "encoding 'bzip2' is not supported");
    writeFile(file("t.mha"), "NDims = 3\nDimSize = 4 3 2\nElementType = MET_FLOAT_MATRIX\nElementDataFile = LOCAL\n");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("t.mha")); }),
                    "t.mha: unknown ElementType 'MET_FLOAT_MATRIX'");
    NiftiHeader h;
    h.dims(kDims, 128);
    writeFile(file("rgb.nii"), h.bytes() + std::string(72, '\0'));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("rgb.nii")); }), "rgb.nii: datatype 128 (RGB24)");
}

TEST_F(IoTest, NonFiniteVoxelsRefusedOrReplaced) {
    std::vector<float> values = patternVoxels<float>(kDims);
    values[1] = std::numeric_limits<float>::quiet_NaN();
    values[7] = std::numeric_limits<float>::infinity();
    values[20] = -std::numeric_limits<float>::infinity();
    writeFile(file("nan.nrrd"), nrrdHeader("type: float\ndimension: 3\nsizes: 4 3 2\nendian: little\n"
                                           "encoding: raw\n") +
                                    bytesOf(values));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("nan.nrrd")); }),
                    "nan.nrrd: 3 voxels are NaN or infinite; use --replace-nonfinite VALUE");
    const Volume v = readVolume(file("nan.nrrd"), {.replaceNonFinite = -7.0f});
    const auto& got = std::get<std::vector<float>>(v.voxels());
    EXPECT_EQ(got[1], -7.0f);
    EXPECT_EQ(got[7], -7.0f);
    EXPECT_EQ(got[20], -7.0f);
    EXPECT_EQ(got[2], values[2]);
}

TEST_F(IoTest, ZeroAndNegativeSpacing) {
    writeFile(file("zero.nrrd"), nrrdHeader("type: uchar\ndimension: 3\nsizes: 4 3 2\nspacings: 1 0 1\n"
                                            "encoding: raw\n") +
                                     std::string(24, '\0'));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("zero.nrrd")); }), "zero.nrrd: spacing of axis 1 is 0");
    writeFile(file("nan.nrrd"), nrrdHeader("type: uchar\ndimension: 3\nsizes: 4 3 2\nspacings: 1 1 nan\n"
                                           "encoding: raw\n") +
                                    std::string(24, '\0'));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("nan.nrrd")); }), "nan.nrrd: spacing of axis 2 is nan");
    writeFile(file("dir.nrrd"), nrrdHeader("type: uchar\ndimension: 3\nsizes: 4 3 2\nspace: LPS\n"
                                           "space directions: (1,0,0) (0,0,0) (0,0,1)\nencoding: raw\n") +
                                    std::string(24, '\0'));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("dir.nrrd")); }), "dir.nrrd: space directions: axis 1");
    writeFile(file("neg.mha"),
              "NDims = 3\nDimSize = 4 3 2\nElementSpacing = 1 -1 1\nElementType = MET_UCHAR\n"
              "ElementDataFile = LOCAL\n" +
                  std::string(24, '\0'));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("neg.mha")); }), "neg.mha: ElementSpacing 1 is -1");
    NiftiHeader h;
    h.pixdim(1.0f, {1.0f, 1.0f, 0.0f});
    writeFile(file("zero.nii"), h.bytes() + bytesOf(patternVoxels<std::int16_t>(kDims)));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("zero.nii")); }), "zero.nii: pixdim[3] is 0");
    RawLayout layout{kDims, ScalarType::UInt8, {1.0, -2.0, 1.0}};
    writeFile(file("neg.raw"), std::string(24, '\0'));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("neg.raw"), {.raw = layout}); }),
                    "neg.raw: spacing 1 is -2");
}

TEST_F(IoTest, EmptyAndMissingFiles) {
    writeFile(file("empty.nrrd"), "");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("empty.nrrd")); }), "empty.nrrd: file is empty");
    const std::string m = thrown<FileError>([&] { readVolume(file("missing.nrrd")); });
    EXPECT_CONTAINS(m, "missing.nrrd: no such file");
    try {
        readVolume(file("missing.nrrd"));
    } catch (const DamagedFile&) {
        ADD_FAILURE() << "a missing file is not a damaged one";
    } catch (const NotMyFormat&) {
        ADD_FAILURE() << "a missing file is not an unknown format";
    } catch (const FileError&) {
    }
    // A folder is read as a DICOM series (dicom_test covers those); an empty one has none.
    EXPECT_CONTAINS(thrown<FileError>([&] { readVolume(dir_); }), "no DICOM image files");
}

TEST_F(IoTest, NotMyFormatVersusDamaged) {
    // A NRRD magic with a version that does not exist: the NRRD reader owns it and says it is damaged.
    writeFile(file("bad.nrrd"), "NRRD0009\ntype: uchar\n\n");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("bad.nrrd")); }), "bad.nrrd: bad magic 'NRRD0009'");
    // The same content under another name is still recognised by its magic.
    writeFile(file("bad.dat"), "NRRDXYZ\n\n");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("bad.dat")); }), "bad.dat: bad magic");

    // A PNG renamed .xyz: nobody claims it.
    const std::string png = std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16) + std::string(40, '\0');
    writeFile(file("f.xyz"), png);
    EXPECT_CONTAINS(thrown<NotMyFormat>([&] { readVolume(file("f.xyz")); }),
                    "f.xyz: not a volume volscope can read (tried NRRD, MetaImage, NIfTI-1, InVesalius, DICOM)");
    // A PNG renamed .nii is claimed by its name and found damaged.
    writeFile(file("png.nii"), png + std::string(400, '\0'));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("png.nii")); }), "png.nii: sizeof_hdr");
    // A .inv3 that is not a gzipped tar.
    writeFile(file("x.inv3"), png);
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("x.inv3")); }), "x.inv3:");
}

// ---------------------------------------------------------------------------------------------------------------
// Fast loading: parallel reads in tasks, byte swapping in place, progress, the memory limit

// Every kept type in both byte orders, through raw NRRD and headerless raw, with read tasks lowered to 100 bytes so
// that a 37x23x11 volume is read in many tasks and several progress batches, whose edges fall mid-row: every voxel
// must land where it belongs.
TEST_F(IoTest, ParallelRawReadsKeepEveryVoxelInBothByteOrders) {
    const ReadTaskBytes tasks(100);
    const glm::ivec3 n{37, 23, 11};
    struct Case {
        ScalarType type;
        const char* nrrdType;
        std::function<std::string(bool)> data;
        double scale, shift;
    };
    const std::vector<Case> cases = {
        {ScalarType::UInt8, "uchar", [&](bool) { return bytesOf(patternVoxels<std::uint8_t>(n, 0.1, 100)); }, 0.1,
         100},
        {ScalarType::Int16, "short", [&](bool big) { return bytesOf(patternVoxels<std::int16_t>(n, 3.0), big); }, 3.0,
         0},
        {ScalarType::UInt16, "ushort",
         [&](bool big) { return bytesOf(patternVoxels<std::uint16_t>(n, 20.0, 30000), big); }, 20.0, 30000},
        {ScalarType::Float32, "float", [&](bool big) { return bytesOf(patternVoxels<float>(n, 0.25, 0.5), big); },
         0.25, 0.5},
    };
    for (const Case& c : cases)
        for (bool big : {false, true}) {
            SCOPED_TRACE(std::string(c.nrrdType) + (big ? " big" : " little"));
            const std::string data = c.data(big);
            writeFile(file("v.nrrd"), nrrdHeader(std::string("type: ") + c.nrrdType +
                                                 "\ndimension: 3\nsizes: 37 23 11\nendian: " +
                                                 (big ? "big" : "little") + "\nencoding: raw\n") +
                                          data);
            std::vector<double> reported;
            const Volume v = readVolume(file("v.nrrd"), {.progress = [&](double f) { reported.push_back(f); }});
            EXPECT_EQ(v.scalarType(), c.type);
            // uint8 voxels are rounded by the cast in patternVoxels: compare with what was written.
            if (c.type == ScalarType::UInt8)
                EXPECT_TRUE(std::get<std::vector<std::uint8_t>>(v.voxels()) == patternVoxels<std::uint8_t>(n, 0.1, 100));
            else
                expectPattern(v, c.scale, c.shift);
            // Progress: more than one batch, never decreasing, ending at exactly 1.
            ASSERT_GE(reported.size(), 3u);
            EXPECT_TRUE(std::is_sorted(reported.begin(), reported.end()));
            EXPECT_GT(reported.front(), 0.0);
            EXPECT_EQ(reported.back(), 1.0);

            writeFile(file("v.raw"), "HEAD" + data);
            const RawLayout layout{n, c.type, {1, 1, 1}, big ? Endian::Big : Endian::Little, 4};
            const Volume raw = readVolume(file("v.raw"), {.raw = layout});
            EXPECT_TRUE(raw.voxels() == v.voxels());
        }
}

TEST_F(IoTest, ProgressIsReportedForCompressedAndConvertedData) {
    const ReadTaskBytes tasks(64);
    for (bool gzip : {false, true}) {
        SCOPED_TRACE(gzip ? "gzip float64" : "raw float64");
        const std::string data = bytesOf(patternVoxels<double>(kDims, 0.5));
        writeFile(file("d.nrrd"), nrrdHeader(std::string("type: double\ndimension: 3\nsizes: 4 3 2\nendian: little\n"
                                                         "encoding: ") +
                                             (gzip ? "gzip" : "raw") + "\n") +
                                      (gzip ? compress(data, true) : data));
        std::vector<double> reported;
        const Volume v = readVolume(file("d.nrrd"), {.progress = [&](double f) { reported.push_back(f); }});
        expectPattern(v, 0.5);
        ASSERT_FALSE(reported.empty());
        EXPECT_TRUE(std::is_sorted(reported.begin(), reported.end()));
        EXPECT_EQ(reported.back(), 1.0);
    }
}

// gzip data is inflated by libdeflate when it holds exactly the voxels, and read again by zlib, whose messages name the
// problem, when it does not: both must agree on what a file holds.
TEST_F(IoTest, GzipMembersAndExtraDataReadTheSameThroughBothInflaters) {
    const std::string data = bytesOf(patternVoxels<std::int16_t>(kDims, 5.0), true);
    const std::string header = nrrdHeader("type: short\ndimension: 3\nsizes: 4 3 2\nendian: big\nencoding: gzip\n");
    // Two gzip members (what `cat a.gz b.gz` makes), split mid-voxel.
    writeFile(file("two.nrrd"), header + compress(data.substr(0, 17), true) + compress(data.substr(17), true));
    expectPattern(readVolume(file("two.nrrd")), 5.0);
    // A third member after the voxels is data the header does not describe.
    writeFile(file("three.nrrd"), header + compress(data, true) + compress("extra", true));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("three.nrrd")); }),
                    "three.nrrd: data is longer than the 48 bytes the header describes");
    // One stream holding more than the voxels.
    writeFile(file("long.nrrd"), header + compress(data + "xy", true));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("long.nrrd")); }), "long.nrrd: data is longer than");
    // A flipped byte in the middle of the stream.
    std::string packed = compress(data, true);
    packed[packed.size() / 2] = static_cast<char>(packed[packed.size() / 2] ^ 0x55);
    writeFile(file("bad.nrrd"), header + packed);
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("bad.nrrd")); }), "bad.nrrd: ");
    // Junk that is not a gzip member after the stream is ignored, as zlib's reader always did.
    writeFile(file("junk.nrrd"), header + compress(data, true) + "\n\n");
    expectPattern(readVolume(file("junk.nrrd")), 5.0);
}

// A callback that throws cancels the load: the exception comes out of readVolume() as it was thrown.
TEST_F(IoTest, ProgressCallbackThatThrowsCancelsTheLoad) {
    const ReadTaskBytes tasks(16);
    writeFile(file("c.nrrd"), nrrdHeader("type: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n") +
                                  bytesOf(patternVoxels<std::int16_t>(kDims)));
    struct Cancelled {};
    int calls = 0;
    EXPECT_THROW(readVolume(file("c.nrrd"), {.progress = [&](double) {
                                                 ++calls;
                                                 throw Cancelled{};
                                             }}),
                 Cancelled);
    EXPECT_EQ(calls, 1);
}

// The memory limit, lowered to 1000 bytes: a volume whose kept voxels need more is refused by every reader from its
// header, before its data is read (the data here is missing or short: a reader that allocated and read first would
// report a truncation instead).
TEST_F(IoTest, VolumeLargerThanTheMemoryLimitIsRefusedBeforeReading) {
    const MemoryLimit limit(1000);
    // 480 int16 voxels (960 bytes) fit.
    writeFile(file("fits.nrrd"), nrrdHeader("type: short\ndimension: 3\nsizes: 20 12 2\nendian: little\n"
                                            "encoding: raw\n") +
                                     std::string(960, '\0'));
    EXPECT_EQ(readVolume(file("fits.nrrd")).voxelCount(), 480);

    writeFile(file("big.nrrd"), nrrdHeader("type: short\ndimension: 3\nsizes: 40 30 2\nendian: little\n"
                                           "encoding: raw\n") +
                                    "ab");
    const std::string m = thrown<DamagedFile>([&] { readVolume(file("big.nrrd")); });
    EXPECT_CONTAINS(m, "big.nrrd: volume of 40x30x2 int16 voxels needs 4.7 KiB, more than volscope's limit of 1000 "
                       "bytes (set for testing)");
    try {
        readVolume(file("big.nrrd"));
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::BadInput);
    }
    // The kept type counts: 600 int8 voxels are 600 bytes in the file but 1200 as the int16 volscope keeps.
    writeFile(file("int8.nrrd"), nrrdHeader("type: signed char\ndimension: 3\nsizes: 30 20 1\nencoding: raw\n") +
                                     std::string(600, '\0'));
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("int8.nrrd")); }),
                    "int8.nrrd: volume of 30x20x1 int16 voxels needs 1.2 KiB");
    // The other readers.
    writeFile(file("big.mha"), "NDims = 3\nDimSize = 40 30 2\nElementType = MET_FLOAT\nElementDataFile = LOCAL\nab");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("big.mha")); }),
                    "big.mha: volume of 40x30x2 float32 voxels needs 9.4 KiB");
    NiftiHeader h;
    h.dims({40, 30, 2}, 512);
    writeFile(file("big.nii"), h.bytes() + "ab");
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("big.nii")); }),
                    "big.nii: volume of 40x30x2 uint16 voxels needs 4.7 KiB");
    writeFile(file("big.raw"), std::string(4800, '\0'));
    const RawLayout layout{{40, 30, 2}, ScalarType::Int16, {1, 1, 1}, Endian::Little, 0};
    EXPECT_CONTAINS(thrown<DamagedFile>([&] { readVolume(file("big.raw"), {.raw = layout}); }),
                    "big.raw: volume of 40x30x2 int16 voxels needs 4.7 KiB");
}

TEST(VolumeMemoryLimit, IsAFractionOfThisMachinesMemory) {
    const std::uint64_t limit = volumeMemoryLimit();
    const std::uint64_t physical = std::uint64_t(sysconf(_SC_PHYS_PAGES)) * std::uint64_t(sysconf(_SC_PAGE_SIZE));
    EXPECT_LE(limit, physical / 4 * 3);
    EXPECT_GT(limit, std::uint64_t{64} << 20);  // any machine that runs the tests has more than 86 MiB
    // The message of an absurd (but not beyond 2^40 voxels) size names the machine's memory.
    VolumeGeometry g;
    g.dims = {10000, 10000, 10000};
    EXPECT_CONTAINS(validateMemory(g, ScalarType::Float32),
                    "volume of 10000x10000x10000 float32 voxels needs 3.6 TiB, more than volscope's limit of ");
    EXPECT_CONTAINS(validateMemory(g, ScalarType::Float32), "(3/4 of this machine's ");
    g.dims = {512, 512, 100};
    EXPECT_EQ(validateMemory(g, ScalarType::Int16), "");
}

// The terminal bar, written to a file that the test says is a terminal.
std::string barOutput(const std::function<void(ProgressBar&)>& use, ProgressBar::Style style, int steps = 0) {
    std::FILE* out = std::tmpfile();
    style.out = out;
    {
        ProgressBar bar("reading x.nrrd", steps, style);
        use(bar);
    }
    std::fflush(out);
    std::rewind(out);
    std::string text;
    for (int c; (c = std::fgetc(out)) != EOF;) text.push_back(static_cast<char>(c));
    std::fclose(out);
    return text;
}

TEST(ProgressBar, DrawsOneLineOnATerminalAndErasesIt) {
    const std::string erase = "\r\033[K";
    const std::string drawn = barOutput([](ProgressBar& bar) { bar.set(0.5); }, {.delaySeconds = 0, .terminal = true});
    EXPECT_EQ(drawn, erase + "reading x.nrrd [" + std::string(15, '#') + std::string(15, '.') + "]  50% " + erase);
    // Redraws within 100 ms are skipped (the first is drawn, the second is not), and nothing ends a line.
    const std::string twice = barOutput(
        [](ProgressBar& bar) {
            bar.set(0.1);
            bar.set(0.2);
        },
        {.delaySeconds = 0, .terminal = true});
    EXPECT_CONTAINS(twice, " 10% ");
    EXPECT_EQ(twice.find(" 20% "), std::string::npos);
    EXPECT_EQ(twice.find('\n'), std::string::npos);
    // Not a terminal, or quicker than the delay: nothing at all.
    EXPECT_EQ(barOutput([](ProgressBar& bar) { bar.set(0.5); }, {.delaySeconds = 0, .terminal = false}), "");
    EXPECT_EQ(barOutput([](ProgressBar& bar) { bar.set(0.5); }, {.delaySeconds = 60, .terminal = true}), "");
    // Steps counted on a terminal; a message goes on its own line above the bar.
    const std::string steps = barOutput(
        [](ProgressBar& bar) {
            bar.step("one");
            bar.message("hello");
            bar.step("two");
        },
        {.delaySeconds = 0, .terminal = true}, 4);
    EXPECT_CONTAINS(steps, "] 1/4 one" + erase + "reading x.nrrd: hello\n" + erase + "reading x.nrrd [");
    EXPECT_CONTAINS(steps, "] 2/4 two" + erase);
}

TEST(ProgressBar, LogsTenthsWhereThereIsNoTerminal) {
    const std::string log = barOutput(
        [](ProgressBar& bar) {
            for (int i = 1; i <= 20; ++i) bar.step("run " + std::to_string(i));
        },
        {.delaySeconds = 0, .logTenths = true, .terminal = false}, 20);
    EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 10);
    EXPECT_CONTAINS(log, "reading x.nrrd: 2/20 run 2\n");
    EXPECT_CONTAINS(log, "reading x.nrrd: 20/20 run 20\n");
    EXPECT_EQ(log.find('\r'), std::string::npos);
}

TEST_F(IoTest, ReadersAreListedInOrder) {
    std::vector<std::string> names;
    for (const VolumeReader* r : volumeReaders()) names.emplace_back(r->name());
    EXPECT_EQ(names, (std::vector<std::string>{"NRRD", "MetaImage", "NIfTI-1", "InVesalius", "DICOM"}));
}

}  // namespace
}  // namespace volscope
