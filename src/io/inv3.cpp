// InVesalius 3 project reader (.inv3): a gzipped tar holding main.plist (an Apple XML property list) and the
// volume as raw voxels (matrix.dat), read in memory with libarchive, no temporary files. The plist gives the voxel
// type (a numpy dtype), the file name, the shape [z, y, x], the spacing [x, y, z], the modality and a name.
#include <archive.h>
#include <archive_entry.h>
#include <pugixml.hpp>

#include <cmath>
#include <memory>

#include "io/io_detail.h"

namespace volscope::io {
namespace {

struct ArchiveCloser {
    void operator()(archive* a) const { archive_read_free(a); }
};
using ArchivePtr = std::unique_ptr<archive, ArchiveCloser>;

constexpr std::size_t kMaxPlistBytes = std::size_t{16} << 20;  // main.plist is ~1.5 KiB; anything huge is damage

std::string archiveError(archive* a) {
    const char* message = archive_error_string(a);
    return message ? message : "unknown libarchive error";
}

ArchivePtr openArchive(const std::filesystem::path& path) {
    ArchivePtr a(archive_read_new());
    if (!a) throw std::bad_alloc();
    archive_read_support_filter_gzip(a.get());
    archive_read_support_format_tar(a.get());
    constexpr std::size_t kBlock = std::size_t{1} << 16;  // libarchive's read block size
    if (archive_read_open_filename(a.get(), path.c_str(), kBlock) != ARCHIVE_OK)
        throw DamagedFile(path, std::string("is not a gzipped tar: ") + archiveError(a.get()));
    return a;
}

// The data of the current archive entry as a ByteSource.
class EntrySource final : public ByteSource {
public:
    EntrySource(const std::filesystem::path& path, archive* a) : path_(path), a_(a) {}
    std::size_t read(std::span<std::byte> out) override {
        std::size_t got = 0;
        while (got < out.size()) {
            const la_ssize_t n = archive_read_data(a_, out.data() + got, out.size() - got);
            if (n < 0) throw DamagedFile(path_, std::string("archive is damaged: ") + archiveError(a_));
            if (n == 0) break;
            got += static_cast<std::size_t>(n);
        }
        return got;
    }

private:
    std::filesystem::path path_;
    archive* a_;
};

std::string entryName(archive_entry* entry) {
    std::string name = archive_entry_pathname(entry) ? archive_entry_pathname(entry) : "";
    while (name.starts_with("./")) name.erase(0, 2);
    return name;
}

// Plist dictionaries alternate <key>name</key> and a value element.
pugi::xml_node plistValue(pugi::xml_node dict, std::string_view key) {
    for (pugi::xml_node k = dict.child("key"); k; k = k.next_sibling("key"))
        if (std::string_view(k.child_value()) == key) return k.next_sibling();
    return {};
}

class Inv3Reader final : public VolumeReader {
public:
    std::string_view name() const override { return "InVesalius"; }

    bool claims(const std::filesystem::path& path, std::span<const std::byte>) const override {
        return hasSuffix(path, ".inv3");
    }

