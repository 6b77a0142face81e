// The data element structure of a DICOM file (PS3.5 §7: elements, sequences, items, encapsulated pixel data and
// their delimiters), checked before GDCM reads the file. GDCM 3.0.21 as Debian builds it keeps its assertions: it
// aborts the process on a file meta group cut short, and it allocates an element's declared length before reading
// the value (1.4 GB for a 600-byte file); and it pads native pixel data that a truncated file cuts short, so that a
// damaged image reads as a whole one. Walking the headers first, without interpreting any value, lets volscope
// refuse such files with a message instead.
#pragma once

#include <cstdint>
#include <istream>
#include <optional>
#include <string>

namespace volscope::io {

// How a DICOM data set is encoded (PS3.5 §10.1 and Annex A).
struct DicomEncoding {
    bool explicitVr = true;
    bool bigEndian = false;
    bool deflated = false;  // 1.2.840.10008.1.2.1.99: the data set is a deflate stream, not walked
};

// What the walk found: whether there is file meta information (group 0002 after the preamble, or at the start), the
// data set's transfer syntax UID and encoding, and the first problem, if any, worded for "<file>: <problem>".
struct DicomStructure {
    bool hasPreamble = false;  // 128 bytes and "DICM"
    bool hasFileMeta = false;
    std::string transferSyntax;  // (0002,0010) without its padding; empty without file meta information
    DicomEncoding encoding;
    std::optional<std::string> problem;
};

// Sequences nested deeper than this are refused (real objects nest a handful; GDCM recurses once per level).
inline constexpr int kDicomMaxSequenceDepth = 64;

// Walks the `size` bytes of `in` from the start. Refused: a header or value that runs past the end of the file or
// of its item or sequence; an undefined length on an element that is not a sequence, UN or pixel data; a value
// representation that PS3.5 Table 6.2-1 does not list (explicit VR); an item or delimiter out of place; an item
// without its delimiter; a file meta group with a sequence or undefined length in it, or with nothing after it; and
// Image Pixel attributes GDCM cannot take: SamplesPerPixel not 1, 3 or 4, BitsAllocated not 1, 8, 12, 16, 32 or 64,
// BitsStored 0 or over BitsAllocated, HighBit not below BitsAllocated, PixelRepresentation or PlanarConfiguration not
// 0 or 1, any of them not one 16-bit value.
DicomStructure walkDicomStructure(std::istream& in, std::uint64_t size);

}  // namespace volscope::io
