#include "io/volume_reader.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <new>
#include <system_error>

#include "io/dicom.h"
#include "io/io_detail.h"

namespace volscope {

namespace io {

std::size_t storedSize(StoredType type) {
    switch (type) {
        case StoredType::Int8:
        case StoredType::UInt8: return 1;
        case StoredType::Int16:
        case StoredType::UInt16: return 2;
        case StoredType::Int32:
        case StoredType::UInt32:
        case StoredType::Float32: return 4;
        case StoredType::Float64: return 8;
    }
    return 0;
}

std::string_view storedTypeName(StoredType type) {
    switch (type) {
        case StoredType::Int8: return "int8";
        case StoredType::UInt8: return "uint8";
        case StoredType::Int16: return "int16";
        case StoredType::UInt16: return "uint16";
        case StoredType::Int32: return "int32";
        case StoredType::UInt32: return "uint32";
        case StoredType::Float32: return "float32";
        case StoredType::Float64: return "float64";
    }
    return "unknown";
}

StoredType storedTypeOf(ScalarType type) {
    switch (type) {
        case ScalarType::UInt8: return StoredType::UInt8;
        case ScalarType::Int16: return StoredType::Int16;
        case ScalarType::UInt16: return StoredType::UInt16;
        case ScalarType::Float32: return StoredType::Float32;
    }
    return StoredType::UInt8;
}

// ---------------------------------------------------------------------------------------------------------------
// Byte sources

FileSource::FileSource(const std::filesystem::path& path, std::uint64_t offset) : path_(path) {
    std::error_code ec;
    const auto status = std::filesystem::status(path, ec);
    if (status.type() == std::filesystem::file_type::not_found) throw FileError(path, "no such file");
    if (ec) throw FileError(path, "cannot access: " + ec.message());
    if (std::filesystem::is_directory(status)) throw FileError(path, "is a directory, not a file");
    size_ = std::filesystem::file_size(path, ec);
    if (ec) throw FileError(path, "cannot read: " + ec.message());
    in_.open(path, std::ios::binary);
    if (!in_) throw FileError(path, "cannot open: " + std::string(std::strerror(errno)));
    position_ = std::min(offset, size_);
    in_.seekg(static_cast<std::streamoff>(position_));
}

std::size_t FileSource::read(std::span<std::byte> out) {
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(out.size(), remaining()));
    if (n == 0) return 0;
    in_.read(reinterpret_cast<char*>(out.data()), static_cast<std::streamsize>(n));
    const auto got = static_cast<std::size_t>(in_.gcount());
    if (got != n) throw FileError(path_, "read error after " + std::to_string(position_ + got) + " bytes");
    position_ += got;
    return got;
}

InflateSource::InflateSource(const std::filesystem::path& path, ByteSource& compressed)
    : path_(path), compressed_(compressed), buffer_(std::size_t{1} << 20) {
    // windowBits 15 + 32: the largest window, with automatic zlib or gzip header detection (zlib.h, inflateInit2).
    if (inflateInit2(&stream_, 15 + 32) != Z_OK) throw Error("zlib: inflateInit2 failed");
}

InflateSource::~InflateSource() { inflateEnd(&stream_); }

std::size_t InflateSource::read(std::span<std::byte> out) {
    std::size_t produced = 0;
    while (produced < out.size() && !ended_) {
        if (stream_.avail_in == 0) {
            const std::size_t n = compressed_.read(buffer_);
            if (n == 0) {
                // The stream stops before zlib saw its end: the caller reports the data as truncated.
                ended_ = true;
                break;
            }
            stream_.next_in = reinterpret_cast<Bytef*>(buffer_.data());
            stream_.avail_in = static_cast<uInt>(n);
        }
        const std::size_t want = std::min<std::size_t>(out.size() - produced, std::numeric_limits<uInt>::max());
        stream_.next_out = reinterpret_cast<Bytef*>(out.data() + produced);
        stream_.avail_out = static_cast<uInt>(want);
        const int rc = inflate(&stream_, Z_NO_FLUSH);
        produced += want - stream_.avail_out;
        if (rc == Z_STREAM_END) {
            // Another gzip member may follow (what `cat a.gz b.gz` makes); anything else after the end is ignored.
            if (stream_.avail_in == 0) {
                const std::size_t n = compressed_.read(buffer_);
                stream_.next_in = reinterpret_cast<Bytef*>(buffer_.data());
                stream_.avail_in = static_cast<uInt>(n);
            }
            if (stream_.avail_in >= 2 && stream_.next_in[0] == 0x1f && stream_.next_in[1] == 0x8b) {
                inflateReset(&stream_);
            } else {
                ended_ = true;
            }
        } else if (rc == Z_DATA_ERROR || rc == Z_NEED_DICT) {
            throw DamagedFile(path_, std::string("compressed data is corrupt (zlib: ") +
                                         (stream_.msg ? stream_.msg : "data error") + ")");
        } else if (rc == Z_MEM_ERROR) {
            throw std::bad_alloc();
        } else if (rc != Z_OK && rc != Z_BUF_ERROR) {
            throw DamagedFile(path_, "compressed data cannot be inflated (zlib error " + std::to_string(rc) + ")");
        }
    }
    return produced;
}

void readExactly(const std::filesystem::path& path, ByteSource& source, std::span<std::byte> out,
                 std::string_view what) {
    std::size_t got = 0;
    while (got < out.size()) {
        const std::size_t n = source.read(out.subspan(got));
        if (n == 0) break;
        got += n;
    }
    if (got != out.size())
        throw DamagedFile(path, std::string(what) + " is truncated: expected " + std::to_string(out.size()) +
                                    " bytes, found " + std::to_string(got));
}

void skipBytes(const std::filesystem::path& path, ByteSource& source, std::uint64_t n, std::string_view what) {
    std::vector<std::byte> scratch(static_cast<std::size_t>(std::min<std::uint64_t>(n, 1 << 16)));
    std::uint64_t skipped = 0;
    while (skipped < n) {
        const auto want = static_cast<std::size_t>(std::min<std::uint64_t>(n - skipped, scratch.size()));
        const std::size_t got = source.read(std::span(scratch).first(want));
        if (got == 0)
            throw DamagedFile(path, std::string(what) + " is truncated: expected " + std::to_string(n) +
                                        " bytes to skip, found " + std::to_string(skipped));
        skipped += got;
    }
}

void checkDataSize(const std::filesystem::path& path, std::uint64_t available, std::uint64_t expected) {
    if (available < expected)
        throw DamagedFile(path, "data is truncated: expected " + std::to_string(expected) + " bytes, found " +
                                    std::to_string(available));
    if (available > expected)
        throw DamagedFile(path, "data is " + std::to_string(available) + " bytes but the header describes " +
                                    std::to_string(expected) + " (wrong sizes, type or header size?)");
}

void checkNoMoreData(const std::filesystem::path& path, ByteSource& source, std::uint64_t expected) {
    std::byte extra[1];
    if (source.read(extra) != 0)
        throw DamagedFile(path, "data is longer than the " + std::to_string(expected) +
                                    " bytes the header describes (wrong sizes or type?)");
}

// ---------------------------------------------------------------------------------------------------------------
// Voxel decoding

namespace {

void swapBytes(std::byte* data, std::size_t count, std::size_t size) {
    if (size == 1) return;
    for (std::size_t i = 0; i < count; ++i) std::reverse(data + i * size, data + (i + 1) * size);
}

bool needsSwap(Endian endian) { return (endian == Endian::Big) != (std::endian::native == std::endian::big); }

// Reads up to out.size() bytes, as many as the source has; returns how many.
std::size_t readAvailable(ByteSource& source, std::span<std::byte> out) {
    std::size_t got = 0;
    while (got < out.size()) {
        const std::size_t r = source.read(out.subspan(got));
        if (r == 0) break;
        got += r;
    }
    return got;
}

// Voxels per read: 16 MiB of the widest stored type. The result grows a chunk at a time as data arrives, so that a
// header that claims more voxels than its (compressed, or short) data holds fails at the end of the data, having
// allocated about what the data held, and not at an allocation of the size it claimed.
constexpr std::size_t kChunkBytes = std::size_t{16} << 20;

template <class T>
std::vector<T> readNative(const std::filesystem::path& path, ByteSource& source, Endian endian, std::size_t count) {
    std::vector<T> out;
    const std::size_t chunk = kChunkBytes / sizeof(T);
    std::size_t done = 0;
    while (done < count) {
        const std::size_t n = std::min(count - done, chunk);
        out.resize(done + n);
        auto bytes = std::as_writable_bytes(std::span(out).subspan(done, n));
        const std::size_t got = readAvailable(source, bytes);
        if (got != bytes.size())
            throw DamagedFile(path, "data is truncated: expected " + std::to_string(count * sizeof(T)) +
                                        " bytes, found " + std::to_string(done * sizeof(T) + got));
        if (needsSwap(endian)) swapBytes(bytes.data(), n, sizeof(T));
        done += n;
    }
    return out;
}

// Converts `From` voxels to `To` chunk by chunk; `convert` returns false for a value that cannot be kept.
template <class From, class To, class Convert>
std::vector<To> readConverted(const std::filesystem::path& path, ByteSource& source, Endian endian, std::size_t count,
                              Convert convert, std::string_view why) {
    std::vector<To> out;
    constexpr std::size_t kChunk = std::size_t{1} << 18;  // voxels per read: 2 MiB of float64, small next to `out`
    std::vector<From> chunk(std::min(count, kChunk));
    std::size_t done = 0;
    while (done < count) {
        const std::size_t n = std::min(count - done, kChunk);
        auto bytes = std::as_writable_bytes(std::span(chunk).first(n));
        const std::size_t got = readAvailable(source, bytes);
        out.resize(done + n);  // grows with the data, as readNative does
        if (got != bytes.size())
            throw DamagedFile(path, "data is truncated: expected " + std::to_string(count * sizeof(From)) +
                                        " bytes, found " + std::to_string(done * sizeof(From) + got));
        if (needsSwap(endian)) swapBytes(bytes.data(), n, sizeof(From));
        for (std::size_t i = 0; i < n; ++i)
            if (!convert(chunk[i], out[done + i]))
                throw DamagedFile(path, "voxel " + std::to_string(done + i) + " holds " +
                                            formatNumber(static_cast<double>(chunk[i])) + ", which " +
                                            std::string(why));
        done += n;
    }
    return out;
}

}  // namespace

VoxelStorage decodeVoxels(const std::filesystem::path& path, ByteSource& source, StoredType type, Endian endian,
                          std::int64_t count) {
    const auto n = static_cast<std::size_t>(count);
    try {
        switch (type) {
            case StoredType::UInt8: return readNative<std::uint8_t>(path, source, endian, n);
            case StoredType::Int16: return readNative<std::int16_t>(path, source, endian, n);
            case StoredType::UInt16: return readNative<std::uint16_t>(path, source, endian, n);
            case StoredType::Float32: return readNative<float>(path, source, endian, n);
            case StoredType::Int8:
                return readConverted<std::int8_t, std::int16_t>(
                    path, source, endian, n,
                    [](std::int8_t v, std::int16_t& o) {
                        o = v;
                        return true;
                    },
                    "");
            case StoredType::Int32:
                return readConverted<std::int32_t, float>(
                    path, source, endian, n,
                    [](std::int32_t v, float& o) {
                        o = static_cast<float>(v);
                        return static_cast<double>(o) == static_cast<double>(v);
                    },
                    "float32 cannot hold exactly (volscope keeps int32 data as float32 only when that is lossless)");
            case StoredType::UInt32:
                return readConverted<std::uint32_t, float>(
                    path, source, endian, n,
                    [](std::uint32_t v, float& o) {
                        o = static_cast<float>(v);
                        return static_cast<double>(o) == static_cast<double>(v);
                    },
                    "float32 cannot hold exactly (volscope keeps uint32 data as float32 only when that is lossless)");
            case StoredType::Float64:
                return readConverted<double, float>(
                    path, source, endian, n,
                    [](double v, float& o) {
                        if (std::isfinite(v) && std::abs(v) > std::numeric_limits<float>::max()) return false;
                        o = static_cast<float>(v);
                        return true;
                    },
                    "is beyond float32's range (volscope reads float64 data as float32)");
        }
    } catch (const std::bad_alloc&) {
        throw FileError(path, "not enough memory for " + std::to_string(count) + " voxels");
    }
    throw Error("decodeVoxels: unknown stored type");
}

// ---------------------------------------------------------------------------------------------------------------
// Geometry and the finished volume

void checkGeometry(const std::filesystem::path& path, const VolumeGeometry& geometry) {
    if (const std::string problem = validateGeometry(geometry); !problem.empty()) throw DamagedFile(path, problem);
}

void setAxes(const std::filesystem::path& path, VolumeGeometry& geometry, const glm::dmat3& axes,
             std::string_view what) {
    for (int a = 0; a < 3; ++a) {
        const double length = glm::length(axes[a]);
        if (!std::isfinite(length) || length <= 0.0)
            throw DamagedFile(path, std::string(what) + ": axis " + std::to_string(a) + " vector (" +
                                        formatNumber(axes[a].x) + "," + formatNumber(axes[a].y) + "," +
                                        formatNumber(axes[a].z) + ") has no length (spacing must be > 0)");
        geometry.spacing[a] = length;
        geometry.direction[a] = axes[a] / length;
    }
    // 1e-4 is validateGeometry()'s tolerance; headers stored in float32 (NIfTI) are orthogonal to ~1e-7.
    constexpr double kTolerance = 1e-4;
    for (int a = 0; a < 3; ++a)
        for (int b = a + 1; b < 3; ++b) {
            const double c = glm::dot(geometry.direction[a], geometry.direction[b]);
            if (std::abs(c) > kTolerance)
                throw DamagedFile(
                    path, std::string(what) + ": axes " + std::to_string(a) + " and " + std::to_string(b) + " are at " +
                              formatNumber(std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / std::numbers::pi) +
                              " degrees (a sheared grid; volscope needs orthogonal axes)");
        }
}

Volume finishVolume(const std::filesystem::path& path, const VolumeGeometry& geometry, VoxelStorage voxels,
                    ValueMapping mapping, const ReadOptions& options) {
    if (const std::size_t bad = countNonFinite(voxels); bad > 0) {
        if (!options.replaceNonFinite)
            throw DamagedFile(path, std::to_string(bad) + (bad == 1 ? " voxel is" : " voxels are") +
                                        " NaN or infinite; use --replace-nonfinite VALUE to load them replaced");
        replaceNonFinite(voxels, *options.replaceNonFinite);
    }
    try {
        return Volume(geometry, std::move(voxels), mapping);
    } catch (const FileError&) {
        throw;
    } catch (const Error& e) {
        throw DamagedFile(path, e.what());
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Text

std::string_view trim(std::string_view s) {
    const auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f'; };
    while (!s.empty() && space(s.front())) s.remove_prefix(1);
    while (!s.empty() && space(s.back())) s.remove_suffix(1);
    return s;
}

std::string toLower(std::string_view s) {
    std::string out(s);
    for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return out;
}

bool startsWith(std::span<const std::byte> head, std::string_view prefix) {
    return head.size() >= prefix.size() && std::memcmp(head.data(), prefix.data(), prefix.size()) == 0;
}

bool hasSuffix(const std::filesystem::path& path, std::string_view suffix) {
    const std::string name = toLower(path.filename().string());
    return name.size() >= suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::optional<double> parseDouble(std::string_view s) {
    s = trim(s);
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty()) return std::nullopt;
    double v = 0.0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
    return v;
}

std::optional<std::int64_t> parseInt(std::string_view s) {
    s = trim(s);
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty()) return std::nullopt;
    std::int64_t v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
    return v;
}

namespace {
template <class T, class Parse>
std::optional<std::vector<T>> parseList(std::string_view s, Parse parse) {
    std::vector<T> out;
    std::size_t i = 0;
    while (true) {
        while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
        if (i == s.size()) break;
        std::size_t j = i;
        while (j < s.size() && !std::isspace(static_cast<unsigned char>(s[j]))) ++j;
        const auto v = parse(s.substr(i, j - i));
        if (!v) return std::nullopt;
        out.push_back(*v);
        i = j;
    }
    return out;
}
}  // namespace

std::optional<std::vector<double>> parseDoubles(std::string_view s) { return parseList<double>(s, parseDouble); }

std::optional<std::vector<std::int64_t>> parseInts(std::string_view s) { return parseList<std::int64_t>(s, parseInt); }

std::string formatNumber(double v) {
    char buffer[64];
    const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
    return ec == std::errc() ? std::string(buffer, end) : std::to_string(v);
}

}  // namespace io

// ---------------------------------------------------------------------------------------------------------------
// The reader list and readVolume()

std::span<const VolumeReader* const> volumeReaders() {
    static const auto owned = [] {
        std::vector<std::unique_ptr<VolumeReader>> r;
        r.push_back(io::makeNrrdReader());
        r.push_back(io::makeMetaImageReader());
        r.push_back(io::makeNiftiReader());
        r.push_back(io::makeInv3Reader());
        r.push_back(io::makeDicomReader());  // last: it also claims files by name (.dcm) without the preamble
        return r;
    }();
    static const auto pointers = [] {
        std::vector<const VolumeReader*> p;
        for (const auto& r : owned) p.push_back(r.get());
        return p;
    }();
    return pointers;
}

Volume readVolume(const std::filesystem::path& path, const ReadOptions& options) {
    if (options.raw) return io::readRaw(path, *options.raw, options);
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec)) return readDicom(path, options);  // a folder is a DICOM series

    io::FileSource file(path, 0);  // throws FileError for a missing file or a directory
    if (file.size() == 0) throw DamagedFile(path, "file is empty");
    std::vector<std::byte> head(
        static_cast<std::size_t>(std::min<std::uint64_t>(file.size(), VolumeReader::kHeadBytes)));
    io::readExactly(path, file, head, "file");

    std::string tried;
    for (const VolumeReader* reader : volumeReaders()) {
        tried += (tried.empty() ? "" : ", ") + std::string(reader->name());
        if (!reader->claims(path, head)) continue;
        try {
            return reader->read(path, options);
        } catch (const NotMyFormat&) {
            continue;  // the reader looked closer and declined it
        }
    }
    throw NotMyFormat(path, "not a volume volscope can read (tried " + tried + ")");
}

}  // namespace volscope
