#include "io/nrrd_writer.h"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <span>
#include <system_error>
#include <sstream>
#include <vector>

#include <zlib.h>

#include "core/error.h"
#include "io/atomic_write.h"
#include "io/io_detail.h"

namespace volscope {
namespace {

std::string_view nrrdTypeName(ScalarType type) {
    switch (type) {
        case ScalarType::UInt8: return "uint8";
        case ScalarType::Int16: return "int16";
        case ScalarType::UInt16: return "uint16";
        case ScalarType::Float32: return "float";
    }
    return "unknown";
}

std::string vectorText(const glm::dvec3& v) {
    return "(" + io::formatNumber(v.x) + "," + io::formatNumber(v.y) + "," + io::formatNumber(v.z) + ")";
}

std::string oneLine(std::string s) {
    std::replace_if(
        s.begin(), s.end(), [](char c) { return c == '\n' || c == '\r'; }, ' ');
    return s;
}

std::string headerText(const Volume& volume, bool gzip) {
    const VolumeGeometry& g = volume.geometry();
    std::ostringstream h;
    h << "NRRD0005\n"
      << "# written by volscope\n"
      << "type: " << nrrdTypeName(volume.scalarType()) << "\n"
      << "dimension: 3\n"
      << "space: left-posterior-superior\n"
      << "sizes: " << g.dims.x << " " << g.dims.y << " " << g.dims.z << "\n"
      << "space directions: " << vectorText(g.direction[0] * g.spacing.x) << " "
      << vectorText(g.direction[1] * g.spacing.y) << " " << vectorText(g.direction[2] * g.spacing.z) << "\n"
      << "kinds: domain domain domain\n"
      << "endian: little\n"
      << "encoding: " << (gzip ? "gzip" : "raw") << "\n"
      << "space origin: " << vectorText(g.origin) << "\n";
    if (!volume.description.empty()) h << "content: " << oneLine(volume.description) << "\n";
    if (!volume.modality.empty()) h << "modality:=" << oneLine(volume.modality) << "\n";
    const ValueMapping& m = volume.valueMapping();
    if (m.slope != 1.0 || m.intercept != 0.0)
        h << "volscope_rescale_slope:=" << io::formatNumber(m.slope) << "\n"
          << "volscope_rescale_intercept:=" << io::formatNumber(m.intercept) << "\n";
    h << "\n";
    return h.str();
}

class Sink {
public:
    Sink(std::ofstream& out, bool gzip) : out_(out), gzip_(gzip) {
        if (gzip_) {
            // Level 1: CT volumes are mostly air and soft tissue, where the fastest level already gets most of the
            // ratio; higher levels cost several times the time for a few percent.
            if (deflateInit2(&z_, 1, Z_DEFLATED, 15 + 16 /* gzip wrapper */, 8, Z_DEFAULT_STRATEGY) != Z_OK)
                throw std::runtime_error("zlib: deflateInit2 failed");
            buffer_.resize(std::size_t{1} << 20);
        }
    }
    ~Sink() {
        if (gzip_) deflateEnd(&z_);
    }
    Sink(const Sink&) = delete;
    Sink& operator=(const Sink&) = delete;

    void write(std::span<const std::byte> bytes) {
        if (!gzip_) {
            out_.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
            return;
        }
        z_.next_in = reinterpret_cast<Bytef*>(const_cast<std::byte*>(bytes.data()));
        z_.avail_in = static_cast<uInt>(bytes.size());
        pump(Z_NO_FLUSH);
    }

    void finish() {
        if (!gzip_) return;
        z_.next_in = nullptr;
        z_.avail_in = 0;
        pump(Z_FINISH);
    }

private:
    void pump(int flush) {
        while (true) {
            z_.next_out = reinterpret_cast<Bytef*>(buffer_.data());
            z_.avail_out = static_cast<uInt>(buffer_.size());
            const int rc = deflate(&z_, flush);
            if (rc == Z_STREAM_ERROR) throw std::runtime_error("zlib: deflate failed");
            out_.write(reinterpret_cast<const char*>(buffer_.data()),
                       static_cast<std::streamsize>(buffer_.size() - z_.avail_out));
            if (flush == Z_FINISH ? rc == Z_STREAM_END : (z_.avail_in == 0 && z_.avail_out != 0)) return;
        }
    }

    std::ofstream& out_;
    bool gzip_;
    z_stream z_{};
    std::vector<std::byte> buffer_;
};

template <class T>
void writeVoxels(Sink& sink, const std::vector<T>& voxels) {
    constexpr std::size_t kChunk = std::size_t{1} << 18;  // voxels per write; keeps each zlib call under 4 GiB
    std::vector<T> swapped;
    for (std::size_t done = 0; done < voxels.size(); done += kChunk) {
        const std::size_t n = std::min(kChunk, voxels.size() - done);
        std::span<const T> chunk(voxels.data() + done, n);
        if constexpr (sizeof(T) > 1) {
            if (std::endian::native == std::endian::big) {
                swapped.assign(chunk.begin(), chunk.end());
                for (T& v : swapped) {
                    auto* b = reinterpret_cast<std::byte*>(&v);
                    std::reverse(b, b + sizeof(T));
                }
                chunk = swapped;
            }
        }
        sink.write(std::as_bytes(chunk));
    }
}

}  // namespace

void writeNrrd(const Volume& volume, const std::filesystem::path& path, bool gzip) {
    writeAtomically(path, [&](const std::filesystem::path& part) {
        std::ofstream out(part, std::ios::binary | std::ios::trunc);
        if (!out) throw OutputError(path, "cannot create " + part.string() + ": " + std::strerror(errno));
        out << headerText(volume, gzip);
        Sink sink(out, gzip);
        std::visit([&](const auto& voxels) { writeVoxels(sink, voxels); }, volume.voxels());
        sink.finish();
        out.close();
        if (!out) throw OutputError(path, std::string("write failed: ") + std::strerror(errno));
    });
}

}  // namespace volscope
