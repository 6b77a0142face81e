#include "io/dicom_structure.h"

#include <array>
#include <optional>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <string_view>
#include <utility>
#include <vector>

#include <zlib.h>

namespace volscope::io {

namespace {

constexpr std::uint32_t kUndefinedLength = 0xffffffffu;
constexpr std::size_t kMaxInflated = std::size_t{2} << 30;
constexpr std::uint16_t kItemGroup = 0xfffe;
constexpr std::uint16_t kItem = 0xe000, kItemDelimitation = 0xe00d, kSequenceDelimitation = 0xe0dd;

// PS3.5 Table 6.2-1. The second group has a 2-byte reserved field and a 4-byte length (PS3.5 §7.1.2).
constexpr std::array<std::string_view, 21> kShortVrs{"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FL", "FD", "IS", "LO",
                                                     "LT", "PN", "SH", "SL", "SS", "ST", "TM", "UI", "UL", "US"};
constexpr std::array<std::string_view, 13> kLongVrs{"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                                    "SV", "UC", "UN", "UR", "UT", "UV"};

bool listed(std::string_view vr, auto const& list) {
    for (std::string_view v : list)
        if (v == vr) return true;
    return false;
}

struct Tag {
    std::uint16_t group = 0, element = 0;
    bool operator==(const Tag&) const = default;
};

constexpr Tag kPixelData{0x7fe0, 0x0010};

std::string tagName(Tag t) {
    char s[16];
    std::snprintf(s, sizeof s, "(%04x,%04x)", t.group, t.element);
    return s;
}

// Thrown inside the walk; walkDicomStructure turns it into DicomStructure::problem.
struct Refusal {
    std::string problem;
};

class Walker {
public:
    Walker(std::istream& in, std::uint64_t size) : in_(in), size_(size) {}

    DicomStructure walk() {
        DicomStructure s;
        try {
            std::uint64_t pos = 0;
            unsigned char prefix[4];
            if (read(128, prefix, 4) && std::memcmp(prefix, "DICM", 4) == 0) {
                s.hasPreamble = true;
                pos = 132;
            }
            if (startsGroup2(pos)) {
                s.hasFileMeta = true;
                pos = walkFileMeta(pos, s.transferSyntax);
            } else if (s.hasPreamble) {
                throw Refusal{"no file meta information (group 0002) after the DICM prefix"};
            }
            s.encoding = s.transferSyntax.empty() ? guessEncoding(pos) : encodingOf(s.transferSyntax);
            // Some writers declare an explicit VR little endian syntax over an implicit VR data set (pydicom's
            // SC_rgb_jpeg.dcm); GDCM reads those by looking at the first element, and so does this walk. GDCM reads
            // a big endian one whose first element has no VR as little endian: refused.
            if (s.encoding.explicitVr && !s.encoding.deflated && !hasVr(pos)) {
                if (s.encoding.bigEndian)
                    throw Refusal{"the first element of the explicit VR big endian data set, at byte " +
                                  std::to_string(pos) + ", has no value representation"};
                s.encoding.explicitVr = false;
            }
            if (!s.encoding.deflated) {
                walkDataSet(pos, size_, s.encoding, 0, false);
            } else {
                // GDCM inflates the data set and reads it as explicit VR little endian; so does the walk.
                std::istringstream inflated(inflate(pos));
                Walker(inflated, static_cast<std::uint64_t>(inflated.str().size()))
                    .walkDataSet(0, inflated.str().size(), DicomEncoding{}, 0, false);
            }
            checkImagePixel();
        } catch (const Refusal& r) {
            s.problem = r.problem;
        }
        return s;
    }

private:
    // The Image Pixel attributes GDCM asserts on (PS3.3 §C.7.6.3): their names, and whether a value is one an
    // image can have (BitsStored and HighBit are checked against BitsAllocated instead).
    static const char* pixelAttributeName(std::uint16_t element) {
        switch (element) {
            case 0x0002: return "SamplesPerPixel";
            case 0x0006: return "PlanarConfiguration";
            case 0x0100: return "BitsAllocated";
            case 0x0101: return "BitsStored";
            case 0x0102: return "HighBit";
            case 0x0103: return "PixelRepresentation";
            default: return nullptr;
        }
    }
    static bool possible(std::uint16_t element, std::uint32_t v) {
        switch (element) {
            case 0x0002: return v == 1 || v == 3 || v == 4;
            case 0x0100: return v == 1 || v == 8 || v == 12 || v == 16 || v == 32 || v == 64;
            case 0x0006:
            case 0x0103: return v <= 1;
            default: return true;
        }
    }
    static constexpr std::uint32_t kNotOneUs = 0x10000;  // a value that is not one US

    void checkImagePixel() const {
        const auto value = [&](std::uint16_t element) -> std::optional<std::uint32_t> {
            for (const auto& [el, v] : pixel_)
                if (el == element) return v;
            return std::nullopt;
        };
        for (const auto& [element, v] : pixel_) {
            const std::string tag = std::string(pixelAttributeName(element)) + " " + tagName({0x0028, element});
            if (v == kNotOneUs) throw Refusal{tag + " is not one 16-bit value"};
            if (!possible(element, v)) throw Refusal{tag + " is " + std::to_string(v) + ", which no image can have"};
        }
        const auto allocated = value(0x0100), stored = value(0x0101), high = value(0x0102);
        if (stored && (*stored == 0 || (allocated && *stored > *allocated)))
            throw Refusal{"BitsStored (0028,0101) is " + std::to_string(*stored) + " with BitsAllocated " +
                          std::to_string(allocated.value_or(0))};
        if (high && allocated && *high >= *allocated)
            throw Refusal{"HighBit (0028,0102) is " + std::to_string(*high) + " with BitsAllocated " +
                          std::to_string(*allocated)};
    }

    struct Header {
        Tag tag;
        std::string vr;  // empty for implicit VR and for items and delimiters
        std::uint32_t length = 0;
        std::uint64_t valueAt = 0;
    };

    void notePixelAttribute(const Header& h, const DicomEncoding& e);

    bool read(std::uint64_t at, unsigned char* out, std::size_t n) {
        if (at > size_ || n > size_ - at) return false;
        in_.clear();
        in_.seekg(static_cast<std::streamoff>(at));
        in_.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n));
        return static_cast<std::size_t>(in_.gcount()) == n;
    }

