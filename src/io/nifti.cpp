// NIfTI-1 reader (https://nifti.nimh.nih.gov/nifti-1, nifti1.h): single-file .nii, plain or gzipped (.nii.gz),
// either byte order. Geometry follows the standard's methods in its order of preference: sform (method 3) when
// sform_code > 0, else the qform quaternion (method 2) when qform_code > 0, else pixdim alone (method 1). NIfTI's
// world is RAS; volscope's is LPS, so x and y are negated.
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>

#include "io/io_detail.h"

namespace volscope::io {
namespace {

constexpr std::size_t kHeaderSize = 348;  // sizeof(nifti_1_header)

// Field offsets in nifti_1_header (nifti1.h).
namespace offset {
constexpr std::size_t sizeofHdr = 0, dim = 40, datatype = 70, pixdim = 76, voxOffset = 108, sclSlope = 112,
                      sclInter = 116, xyztUnits = 123, descrip = 148, qformCode = 252, sformCode = 254, quaternB = 256,
                      qoffsetX = 268, srowX = 280, srowY = 296, srowZ = 312, magic = 344;
}

class HeaderView {
public:
    HeaderView(std::span<const std::byte> bytes, bool swap) : bytes_(bytes), swap_(swap) {}
    template <class T>
    T get(std::size_t at) const {
        std::array<std::byte, sizeof(T)> b;
        std::memcpy(b.data(), bytes_.data() + at, sizeof(T));
        if (swap_) std::reverse(b.begin(), b.end());
        T v;
        std::memcpy(&v, b.data(), sizeof(T));
        return v;
    }
    std::int16_t i16(std::size_t at) const { return get<std::int16_t>(at); }
    float f32(std::size_t at) const { return get<float>(at); }

private:
    std::span<const std::byte> bytes_;
    bool swap_;
};

std::int32_t sizeofHdr(std::span<const std::byte> head, bool swap) {
    return HeaderView(head, swap).get<std::int32_t>(offset::sizeofHdr);
}

bool isGzip(std::span<const std::byte> head) {
    return head.size() >= 2 && head[0] == std::byte{0x1f} && head[1] == std::byte{0x8b};
}

std::optional<StoredType> storedTypeOfDatatype(int datatype) {
    switch (datatype) {
        case 2: return StoredType::UInt8;     // DT_UINT8
        case 4: return StoredType::Int16;     // DT_INT16
        case 8: return StoredType::Int32;     // DT_INT32
        case 16: return StoredType::Float32;  // DT_FLOAT32
        case 64: return StoredType::Float64;  // DT_FLOAT64
        case 256: return StoredType::Int8;    // DT_INT8
        case 512: return StoredType::UInt16;  // DT_UINT16
        case 768: return StoredType::UInt32;  // DT_UINT32
        default: return std::nullopt;
    }
}

std::string datatypeName(int datatype) {
    switch (datatype) {
        case 32: return "32 (complex64)";
        case 128: return "128 (RGB24)";
        case 1024: return "1024 (int64)";
        case 1280: return "1280 (uint64)";
        case 1536: return "1536 (float128)";
        case 1792: return "1792 (complex128)";
        case 2048: return "2048 (complex256)";
        case 2304: return "2304 (RGBA32)";
        default: return std::to_string(datatype);
    }
}

// Millimetres per unit of xyzt_units' spatial part (nifti1.h NIFTI_UNITS_*); 0 (unknown) is taken as mm.
double millimetresPerUnit(const std::filesystem::path& path, int xyztUnits) {
    switch (xyztUnits & 0x07) {
        case 0:
        case 2: return 1.0;     // NIFTI_UNITS_UNKNOWN, NIFTI_UNITS_MM
        case 1: return 1000.0;  // NIFTI_UNITS_METER
        case 3: return 0.001;   // NIFTI_UNITS_MICRON
        default: throw DamagedFile(path, "xyzt_units has unknown spatial unit " + std::to_string(xyztUnits & 0x07));
    }
}

// Rotation of the qform quaternion (b, c, d), a = sqrt(1 - b^2 - c^2 - d^2), as nifti1_io's
// nifti_quatern_to_mat44 computes it, including its handling of a slightly non-unit quaternion.
glm::dmat3 quaternionRotation(double b, double c, double d) {
    double a = 1.0 - (b * b + c * c + d * d);
    if (a < 1e-7) {
        a = 1.0 / std::sqrt(b * b + c * c + d * d);
        b *= a;
        c *= a;
        d *= a;
        a = 0.0;
    } else {
        a = std::sqrt(a);
    }
    glm::dmat3 r;  // r[column][row]
    r[0] = {a * a + b * b - c * c - d * d, 2 * b * c + 2 * a * d, 2 * b * d - 2 * a * c};
    r[1] = {2 * b * c - 2 * a * d, a * a + c * c - b * b - d * d, 2 * c * d + 2 * a * b};
    r[2] = {2 * b * d + 2 * a * c, 2 * c * d - 2 * a * b, a * a + d * d - c * c - b * b};
    return r;
}

class NiftiReader final : public VolumeReader {
public:
    std::string_view name() const override { return "NIfTI-1"; }

