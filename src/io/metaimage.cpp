// MetaImage reader (ITK's MetaIO, https://itk.org/Wiki/ITK/MetaIO/Documentation): .mhd with a detached
// ElementDataFile and .mha with LOCAL data, raw or zlib-compressed, either byte order. MetaImage coordinates are
// LPS, as ITK's are.
#include <cctype>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>

#include "io/io_detail.h"

namespace volscope::io {
namespace {

constexpr std::size_t kMaxHeaderBytes = std::size_t{1} << 20;  // real headers are < 2 KiB

struct MetaHeader {
    std::map<std::string, std::string> fields;  // lower-case key -> value
    std::uint64_t dataOffset = 0;               // where LOCAL data starts
};

MetaHeader parseHeader(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw FileError(path, "cannot open");
    MetaHeader h;
    std::string line;
    std::size_t consumed = 0;
    int lineNumber = 0;
    bool sawDataFile = false;
    while (std::getline(in, line)) {
        consumed += line.size() + 1;
        ++lineNumber;
        if (consumed > kMaxHeaderBytes) throw DamagedFile(path, "header does not end within 1 MiB");
        const std::string_view text = trim(line);
        if (text.empty()) continue;
        const auto eq = text.find('=');
        if (eq == std::string_view::npos)
            throw DamagedFile(path, "header line " + std::to_string(lineNumber) + " is not 'Key = Value': '" +
                                        std::string(text.substr(0, 60)) + "'");
        const std::string key = toLower(trim(text.substr(0, eq)));
        h.fields[key] = std::string(trim(text.substr(eq + 1)));
        if (key == "elementdatafile") {  // always the last field; LOCAL data starts on the next line
            sawDataFile = true;
            break;
        }
    }
    if (!sawDataFile) throw DamagedFile(path, "header has no ElementDataFile field");
    h.dataOffset = consumed;
    return h;
}

const std::string* field(const MetaHeader& h, std::initializer_list<const char*> names) {
    for (const char* n : names)
        if (const auto it = h.fields.find(n); it != h.fields.end()) return &it->second;
    return nullptr;
}

bool parseBool(const std::filesystem::path& path, const MetaHeader& h, std::initializer_list<const char*> names) {
    const std::string* v = field(h, names);
    if (!v) return false;
    const std::string s = toLower(*v);
    if (s == "true" || s == "1") return true;
    if (s == "false" || s == "0") return false;
    throw DamagedFile(path, std::string(*names.begin()) + " '" + *v + "' is neither True nor False");
}

std::vector<double> numbers(const std::filesystem::path& path, const std::string& value, const char* key,
                            std::size_t count) {
    const auto v = parseDoubles(value);
    if (!v || v->size() != count)
        throw DamagedFile(path,
                          std::string(key) + " '" + value + "' does not give " + std::to_string(count) + " numbers");
    return *v;
}

StoredType parseElementType(const std::filesystem::path& path, const std::string& name) {
    // Sizes from MetaIO's MET_ValueTypeSize: MET_LONG and MET_ULONG are 4 bytes there.
    static const std::map<std::string, StoredType> types = {
        {"MET_CHAR", StoredType::Int8},      {"MET_UCHAR", StoredType::UInt8},  {"MET_SHORT", StoredType::Int16},
        {"MET_USHORT", StoredType::UInt16},  {"MET_INT", StoredType::Int32},    {"MET_UINT", StoredType::UInt32},
        {"MET_LONG", StoredType::Int32},     {"MET_ULONG", StoredType::UInt32}, {"MET_FLOAT", StoredType::Float32},
        {"MET_DOUBLE", StoredType::Float64},
    };
    if (const auto it = types.find(name); it != types.end()) return it->second;
    if (name.ends_with("_ARRAY"))
        throw DamagedFile(path, "ElementType " + name +
                                    " has several components per voxel; volscope reads scalar "
                                    "volumes");
    if (name == "MET_LONG_LONG" || name == "MET_ULONG_LONG")
        throw DamagedFile(path, "ElementType " + name + " (64-bit integers) is not supported");
    throw DamagedFile(path, "unknown ElementType '" + name + "'");
}

std::string modalityName(const std::string& metaModality) {
    static const std::map<std::string, std::string> names = {
        {"MET_MOD_CT", "CT"}, {"MET_MOD_MR", "MR"}, {"MET_MOD_NM", "NM"}, {"MET_MOD_US", "US"}};
    const auto it = names.find(metaModality);
    return it == names.end() ? std::string() : it->second;
}

class MetaImageReader final : public VolumeReader {
public:
    std::string_view name() const override { return "MetaImage"; }