    static std::uint16_t u16(const unsigned char* p, bool big) {
        return big ? static_cast<std::uint16_t>(p[0] << 8 | p[1]) : static_cast<std::uint16_t>(p[1] << 8 | p[0]);
    }
    static std::uint32_t u32(const unsigned char* p, bool big) {
        return big ? std::uint32_t{p[0]} << 24 | std::uint32_t{p[1]} << 16 | std::uint32_t{p[2]} << 8 | p[3]
                   : std::uint32_t{p[3]} << 24 | std::uint32_t{p[2]} << 16 | std::uint32_t{p[1]} << 8 | p[0];
    }

    // The rest of the file from `pos`, a raw deflate stream (PS3.5 §A.5, RFC 1951), inflated.
    std::string inflate(std::uint64_t pos) {
        std::string packed(size_ - pos, '\0');
        read(pos, reinterpret_cast<unsigned char*>(packed.data()), packed.size());
        z_stream z{};
        if (inflateInit2(&z, -MAX_WBITS) != Z_OK) throw Refusal{"cannot start inflating the deflated data set"};
        z.next_in = reinterpret_cast<Bytef*>(packed.data());
        z.avail_in = static_cast<uInt>(packed.size());
        std::string out;
        int rc = Z_OK;
        while (rc == Z_OK) {
            char chunk[65536];
            z.next_out = reinterpret_cast<Bytef*>(chunk);
            z.avail_out = sizeof chunk;
            rc = ::inflate(&z, Z_NO_FLUSH);
            out.append(chunk, sizeof chunk - z.avail_out);
            if (out.size() > kMaxInflated) {
                inflateEnd(&z);
                throw Refusal{"the deflated data set inflates to more than 2 GiB"};
            }
            if (rc == Z_BUF_ERROR && z.avail_in == 0) break;  // the stream stops short of its end
        }
        inflateEnd(&z);
        if (rc != Z_STREAM_END)
            throw Refusal{"the deflated data set cannot be inflated (" + std::string(z.msg ? z.msg : "cut short") +
                          ")"};
        return out;
    }

    bool hasVr(std::uint64_t pos) {
        unsigned char b[6];
        if (!read(pos, b, 6)) return false;
        const std::string_view vr(reinterpret_cast<const char*>(b + 4), 2);
        return listed(vr, kShortVrs) || listed(vr, kLongVrs);
    }

    bool startsGroup2(std::uint64_t pos) {
        unsigned char b[2];
        return read(pos, b, 2) && u16(b, false) == 0x0002;
    }