    bool claims(const std::filesystem::path& path, std::span<const std::byte> head) const override {
        if (hasSuffix(path, ".nii") || hasSuffix(path, ".nii.gz")) return true;
        if (head.size() < kHeaderSize) return false;
        const bool sized = sizeofHdr(head, false) == 348 || sizeofHdr(head, true) == 348;
        return sized && std::memcmp(head.data() + offset::magic, "n+1", 4) == 0;
    }

    Volume read(const std::filesystem::path& path, const ReadOptions& options) const override {
        FileSource file(path, 0);
        std::array<std::byte, 2> magic{};
        const bool gzip = file.read(magic) == 2 && isGzip(magic);
        FileSource raw(path, 0);
        std::optional<InflateSource> inflated;
        if (gzip) inflated.emplace(path, raw);
        ByteSource& source = gzip ? static_cast<ByteSource&>(*inflated) : raw;

        std::array<std::byte, kHeaderSize> bytes{};
        readExactly(path, source, bytes, "NIfTI header");
        bool swap = false;
        if (sizeofHdr(bytes, false) != 348) {
            if (sizeofHdr(bytes, true) == 348) {
                swap = true;
            } else {
                const bool nifti2 = sizeofHdr(bytes, false) == 540 || sizeofHdr(bytes, true) == 540;
                throw DamagedFile(path, nifti2 ? "is NIfTI-2, which volscope does not read"
                                               : "sizeof_hdr is " + std::to_string(sizeofHdr(bytes, false)) +
                                                     " (expected 348): not a NIfTI-1 header");
            }
        }
        const HeaderView h(bytes, swap);
        if (std::memcmp(bytes.data() + offset::magic, "ni1", 4) == 0)
            throw DamagedFile(path, "is the header of a .hdr/.img pair (magic ni1); volscope reads single-file .nii");
        if (std::memcmp(bytes.data() + offset::magic, "n+1", 4) != 0)
            throw DamagedFile(path, "magic is not 'n+1' (an ANALYZE 7.5 header?)");

        // Dimensions: dim[0] axes, dim[1..3] spatial; any further axis must be 1 (a 4D series is refused).
        const int rank = h.i16(offset::dim);
        if (rank < 1 || rank > 7) throw DamagedFile(path, "dim[0] is " + std::to_string(rank) + " (must be 1..7)");
        VolumeGeometry g;
        for (int a = 0; a < 3; ++a) g.dims[a] = a < rank ? h.i16(offset::dim + 2 * (a + 1)) : 1;
        for (int a = 3; a < rank; ++a)
            if (const int n = h.i16(offset::dim + 2 * (a + 1)); n != 1)
                throw DamagedFile(path, "dim[" + std::to_string(a + 1) + "] is " + std::to_string(n) +
                                            ": a 4D or multi-component image; volscope reads one 3D volume");

        const int datatype = h.i16(offset::datatype);
        const auto type = storedTypeOfDatatype(datatype);
        if (!type) throw DamagedFile(path, "datatype " + datatypeName(datatype) + " is not supported");

        // Geometry, converted to millimetres and LPS.
        const double mm = millimetresPerUnit(path, static_cast<unsigned char>(bytes[offset::xyztUnits]));
        const glm::dvec3 lpsFromRas(-1.0, -1.0, 1.0);
        const int sformCode = h.i16(offset::sformCode), qformCode = h.i16(offset::qformCode);
        auto pixdim = [&](int a) {
            const double d = h.f32(offset::pixdim + 4 * (a + 1));
            if (!std::isfinite(d) || d <= 0.0)
                throw DamagedFile(
                    path, "pixdim[" + std::to_string(a + 1) + "] is " + formatNumber(d) + " (spacing must be > 0)");
            return d * mm;
        };
        glm::dmat3 axes(1.0);  // columns: RAS vector of one step along i, j, k
        glm::dvec3 origin(0.0);
        std::string_view method;
        if (sformCode > 0) {
            method = "sform";
            for (int r = 0; r < 3; ++r) {
                const std::size_t row = r == 0 ? offset::srowX : r == 1 ? offset::srowY : offset::srowZ;
                for (int c = 0; c < 3; ++c) axes[c][r] = h.f32(row + 4 * c) * mm;
                origin[r] = h.f32(row + 12) * mm;
            }
        } else if (qformCode > 0) {
            method = "qform";
            const glm::dmat3 rotation =
                quaternionRotation(h.f32(offset::quaternB), h.f32(offset::quaternB + 4), h.f32(offset::quaternB + 8));
            // qfac (pixdim[0]) is -1 for a left-handed grid; the standard says to treat any other value as 1.
            const double qfac = h.f32(offset::pixdim) == -1.0f ? -1.0 : 1.0;
            for (int c = 0; c < 3; ++c) axes[c] = rotation[c] * pixdim(c) * (c == 2 ? qfac : 1.0);
            for (int r = 0; r < 3; ++r) origin[r] = h.f32(offset::qoffsetX + 4 * r) * mm;
        } else {
            method = "pixdim";
            for (int c = 0; c < 3; ++c) axes[c][c] = pixdim(c);
        }
        for (int c = 0; c < 3; ++c) axes[c] *= lpsFromRas;
        g.origin = origin * lpsFromRas;
        setAxes(path, g, axes, method);
        checkGeometry(path, g, keptTypeOf(*type));

        // Data: from vox_offset to the end.
        const double voxOffset = h.f32(offset::voxOffset);
        if (!std::isfinite(voxOffset) || voxOffset < static_cast<double>(kHeaderSize) ||
            voxOffset != std::floor(voxOffset) || voxOffset > 1e12)
            throw DamagedFile(path, "vox_offset is " + formatNumber(voxOffset) + " (must be a whole number >= 348)");
        const auto start = static_cast<std::uint64_t>(voxOffset);
        const std::uint64_t expected = static_cast<std::uint64_t>(g.voxelCount()) * storedSize(*type);
        const Endian endian = (std::endian::native == std::endian::little) != swap ? Endian::Little : Endian::Big;
        VoxelStorage voxels;
        if (!gzip) {
            checkDataSize(path, file.size() - std::min(file.size(), start), expected);
            FileSource data(path, start);
            voxels = decodeVoxels(path, data, *type, endian, g.voxelCount(), options.progress);
        } else if (auto fast = inflateVoxels(path, 0, start, *type, endian, g.voxelCount(), options.progress)) {
            voxels = std::move(*fast);
        } else {
            skipBytes(path, source, start - kHeaderSize, "header extension");
            voxels = decodeVoxels(path, source, *type, endian, g.voxelCount(), options.progress);
            checkNoMoreData(path, source, expected);
        }

        // scl_slope 0 (or not finite) means the stored values are the data values (nifti1.h).
        ValueMapping mapping;
        const double slope = h.f32(offset::sclSlope), intercept = h.f32(offset::sclInter);
        if (std::isfinite(slope) && slope != 0.0) mapping = {slope, std::isfinite(intercept) ? intercept : 0.0};

        Volume volume = finishVolume(path, g, std::move(voxels), mapping, options);
        const char* descrip = reinterpret_cast<const char*>(bytes.data() + offset::descrip);
        volume.description = std::string(descrip, strnlen(descrip, 80));
        return volume;
    }
};

}  // namespace

std::unique_ptr<VolumeReader> makeNiftiReader() { return std::make_unique<NiftiReader>(); }

}  // namespace volscope::io