    Volume read(const std::filesystem::path& path, const ReadOptions& options) const override {
        // Pass 1 finds main.plist; the matrix is read in the same pass when it comes after the plist (as InVesalius
        // writes it), else in a second pass.
        ArchivePtr a = openArchive(path);
        std::string plistDir;
        std::string plistText;
        archive_entry* entry = nullptr;
        int rc;
        while ((rc = archive_read_next_header(a.get(), &entry)) == ARCHIVE_OK) {
            const std::string name = entryName(entry);
            const auto slash = name.rfind('/');
            if (name.substr(slash == std::string::npos ? 0 : slash + 1) != "main.plist") continue;
            const la_int64_t size = archive_entry_size(entry);
            if (size < 0 || static_cast<std::uint64_t>(size) > kMaxPlistBytes)
                throw DamagedFile(path, "main.plist has an unusable size " + std::to_string(size));
            plistText.resize(static_cast<std::size_t>(size));
            EntrySource source(path, a.get());
            readExactly(path, source, std::as_writable_bytes(std::span(plistText)), "main.plist");
            plistDir = slash == std::string::npos ? "" : name.substr(0, slash + 1);
            break;
        }
        if (rc == ARCHIVE_FATAL) throw DamagedFile(path, std::string("archive is damaged: ") + archiveError(a.get()));
        if (plistText.empty()) throw DamagedFile(path, "has no main.plist: not an InVesalius project");

        pugi::xml_document doc;
        if (const pugi::xml_parse_result parsed = doc.load_buffer(plistText.data(), plistText.size()); !parsed)
            throw DamagedFile(path, std::string("main.plist is not valid XML: ") + parsed.description());
        const pugi::xml_node top = doc.child("plist").child("dict");
        if (!top) throw DamagedFile(path, "main.plist has no top-level <dict>");
        const pugi::xml_node matrix = plistValue(top, "matrix");
        if (!matrix || std::string_view(matrix.name()) != "dict")
            throw DamagedFile(path, "main.plist has no matrix dict");

        const std::string dtype = plistValue(matrix, "dtype").child_value();
        const auto [type, endian] = parseDtype(path, dtype);
        const std::string fileName = plistValue(matrix, "filename").child_value();
        if (fileName.empty()) throw DamagedFile(path, "main.plist: matrix has no filename");
        const std::vector<double> shape = numberArray(path, plistValue(matrix, "shape"), "matrix shape");
        const std::vector<double> spacing = numberArray(path, plistValue(top, "spacing"), "spacing");

        // shape is numpy's [z, y, x] of a C-order array, so x varies fastest in matrix.dat: volscope's own order.
        VolumeGeometry g;
        for (int a = 0; a < 3; ++a) {
            const double n = shape[2 - a];
            if (n != std::floor(n) || n < -1e9 || n > 1e9)
                throw DamagedFile(path, "main.plist: matrix shape entry " + formatNumber(n) + " is not a size");
            g.dims[a] = static_cast<int>(n);
            g.spacing[a] = spacing[a];
        }
        // InVesalius records no direction cosines. It stores DICOM axial slices with the row order flipped: i runs
        // toward the patient's left as in DICOM, j toward anterior (row 0 is posterior, where the head rest lies;
        // the face is at the last rows), k toward superior. In LPS that is diag(+1, -1, +1); the origin is voxel 0.
        g.direction = glm::dmat3(glm::dvec3(1, 0, 0), glm::dvec3(0, -1, 0), glm::dvec3(0, 0, 1));
        checkGeometry(path, g, keptTypeOf(type));

        const std::string matrixName = plistDir + fileName;
        const std::uint64_t expected = static_cast<std::uint64_t>(g.voxelCount()) * storedSize(type);
        std::optional<VoxelStorage> voxels = readMatrix(path, a.get(), matrixName, type, endian, g, expected);
        if (!voxels) {
            a = openArchive(path);
            voxels = readMatrix(path, a.get(), matrixName, type, endian, g, expected);
        }
        if (!voxels) throw DamagedFile(path, "has no " + matrixName + ", which main.plist names");

        Volume volume = finishVolume(path, g, std::move(*voxels), {}, options);
        volume.modality = plistValue(top, "modality").child_value();
        volume.description = plistValue(top, "name").child_value();
        return volume;
    }

private:
    // numpy dtype names ("int16") and array-interface strings ("<i2").
    static std::pair<StoredType, Endian> parseDtype(const std::filesystem::path& path, const std::string& dtype) {
        static const std::pair<const char*, StoredType> names[] = {
            {"int8", StoredType::Int8},       {"uint8", StoredType::UInt8},     {"int16", StoredType::Int16},
            {"uint16", StoredType::UInt16},   {"int32", StoredType::Int32},     {"uint32", StoredType::UInt32},
            {"float32", StoredType::Float32}, {"float64", StoredType::Float64}, {"i1", StoredType::Int8},
            {"u1", StoredType::UInt8},        {"i2", StoredType::Int16},        {"u2", StoredType::UInt16},
            {"i4", StoredType::Int32},        {"u4", StoredType::UInt32},       {"f4", StoredType::Float32},
            {"f8", StoredType::Float64},
        };
        std::string_view s = dtype;
        // numpy writes the native order, little endian on every platform InVesalius runs on.
        Endian endian = Endian::Little;
        if (!s.empty() && (s[0] == '<' || s[0] == '>' || s[0] == '|' || s[0] == '=')) {
            if (s[0] == '>') endian = Endian::Big;
            s.remove_prefix(1);
        }
        for (const auto& [name, type] : names)
            if (s == name) return {type, endian};
        throw DamagedFile(path, "main.plist: matrix dtype '" + dtype + "' is not supported");
    }

    static std::vector<double> numberArray(const std::filesystem::path& path, pugi::xml_node array, const char* what) {
        std::vector<double> out;
        if (array && std::string_view(array.name()) == "array")
            for (pugi::xml_node item : array.children()) {
                const auto v = parseDouble(item.child_value());
                if (!v)
                    throw DamagedFile(path, std::string("main.plist: ") + what + " holds '" + item.child_value() + "'");
                out.push_back(*v);
            }
        if (out.size() != 3)
            throw DamagedFile(path, std::string("main.plist: ") + what + " is not an array of 3 numbers");
        return out;
    }

    // Reads the matrix from the archive's remaining entries; nullopt when it is not among them.
    static std::optional<VoxelStorage> readMatrix(const std::filesystem::path& path, archive* a,
                                                  const std::string& matrixName, StoredType type, Endian endian,
                                                  const VolumeGeometry& g, std::uint64_t expected) {
        archive_entry* entry = nullptr;
        int rc;
        while ((rc = archive_read_next_header(a, &entry)) == ARCHIVE_OK) {
            if (entryName(entry) != matrixName) continue;
            if (archive_entry_size_is_set(entry))
                checkDataSize(path, static_cast<std::uint64_t>(archive_entry_size(entry)), expected);
            EntrySource source(path, a);
            VoxelStorage voxels = decodeVoxels(path, source, type, endian, g.voxelCount());
            checkNoMoreData(path, source, expected);
            return voxels;
        }
        if (rc == ARCHIVE_FATAL) throw DamagedFile(path, std::string("archive is damaged: ") + archiveError(a));
        return std::nullopt;
    }
};

}  // namespace

std::unique_ptr<VolumeReader> makeInv3Reader() { return std::make_unique<Inv3Reader>(); }

}  // namespace volscope::io