    // Items and delimiters have no VR in any transfer syntax (PS3.5 §7.5).
    Header readHeader(std::uint64_t pos, std::uint64_t end, const DicomEncoding& e) {
        unsigned char b[12];
        if (end - pos < 8 || !read(pos, b, 8))
            throw Refusal{"a data element header at byte " + std::to_string(pos) + " is cut short"};
        Header h;
        h.tag = {u16(b, e.bigEndian), u16(b + 2, e.bigEndian)};
        if (!e.explicitVr || h.tag.group == kItemGroup) {
            h.length = u32(b + 4, e.bigEndian);
            h.valueAt = pos + 8;
            if (h.tag.group == kItemGroup && h.tag.element != kItem && h.length != 0)
                throw Refusal{"the delimiter " + tagName(h.tag) + " at byte " + std::to_string(pos) + " has length " +
                              std::to_string(h.length) + " instead of 0"};
            return h;
        }
        h.vr.assign(reinterpret_cast<const char*>(b + 4), 2);
        if (listed(h.vr, kShortVrs)) {
            h.length = u16(b + 6, e.bigEndian);
            h.valueAt = pos + 8;
        } else if (listed(h.vr, kLongVrs)) {
            if (end - pos < 12 || !read(pos, b, 12))
                throw Refusal{"the header of " + tagName(h.tag) + " at byte " + std::to_string(pos) + " is cut short"};
            h.length = u32(b + 8, e.bigEndian);
            h.valueAt = pos + 12;
        } else {
            throw Refusal{"data element " + tagName(h.tag) + " at byte " + std::to_string(pos) +
                          " has no valid value representation"};
        }
        return h;
    }

    // The value of a defined-length element must fit in what encloses it (the file, an item or a sequence).
    static std::uint64_t valueEnd(const Header& h, std::uint64_t end, std::string_view where) {
        if (h.length <= end - h.valueAt) return h.valueAt + h.length;
        if (h.tag == kPixelData)
            throw Refusal{"pixel data is truncated: expected " + std::to_string(h.length) + " bytes, found " +
                          std::to_string(end - h.valueAt)};
        throw Refusal{tagName(h.tag) + " at byte " + std::to_string(h.valueAt) + " declares " +
                      std::to_string(h.length) + " bytes, but " + std::string(where) + " has only " +
                      std::to_string(end - h.valueAt) + " left"};
    }

    // PS3.10 §7.1: explicit VR little endian, no sequences, defined lengths, and something after it.
    std::uint64_t walkFileMeta(std::uint64_t pos, std::string& transferSyntax) {
        DicomEncoding meta;
        // A few old files write the meta group in implicit VR (GDCM reads them, adding the VRs).
        meta.explicitVr = hasVr(pos);
        while (startsGroup2(pos)) {
            const Header h = readHeader(pos, size_, meta);
            if (h.vr == "SQ" || h.length == kUndefinedLength)
                throw Refusal{"the file meta information holds " + tagName(h.tag) + " as a sequence or with undefined "
                              "length at byte " + std::to_string(pos)};
            const std::uint64_t next = valueEnd(h, size_, "the file");
            if (h.tag == Tag{0x0002, 0x0010}) {
                std::string uid(h.length, '\0');
                read(h.valueAt, reinterpret_cast<unsigned char*>(uid.data()), uid.size());
                while (!uid.empty() && (uid.back() == '\0' || uid.back() == ' ')) uid.pop_back();
                transferSyntax = uid;
            }
            pos = next;
        }
        if (size_ - pos < 8) throw Refusal{"no data set after the file meta information"};
        return pos;
    }

    static DicomEncoding encodingOf(std::string_view uid) {
        DicomEncoding e;
        if (uid == "1.2.840.10008.1.2") e.explicitVr = false;
        if (uid == "1.2.840.10008.1.2.2") e.bigEndian = true;
        if (uid == "1.2.840.10008.1.2.1.99") e.deflated = true;
        return e;  // every other transfer syntax (the compressed ones too) is explicit VR little endian
    }

    // Without file meta information, as GDCM guesses: a valid VR after the first tag means explicit VR, a first
    // group of 0x0800 read little endian means big endian.
    DicomEncoding guessEncoding(std::uint64_t pos) {
        unsigned char b[2];
        if (!read(pos, b, 2)) throw Refusal{"too short to hold a data element"};
        DicomEncoding e;
        e.explicitVr = hasVr(pos);
        e.bigEndian = u16(b, false) == 0x0800;
        return e;
    }