    bool claims(const std::filesystem::path& path, std::span<const std::byte> head) const override {
        return hasSuffix(path, ".mha") || hasSuffix(path, ".mhd") || startsWith(head, "ObjectType") ||
               startsWith(head, "NDims");
    }

    Volume read(const std::filesystem::path& path, const ReadOptions& options) const override {
        const MetaHeader h = parseHeader(path);

        if (const std::string* objectType = field(h, {"objecttype"}); objectType && toLower(*objectType) != "image")
            throw DamagedFile(path, "ObjectType is '" + *objectType + "', not Image");
        const std::string* ndimsText = field(h, {"ndims"});
        if (!ndimsText) throw DamagedFile(path, "header has no NDims field");
        const auto ndims = parseInt(*ndimsText);
        if (!ndims || *ndims < 2 || *ndims > 3)
            throw DamagedFile(path, "NDims is '" + *ndimsText + "'; volscope reads 2D and 3D images");
        const auto n = static_cast<std::size_t>(*ndims);

        const std::string* dimSize = field(h, {"dimsize"});
        if (!dimSize) throw DamagedFile(path, "header has no DimSize field");
        const auto dims = parseInts(*dimSize);
        if (!dims || dims->size() != n)
            throw DamagedFile(path, "DimSize '" + *dimSize + "' does not give " + std::to_string(n) + " sizes");

        const std::string* elementType = field(h, {"elementtype"});
        if (!elementType) throw DamagedFile(path, "header has no ElementType field");
        const StoredType type = parseElementType(path, *elementType);
        if (const std::string* channels = field(h, {"elementnumberofchannels"})) {
            const auto c = parseInt(*channels);
            if (!c || *c != 1)
                throw DamagedFile(path, "ElementNumberOfChannels is " + *channels + "; volscope reads scalar volumes");
        }

        VolumeGeometry g;
        for (std::size_t a = 0; a < n; ++a) {
            if ((*dims)[a] < 1 || (*dims)[a] > std::numeric_limits<int>::max())
                throw DamagedFile(path, "DimSize " + std::to_string(a) + " is " + std::to_string((*dims)[a]));
            g.dims[static_cast<int>(a)] = static_cast<int>((*dims)[a]);
        }
        if (const std::string* s = field(h, {"elementspacing", "elementsize"})) {
            const auto v = numbers(path, *s, "ElementSpacing", n);
            for (std::size_t a = 0; a < n; ++a) {
                if (!std::isfinite(v[a]) || v[a] <= 0.0)
                    throw DamagedFile(
                        path, "ElementSpacing " + std::to_string(a) + " is " + formatNumber(v[a]) + " (must be > 0)");
                g.spacing[static_cast<int>(a)] = v[a];
            }
        }
        if (const std::string* o = field(h, {"offset", "position", "origin"})) {
            const auto v = numbers(path, *o, "Offset", n);
            for (std::size_t a = 0; a < n; ++a) g.origin[static_cast<int>(a)] = v[a];
        }
        if (const std::string* m = field(h, {"transformmatrix", "rotation", "orientation"})) {
            // ITK writes the direction of axis i as the i-th group of n numbers (MetaImageIO: transformMatrix[i * n
            // + j] = direction[j][i]) and reads it back the same way, so each group is one column of `direction`.
            const auto v = numbers(path, *m, "TransformMatrix", n * n);
            glm::dmat3 axes(1.0);
            for (std::size_t a = 0; a < n; ++a)
                for (std::size_t c = 0; c < n; ++c) axes[static_cast<int>(a)][static_cast<int>(c)] = v[a * n + c];
            // Unit columns scaled by ElementSpacing; a zero column stays zero and setAxes() refuses it.
            for (int a = 0; a < 3; ++a)
                if (const double length = glm::length(axes[a]); length > 0.0) axes[a] *= g.spacing[a] / length;
            setAxes(path, g, axes, "TransformMatrix");
        }
        checkGeometry(path, g, keptTypeOf(type));

        if (field(h, {"binarydata"}) && !parseBool(path, h, {"binarydata"}))
            throw DamagedFile(path, "BinaryData = False (ASCII voxels) is not supported");
        const Endian endian =
            parseBool(path, h, {"binarydatabyteordermsb", "elementbyteordermsb"}) ? Endian::Big : Endian::Little;
        const bool compressed = parseBool(path, h, {"compresseddata"});

        const std::string& dataFile = *field(h, {"elementdatafile"});
        std::filesystem::path dataPath = path;
        std::uint64_t offset = h.dataOffset;
        std::int64_t headerSize = 0;
        if (toLower(dataFile) != "local") {
            if (toLower(dataFile) == "list" || dataFile.find('%') != std::string::npos)
                throw DamagedFile(path, "ElementDataFile '" + dataFile + "' names several files; volscope reads one");
            dataPath = std::filesystem::path(dataFile);
            if (dataPath.is_relative()) dataPath = path.parent_path() / dataPath;
            offset = 0;
            if (const std::string* hs = field(h, {"headersize"})) {
                const auto v = parseInt(*hs);
                if (!v || *v < -1) throw DamagedFile(path, "HeaderSize '" + *hs + "' is not a count or -1");
                headerSize = *v;
            }
        }

        const std::uint64_t expected = static_cast<std::uint64_t>(g.voxelCount()) * storedSize(type);
        VoxelStorage voxels = withDataFile(path, dataPath, [&] {
            VoxelStorage voxels;
            if (!compressed) {
                FileSource probe(dataPath, 0);
                if (headerSize == -1) {  // -1: the data is the last `expected` bytes of the file
                    if (probe.size() < expected) checkDataSize(dataPath, probe.size(), expected);  // throws: truncated
                    offset = probe.size() - expected;
                } else {
                    offset += static_cast<std::uint64_t>(headerSize);
                }
                checkDataSize(dataPath, probe.size() - std::min(probe.size(), offset), expected);
                FileSource source(dataPath, offset);
                voxels = decodeVoxels(dataPath, source, type, endian, g.voxelCount(), options.progress);
            } else {
                if (headerSize == -1) throw DamagedFile(path, "HeaderSize -1 is only valid for uncompressed data");
                if (auto fast = inflateVoxels(dataPath, offset + static_cast<std::uint64_t>(headerSize), 0, type,
                                              endian, g.voxelCount(), options.progress))
                    return std::move(*fast);
                FileSource packed(dataPath, offset + static_cast<std::uint64_t>(headerSize));
                InflateSource source(dataPath, packed);
                voxels = decodeVoxels(dataPath, source, type, endian, g.voxelCount(), options.progress);
                checkNoMoreData(dataPath, source, expected);
            }
            return voxels;
        });

        Volume volume = finishVolume(path, g, std::move(voxels), {}, options);
        if (const std::string* m = field(h, {"modality"})) volume.modality = modalityName(*m);
        return volume;
    }
};

}  // namespace

std::unique_ptr<VolumeReader> makeMetaImageReader() { return std::make_unique<MetaImageReader>(); }

}  // namespace volscope::io