    // Elements from `pos` up to `end`; with `inItem`, an undefined-length item ending at its delimiter instead.
    // Returns the position after the last element (after the item delimiter).
    std::uint64_t walkDataSet(std::uint64_t pos, std::uint64_t end, const DicomEncoding& e, int depth, bool inItem) {
        while (pos < end) {
            const Header h = readHeader(pos, end, e);
            if (h.tag.group == kItemGroup) {
                if (inItem && h.tag.element == kItemDelimitation) return h.valueAt;
                throw Refusal{"an item or delimiter " + tagName(h.tag) + " at byte " + std::to_string(pos) +
                              " outside a sequence"};
            }
            if (h.length != kUndefinedLength) {
                const std::uint64_t next = valueEnd(h, end, inItem || depth > 0 ? "its item" : "the file");
                if (depth == 0 && h.tag.group == 0x0028) notePixelAttribute(h, e);
                if (h.vr == "SQ") walkSequence(h.valueAt, next, e, depth + 1, false);
                pos = next;
            } else if (h.tag == kPixelData) {
                pos = walkFragments(h.valueAt, end, e);
            } else if (h.vr.empty() || h.vr == "SQ") {
                pos = walkSequence(h.valueAt, end, e, depth + 1, true);
            } else if (h.vr == "UN") {
                // PS3.5 §6.2.2: an undefined-length UN is a sequence encoded in implicit VR little endian.
                pos = walkSequence(h.valueAt, end, DicomEncoding{false, false, false}, depth + 1, true);
            } else {
                throw Refusal{tagName(h.tag) + " (" + h.vr + ") at byte " + std::to_string(pos) +
                              " has undefined length, which only sequences and pixel data may have"};
            }
        }
        if (inItem) throw Refusal{"an item that ends at byte " + std::to_string(end) + " has no item delimiter"};
        return pos;
    }

    // Items up to `end` (defined length) or up to the sequence delimiter (`undefined`).
    std::uint64_t walkSequence(std::uint64_t pos, std::uint64_t end, const DicomEncoding& e, int depth,
                               bool undefined) {
        if (depth > kDicomMaxSequenceDepth)
            throw Refusal{"sequences nested deeper than " + std::to_string(kDicomMaxSequenceDepth) + " at byte " +
                          std::to_string(pos)};
        while (undefined || pos < end) {
            const Header h = readHeader(pos, end, e);
            if (h.tag == Tag{kItemGroup, kSequenceDelimitation}) return h.valueAt;
            if (h.tag != Tag{kItemGroup, kItem})
                throw Refusal{"a sequence holds " + tagName(h.tag) + " at byte " + std::to_string(pos) +
                              " where an item should be"};
            if (h.length == kUndefinedLength) {
                pos = walkDataSet(h.valueAt, end, e, depth, true);
            } else {
                const std::uint64_t next = valueEnd(h, end, "its sequence");
                walkDataSet(h.valueAt, next, e, depth, false);
                pos = next;
            }
        }
        return pos;
    }

    // Encapsulated pixel data (PS3.5 §A.4): defined-length fragments up to the sequence delimiter.
    std::uint64_t walkFragments(std::uint64_t pos, std::uint64_t end, const DicomEncoding& e) {
        for (;;) {
            const Header h = readHeader(pos, end, e);
            if (h.tag == Tag{kItemGroup, kSequenceDelimitation}) return h.valueAt;
            if (h.tag != Tag{kItemGroup, kItem} || h.length == kUndefinedLength)
                throw Refusal{"encapsulated pixel data holds " + tagName(h.tag) + " at byte " + std::to_string(pos) +
                              " where a fragment should be"};
            pos = valueEnd(h, end, "the file");
        }
    }

    std::istream& in_;
    std::uint64_t size_;
    std::vector<std::pair<std::uint16_t, std::uint32_t>> pixel_;  // Image Pixel attributes met, by element
};

void Walker::notePixelAttribute(const Header& h, const DicomEncoding& e) {
    if (!pixelAttributeName(h.tag.element)) return;
    unsigned char b[2];
    const bool one = h.length == 2 && read(h.valueAt, b, 2);
    pixel_.emplace_back(h.tag.element, one ? u16(b, e.bigEndian) : kNotOneUs);
}

}  // namespace

DicomStructure walkDicomStructure(std::istream& in, std::uint64_t size) { return Walker(in, size).walk(); }

}  // namespace volscope::io
