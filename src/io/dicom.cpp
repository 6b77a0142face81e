// DICOM series and files through GDCM (see dicom.h for what is read and what is refused). GDCM parses the files,
// decodes the pixel data (every transfer syntax it supports) and interprets the geometry tags (gdcm::ImageHelper,
// gdcm::Image); this file groups files into series, orders slices along the normal and checks that they form one
// regular grid, which GDCM leaves to its callers.
#include "io/dicom.h"

#include <gdcmDataSet.h>
#include <gdcmImage.h>
#include <gdcmImageHelper.h>
#include <gdcmImageReader.h>
#include <gdcmMediaStorage.h>
#include <gdcmReader.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmTrace.h>
#include <gdcmUIDs.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <numbers>
#include <optional>

#include "io/child_process.h"
#include "io/dicom_structure.h"
#include "io/io_detail.h"

namespace volscope {

namespace fs = std::filesystem;

namespace {

using io::formatNumber;

const gdcm::Tag kPixelData(0x7fe0, 0x0010);
const gdcm::Tag kSeriesInstanceUid(0x0020, 0x000e);
const gdcm::Tag kSeriesDescription(0x0008, 0x103e);
const gdcm::Tag kModality(0x0008, 0x0060);
const gdcm::Tag kSopClassUid(0x0008, 0x0016);
const gdcm::Tag kImagePositionPatient(0x0020, 0x0032);
const gdcm::Tag kPerFrameFunctionalGroups(0x5200, 0x9230);
const gdcm::Tag kPlanePositionSequence(0x0020, 0x9113);
const gdcm::Tag kPixelValueTransformationSequence(0x0028, 0x9145);
const gdcm::Tag kRescaleIntercept(0x0028, 0x1052);
const gdcm::Tag kRescaleSlope(0x0028, 0x1053);
const gdcm::Tag kNumberOfFrames(0x0028, 0x0008);
const gdcm::Tag kDoseGridScaling(0x3004, 0x000e);

// Once per process: GDCM's diagnostics go to stderr by default, which would break volscope's one-line errors (the
// reasons reach the user through our messages instead). Rescale tags are applied for every modality, as 3D Slicer
// and ITK do, not only for those whose IOD lists them (GDCM's default leaves MR's out).
void setUpGdcm() {
    static std::once_flag once;
    std::call_once(once, [] {
        gdcm::Trace::SetDebug(false);
        gdcm::Trace::SetWarning(false);
        gdcm::Trace::SetError(false);
        gdcm::ImageHelper::SetForceRescaleInterceptSlope(true);
    });
}

std::string tagString(const gdcm::DataSet& ds, const gdcm::Tag& tag) {
    if (!ds.FindDataElement(tag)) return {};
    const gdcm::ByteValue* value = ds.GetDataElement(tag).GetByteValue();
    if (!value || value->GetLength() == 0) return {};
    std::string s(value->GetPointer(), value->GetLength());
    while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
    return std::string(io::trim(s));
}

// A decimal-string tag (DS) of `count` values separated by '\'.
std::optional<glm::dvec3> tagVector3(const gdcm::DataSet& ds, const gdcm::Tag& tag) {
    std::string s = tagString(ds, tag);
    if (s.empty()) return std::nullopt;
    std::replace(s.begin(), s.end(), '\\', ' ');
    const auto v = io::parseDoubles(s);
    if (!v || v->size() != 3) return std::nullopt;
    return glm::dvec3((*v)[0], (*v)[1], (*v)[2]);
}

std::string sopClassName(const gdcm::File& file) {
    gdcm::MediaStorage ms;
    ms.SetFromFile(file);
    if (ms.IsUndefined()) return "unknown SOP class";
    gdcm::UIDs uid;
    if (uid.SetFromUID(ms.GetString()) && uid.GetName()) return uid.GetName();
    return ms.GetString();
}

// What a file is, once its data element structure has been walked (dicom_structure.h) and before GDCM reads it.
// A file with the DICM prefix whose structure is broken is damaged; one without the prefix is taken for another
// kind of file (folders hold READMEs and thumbnails beside the images).
enum class DicomFile { NotDicom, WithoutPreamble, WithPreamble };

DicomFile checkStructure(const fs::path& path, std::string* why = nullptr) {
    std::ifstream in(path, std::ios::binary);
    std::error_code ec;
    const std::uint64_t size = fs::file_size(path, ec);
    if (!in || ec) throw FileError(path, "cannot open the file");
    const io::DicomStructure s = io::walkDicomStructure(in, size);
    if (!s.problem) return s.hasPreamble ? DicomFile::WithPreamble : DicomFile::WithoutPreamble;
    if (s.hasPreamble) throw DamagedFile(path, *s.problem);
    if (why) *why = *s.problem;
    return DicomFile::NotDicom;
}

// Millimetres in messages, rounded to 0.1 um so that positions written with a few decimals read cleanly.
std::string mm(double v) { return formatNumber(std::round(v * 1e4) / 1e4); }

std::string vecString(const glm::dvec3& v) {
    return "(" + formatNumber(v.x) + ", " + formatNumber(v.y) + ", " + formatNumber(v.z) + ")";
}

// What a series scan keeps of one file's header (read up to the pixel data).
struct Header {
    fs::path file;
    std::string seriesUid, description, modality, sopClass;
    unsigned columns = 0, rows = 0, frames = 1;
    std::optional<glm::dvec3> position;  // ImagePositionPatient of a single-frame image
    glm::dvec3 row{1, 0, 0}, column{0, 1, 0};
    glm::dvec3 spacing{1, 1, 1};  // GDCM's: x between columns, y between rows, z its slice spacing guess
    double slope = 1.0, intercept = 0.0;
    gdcm::PixelFormat format;
};

Header readHeader(const gdcm::File& file, const fs::path& path) {
    const gdcm::DataSet& ds = file.GetDataSet();
    Header h;
    h.file = path;
    h.seriesUid = tagString(ds, kSeriesInstanceUid);
    h.description = tagString(ds, kSeriesDescription);
    h.modality = tagString(ds, kModality);
    h.sopClass = sopClassName(file);
    gdcm::MediaStorage ms;
    ms.SetFromFile(file);
    // GDCM 3.0.21 asserts (aborts) in ImageHelper::GetSpacingValue on an RT Dose without NumberOfFrames
    // (pydicom's rtdose_1frame.dcm), so such a file is refused before GDCM looks at its geometry.
    const bool dose = ms == gdcm::MediaStorage::RTDoseStorage;
    if (dose && !ds.FindDataElement(kNumberOfFrames))
        throw FileError(path, "RT Dose without NumberOfFrames: GDCM cannot read its geometry");
    const std::vector<unsigned> dims = gdcm::ImageHelper::GetDimensionsValue(file);
    if (dims.size() >= 2) {
        h.columns = dims[0];
        h.rows = dims[1];
    }
    if (dims.size() >= 3) h.frames = std::max(1u, dims[2]);
    if (h.frames == 1) h.position = tagVector3(ds, kImagePositionPatient);
    const std::vector<double> cosines = gdcm::ImageHelper::GetDirectionCosinesValue(file);
    if (cosines.size() == 6) {
        h.row = {cosines[0], cosines[1], cosines[2]};
        h.column = {cosines[3], cosines[4], cosines[5]};
    }
    const std::vector<double> spacing = gdcm::ImageHelper::GetSpacingValue(file);
    for (std::size_t a = 0; a < 3 && a < spacing.size(); ++a) h.spacing[static_cast<int>(a)] = spacing[a];
    const std::vector<double> rescale = gdcm::ImageHelper::GetRescaleInterceptSlopeValue(file);
    if (rescale.size() == 2) {
        h.intercept = rescale[0];
        h.slope = rescale[1];
    }
    // RT Dose scales its stored integers to Gy by DoseGridScaling; GDCM 3.0 leaves the slope at 1.
    if (const std::string scaling = tagString(ds, kDoseGridScaling); dose && !scaling.empty() && h.slope == 1.0 &&
                                                                   h.intercept == 0.0)
        if (const auto v = io::parseDouble(scaling); v && *v > 0) h.slope = *v;
    h.format = gdcm::ImageHelper::GetPixelFormatValue(file);
    return h;
}

bool isImage(const Header& h) { return h.rows > 0 && h.columns > 0; }

// The headers of the DICOM files directly in `dir`, in name order; `dicomFiles` counts DICOM files, images or not.
std::vector<Header> scanDirectory(const fs::path& dir, int& dicomFiles) {
    std::vector<fs::path> paths;
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        std::error_code typeEc;
        if (it->is_regular_file(typeEc)) paths.push_back(it->path());
    }
    if (ec) throw FileError(dir, "cannot list the folder: " + ec.message());
    std::sort(paths.begin(), paths.end());

    std::vector<Header> headers;
    dicomFiles = 0;
    for (const fs::path& path : paths) {
        const DicomFile kind = checkStructure(path);
        if (kind == DicomFile::NotDicom) continue;
        const bool preamble = kind == DicomFile::WithPreamble;
        gdcm::Reader reader;
        reader.SetFileName(path.c_str());
        if (!reader.ReadUpToTag(kPixelData)) {
            if (preamble) throw DamagedFile(path, "DICOM header cannot be parsed (truncated or damaged file)");
            continue;  // not DICOM: folders hold READMEs, thumbnails, ...
        }
        const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
        // Without the preamble, GDCM may make sense of other binary files; such a file counts only when it has the
        // tags every DICOM object has.
        if (!preamble && !ds.FindDataElement(kSopClassUid) && !ds.FindDataElement(kModality)) continue;
        ++dicomFiles;
        Header h = readHeader(reader.GetFile(), path);
        if (isImage(h)) headers.push_back(std::move(h));
    }
    return headers;
}

std::vector<DicomSeriesInfo> groupSeries(const std::vector<Header>& headers) {
    std::map<std::string, DicomSeriesInfo> byUid;
    for (const Header& h : headers) {
        DicomSeriesInfo& s = byUid[h.seriesUid];
        if (s.files.empty()) {
            s.uid = h.seriesUid;
            s.description = h.description;
            s.modality = h.modality;
            s.rows = static_cast<int>(h.rows);
            s.columns = static_cast<int>(h.columns);
        }
        s.sliceCount += static_cast<int>(h.frames);
        s.files.push_back(h.file);
    }
    std::vector<DicomSeriesInfo> out;
    for (auto& [uid, s] : byUid) out.push_back(std::move(s));
    std::stable_sort(out.begin(), out.end(),
                     [](const DicomSeriesInfo& a, const DicomSeriesInfo& b) { return a.sliceCount > b.sliceCount; });
    return out;
}

// ---------------------------------------------------------------------------------------------------------------
// Slice order and spacing

struct Plane {
    std::string name;  // a file name or "frame N"
    glm::dvec3 position;
};

struct Stack {
    std::vector<std::size_t> order;  // planes in increasing position along the normal
    double spacing = 0.0;            // between consecutive planes, mm (0 for a single plane)
    // Gantry tilt: the in-plane offset of each plane (in sorted order) from the first, in pixels along the row and
    // column directions; empty for an untilted stack.
    std::vector<glm::dvec2> tiltShift;
    double tiltDegrees = 0.0;
};

// In-plane drift of slice positions allowed before a series counts as tilted: 1e-3 of the distance along the normal
// (0.057 degrees) plus 5 um for positions written with three decimals.
constexpr double kTiltSlope = 1e-3;
constexpr double kPositionRoundingMm = 5e-3;

Stack stackPlanes(const fs::path& where, const std::vector<Plane>& planes, const glm::dmat3& direction,
                  const glm::dvec2& pixelSpacing) {
    const glm::dvec3 rowDirection = direction[0], columnDirection = direction[1], normal = direction[2];
    Stack stack;
    stack.order.resize(planes.size());
    for (std::size_t i = 0; i < planes.size(); ++i) stack.order[i] = i;
    if (planes.size() < 2) return stack;
    std::vector<double> along(planes.size());
    for (std::size_t i = 0; i < planes.size(); ++i) along[i] = glm::dot(planes[i].position, normal);
    std::stable_sort(stack.order.begin(), stack.order.end(),
                     [&](std::size_t a, std::size_t b) { return along[a] < along[b]; });

    std::vector<double> gaps;
    for (std::size_t i = 1; i < stack.order.size(); ++i) gaps.push_back(along[stack.order[i]] - along[stack.order[i - 1]]);
    std::vector<double> sorted = gaps;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    const double median = sorted[sorted.size() / 2];
    const auto name = [&](std::size_t sorted) { return planes[stack.order[sorted]].name; };

    for (std::size_t i = 0; i < gaps.size(); ++i)
        if (gaps[i] <= kPositionRoundingMm)
            throw DamagedFile(where, name(i) + " and " + name(i + 1) + " are at the same position " +
                                         vecString(planes[stack.order[i]].position) +
                                         " (several images per position, e.g. echoes or phases, are not one volume)");
    for (std::size_t i = 0; i < gaps.size(); ++i) {
        const double ratio = gaps[i] / median;
        const double whole = std::round(ratio);
        if (whole >= 2 && std::abs(ratio - whole) <= kDicomSpacingTolerance * whole) {
            const int missing = static_cast<int>(whole) - 1;
            throw DamagedFile(where, "missing slice" + std::string(missing > 1 ? "s" : "") + ": " +
                                         mm(gaps[i]) + " mm between " + name(i) + " and " + name(i + 1) +
                                         " where the other slices are " + mm(median) + " mm apart (" +
                                         std::to_string(missing) + " slice" + (missing > 1 ? "s" : "") + " missing)");
        }
    }
    for (std::size_t i = 0; i < gaps.size(); ++i)
        if (std::abs(gaps[i] - median) > kDicomSpacingTolerance * median)
            throw DamagedFile(where, "non-uniform slice spacing: " + mm(gaps[i]) + " mm between " + name(i) +
                                         " and " + name(i + 1) + ", " + mm(median) +
                                         " mm between most slices (volscope allows 1%)");

    // Gantry tilt: a tilted CT series steps sideways as well as along the normal. A straight sideways drift (the
    // table moved along a tilted gantry) is kept as per-plane in-plane shifts for resampleTilt(); anything else is
    // not one volume.
    const glm::dvec3 first = planes[stack.order.front()].position;
    const glm::dvec3 lastOffset = planes[stack.order.back()].position - first;
    const double lastDistance = glm::dot(lastOffset, normal);
    const glm::dvec3 drift = (lastOffset - lastDistance * normal) / lastDistance;  // sideways mm per mm along
    bool tilted = false;
    for (std::size_t i = 1; i < stack.order.size(); ++i) {
        const glm::dvec3 offset = planes[stack.order[i]].position - first;
        const double distance = glm::dot(offset, normal);
        const glm::dvec3 sideways = offset - distance * normal;
        if (glm::length(sideways) > kTiltSlope * std::abs(distance) + kPositionRoundingMm) tilted = true;
        const double offLine = glm::length(sideways - drift * distance);
        if (offLine > kTiltSlope * std::abs(distance) + kPositionRoundingMm)
            throw DamagedFile(where, "slice positions do not lie on a straight line: " + name(i) + " is " +
                                         mm(offLine) + " mm off the line through " + name(0) + " and " +
                                         name(stack.order.size() - 1));
    }
    if (tilted) {
        stack.tiltDegrees = std::atan(glm::length(drift)) * 180.0 / std::numbers::pi;
        for (std::size_t i = 0; i < stack.order.size(); ++i) {
            const glm::dvec3 offset = planes[stack.order[i]].position - first;
            const glm::dvec3 sideways = offset - glm::dot(offset, normal) * normal;
            stack.tiltShift.push_back({glm::dot(sideways, rowDirection) / pixelSpacing.x,
                                       glm::dot(sideways, columnDirection) / pixelSpacing.y});
        }
    }
    // The mean of the gaps: positions are written to a few decimals, so this is the best estimate of the grid.
    stack.spacing = (along[stack.order.back()] - along[stack.order.front()]) / static_cast<double>(gaps.size());
    return stack;
}

// ---------------------------------------------------------------------------------------------------------------
// Pixels

enum class Target { UInt8, Int16, UInt16, Float32 };

Target targetFor(const fs::path& path, const gdcm::PixelFormat& format) {
    if (format.GetSamplesPerPixel() != 1)
        throw FileError(path, "colour image (" + std::to_string(format.GetSamplesPerPixel()) +
                                  " samples per pixel); volscope reads greyscale volumes only");
    switch (format.GetScalarType()) {
        case gdcm::PixelFormat::UINT8: return Target::UInt8;
        case gdcm::PixelFormat::INT8: return Target::Int16;
        case gdcm::PixelFormat::UINT16: return Target::UInt16;
        case gdcm::PixelFormat::INT16: return Target::Int16;
        case gdcm::PixelFormat::UINT32:
        case gdcm::PixelFormat::INT32:
        case gdcm::PixelFormat::FLOAT32:
        case gdcm::PixelFormat::FLOAT64: return Target::Float32;
        default: break;
    }
    throw FileError(path, "pixel format " + std::string(format.GetScalarTypeAsString()) + " (" +
                              std::to_string(format.GetBitsAllocated()) +
                              " bits allocated) is not supported; volscope reads 8, 12 and 16-bit, 32-bit and float "
                              "greyscale data");
}

ScalarType scalarTypeOf(Target target) {
    switch (target) {
        case Target::UInt8: return ScalarType::UInt8;
        case Target::Int16: return ScalarType::Int16;
        case Target::UInt16: return ScalarType::UInt16;
        case Target::Float32: return ScalarType::Float32;
    }
    return ScalarType::Float32;
}

VoxelStorage allocate(Target target, std::size_t count) {
    switch (target) {
        case Target::UInt8: return std::vector<std::uint8_t>(count);
        case Target::Int16: return std::vector<std::int16_t>(count);
        case Target::UInt16: return std::vector<std::uint16_t>(count);
        case Target::Float32: return std::vector<float>(count);
    }
    return {};
}

template <class S>
S load(const char* p) {
    S v;
    std::memcpy(&v, p, sizeof v);
    return v;
}

double storedValue(const char* buffer, std::size_t i, gdcm::PixelFormat::ScalarType type) {
    switch (type) {
        case gdcm::PixelFormat::UINT8: return load<std::uint8_t>(buffer + i);
        case gdcm::PixelFormat::INT8: return load<std::int8_t>(buffer + i);
        case gdcm::PixelFormat::UINT16: return load<std::uint16_t>(buffer + 2 * i);
        case gdcm::PixelFormat::INT16: return load<std::int16_t>(buffer + 2 * i);
        case gdcm::PixelFormat::UINT32: return load<std::uint32_t>(buffer + 4 * i);
        case gdcm::PixelFormat::INT32: return load<std::int32_t>(buffer + 4 * i);
        case gdcm::PixelFormat::FLOAT32: return load<float>(buffer + 4 * i);
        case gdcm::PixelFormat::FLOAT64: return load<double>(buffer + 8 * i);
        default: return 0.0;
    }
}

// Copies `count` decoded pixels into `out` from voxel `offset` on, applying slope/intercept when `rescale` (a
// float32 volume of slices with different rescales); integer types are copied as stored.
void copyPixels(const fs::path& path, const char* buffer, std::size_t count, gdcm::PixelFormat::ScalarType type,
                VoxelStorage& out, std::size_t offset, const ValueMapping* rescale) {
    std::visit(
        [&](auto& voxels) {
            using T = typename std::decay_t<decltype(voxels)>::value_type;
            for (std::size_t i = 0; i < count; ++i) {
                double v = storedValue(buffer, i, type);
                if (rescale) v = rescale->apply(v);
                if constexpr (std::is_same_v<T, float>) {
                    const float f = static_cast<float>(v);
                    const bool integer = type == gdcm::PixelFormat::UINT32 || type == gdcm::PixelFormat::INT32;
                    if ((integer && !rescale && static_cast<double>(f) != v) ||
                        (std::isfinite(v) && std::abs(v) > std::numeric_limits<float>::max()))
                        throw DamagedFile(path, "pixel " + std::to_string(i) + " holds " + formatNumber(v) +
                                                    ", which float32 cannot hold (volscope keeps 32-bit and float64 "
                                                    "DICOM data as float32 only when it fits)");
                    voxels[offset + i] = f;
                } else {
                    voxels[offset + i] = static_cast<T>(v);
                }
            }
        },
        out);
}

// The decoded pixel data of one file (every frame), checked against the dimensions the caller expects.
std::vector<char> decodePixels(const fs::path& path, const gdcm::Image& image, unsigned columns, unsigned rows,
                               unsigned frames) {
    const unsigned gotFrames = image.GetNumberOfDimensions() >= 3 ? image.GetDimension(2) : 1;
    if (image.GetColumns() != columns || image.GetRows() != rows || gotFrames != frames)
        throw DamagedFile(path, "pixel data is " + std::to_string(image.GetColumns()) + " x " +
                                    std::to_string(image.GetRows()) + " x " + std::to_string(gotFrames) +
                                    ", the header says " + std::to_string(columns) + " x " + std::to_string(rows) +
                                    " x " + std::to_string(frames));
    const std::size_t expected = std::size_t{columns} * rows * frames * image.GetPixelFormat().GetPixelSize();
    if (image.GetBufferLength() != expected)
        throw DamagedFile(path, "pixel data decodes to " + std::to_string(image.GetBufferLength()) + " bytes, expected " +
                                    std::to_string(expected));
    // Native pixel data shorter than the image: GDCM would copy the image's size from it regardless (reading past
    // the element's buffer), so it is refused here.
    if (const gdcm::ByteValue* native = image.GetDataElement().GetByteValue(); native && native->GetLength() < expected)
        throw DamagedFile(path, "pixel data is truncated: expected " + std::to_string(expected) + " bytes for " +
                                    std::to_string(columns) + " x " + std::to_string(rows) + " x " +
                                    std::to_string(frames) + ", found " + std::to_string(native->GetLength()));
    std::vector<char> buffer(expected);
    if (!image.GetBuffer(buffer.data())) {
        const char* ts = gdcm::TransferSyntax::GetTSString(image.GetTransferSyntax());
        throw DamagedFile(path, std::string("pixel data cannot be decoded (truncated, damaged, or a transfer syntax "
                                            "GDCM cannot decode: ") +
                                    (ts ? ts : "unknown") + ")");
    }
    // GDCM 3.0 byte-swaps big-endian pixel data as 16-bit words whatever the pixel size, which leaves the two
    // halves of a 32-bit value in big-endian order (pydicom's rtdose_expb.dcm); put the words back in place.
    const std::size_t size = image.GetPixelFormat().GetPixelSize();
    if (image.GetTransferSyntax() == gdcm::TransferSyntax::ExplicitVRBigEndian && size > 2)
        for (std::size_t at = 0; at + size <= buffer.size(); at += size)
            for (std::size_t a = 0, b = size - 2; a < b; a += 2, b -= 2) {
                std::swap(buffer[at + a], buffer[at + b]);
                std::swap(buffer[at + a + 1], buffer[at + b + 1]);
            }
    return buffer;
}

// Reads a file's image with GDCM after its header has been read and checked; its failure is damage.
void readImage(const fs::path& path, gdcm::ImageReader& reader) {
    reader.SetFileName(path.c_str());
    if (!reader.Read()) throw DamagedFile(path, "image cannot be read (truncated or damaged pixel data)");
}

glm::dvec3 unit(const fs::path& path, const glm::dvec3& v, std::string_view what) {
    const double length = glm::length(v);
    if (!(length > 0.5 && length < 2.0))  // direction cosines; tolerate sloppy scaling but not nonsense
        throw DamagedFile(path, "ImageOrientationPatient " + std::string(what) + " direction " + vecString(v) +
                                    " is not a unit vector");
    return v / length;
}

// Resamples a gantry-tilted stack onto a grid whose third axis is the slice normal, as 3D Slicer's acquisition
// geometry regularisation does. Each plane already lies at its right distance along the normal, so output plane k is
// input plane k shifted in-plane by -tiltShift[k] (bilinear, within the plane only). The grid grows to cover every
// plane; voxels that no plane covers get the lowest stored value (air, for CT). Integer types round to nearest.
void resampleTilt(VolumeGeometry& geometry, VoxelStorage& voxels, const Stack& stack) {
    glm::dvec2 lo(0.0), hi(0.0);
    for (const glm::dvec2& s : stack.tiltShift) lo = glm::min(lo, s), hi = glm::max(hi, s);
    const glm::ivec2 first(static_cast<int>(std::floor(lo.x + 1e-6)), static_cast<int>(std::floor(lo.y + 1e-6)));
    const glm::ivec2 last(static_cast<int>(std::ceil(hi.x - 1e-6)), static_cast<int>(std::ceil(hi.y - 1e-6)));
    const int nx = geometry.dims.x, ny = geometry.dims.y, nz = geometry.dims.z;
    const int outX = nx + last.x - first.x, outY = ny + last.y - first.y;

    std::visit(
        [&](auto& in) {
            using T = typename std::decay_t<decltype(in)>::value_type;
            const T padding = in.empty() ? T{} : *std::min_element(in.begin(), in.end());
            std::decay_t<decltype(in)> out(std::size_t{static_cast<std::size_t>(outX)} * outY * nz, padding);
            for (int k = 0; k < nz; ++k) {
                const T* plane = in.data() + std::size_t{static_cast<std::size_t>(nx)} * ny * k;
                const glm::dvec2 shift = stack.tiltShift[static_cast<std::size_t>(k)];
                const auto at = [&](int i, int j) {
                    return static_cast<double>(plane[std::size_t{static_cast<std::size_t>(std::clamp(j, 0, ny - 1))} * nx +
                                                     std::clamp(i, 0, nx - 1)]);
                };
                for (int j = 0; j < outY; ++j)
                    for (int i = 0; i < outX; ++i) {
                        // This output voxel in plane k's own pixel coordinates.
                        const double u = first.x + i - shift.x, v = first.y + j - shift.y;
                        if (u < -0.5 || v < -0.5 || u > nx - 0.5 || v > ny - 0.5) continue;
                        const int i0 = static_cast<int>(std::floor(u)), j0 = static_cast<int>(std::floor(v));
                        const double fu = u - i0, fv = v - j0;
                        const double value = (1 - fv) * ((1 - fu) * at(i0, j0) + fu * at(i0 + 1, j0)) +
                                             fv * ((1 - fu) * at(i0, j0 + 1) + fu * at(i0 + 1, j0 + 1));
                        T& o = out[(std::size_t{static_cast<std::size_t>(k)} * outY + j) * outX + i];
                        if constexpr (std::is_integral_v<T>) o = static_cast<T>(std::lround(value));
                        else o = static_cast<T>(value);
                    }
            }
            in = std::move(out);
        },
        voxels);
    geometry.origin += geometry.direction[0] * (first.x * geometry.spacing.x) +
                       geometry.direction[1] * (first.y * geometry.spacing.y);
    geometry.dims = {outX, outY, nz};
}

std::string tiltNote(const Stack& stack) {
    return "gantry tilt of " + formatNumber(std::round(stack.tiltDegrees * 100.0) / 100.0) +
           " degrees resampled onto a grid along the slice normal";
}

// Orthonormal (row, column, normal) from ImageOrientationPatient.
glm::dmat3 orientation(const fs::path& path, const glm::dvec3& row, const glm::dvec3& column) {
    const glm::dvec3 r = unit(path, row, "row");
    const glm::dvec3 c = unit(path, column, "column");
    if (std::abs(glm::dot(r, c)) > 1e-4)  // validateGeometry()'s tolerance
        throw DamagedFile(path, "ImageOrientationPatient row " + vecString(r) + " and column " + vecString(c) +
                                    " are not perpendicular");
    return glm::dmat3(r, c, glm::normalize(glm::cross(r, c)));
}

// The item of a per-frame functional group sequence's nested sequence `tag`, frame f (1-based), or null.
const gdcm::DataSet* frameGroupItem(const gdcm::DataSet& ds, unsigned f, const gdcm::Tag& tag) {
    if (!ds.FindDataElement(kPerFrameFunctionalGroups)) return nullptr;
    const gdcm::SmartPointer<gdcm::SequenceOfItems> groups =
        ds.GetDataElement(kPerFrameFunctionalGroups).GetValueAsSQ();
    if (!groups || f > groups->GetNumberOfItems()) return nullptr;
    const gdcm::DataSet& group = groups->GetItem(f).GetNestedDataSet();
    if (!group.FindDataElement(tag)) return nullptr;
    const gdcm::SmartPointer<gdcm::SequenceOfItems> items = group.GetDataElement(tag).GetValueAsSQ();
    if (!items || items->GetNumberOfItems() < 1) return nullptr;
    return &items->GetItem(1).GetNestedDataSet();
}

// The per-frame RescaleSlope/RescaleIntercept of an enhanced multi-frame object (Pixel Value Transformation in the
// per-frame functional groups), when every frame has its own; otherwise the shared one GDCM reads applies.
std::optional<std::vector<ValueMapping>> frameRescales(const fs::path& path, const gdcm::DataSet& ds, unsigned frames) {
    std::vector<ValueMapping> rescales;
    for (unsigned f = 1; f <= frames; ++f) {
        const gdcm::DataSet* item = frameGroupItem(ds, f, kPixelValueTransformationSequence);
        if (!item) return std::nullopt;
        const auto slope = io::parseDouble(tagString(*item, kRescaleSlope));
        const auto intercept = io::parseDouble(tagString(*item, kRescaleIntercept));
        if (!slope || !intercept || !std::isfinite(*slope) || !std::isfinite(*intercept) || *slope == 0.0)
            throw DamagedFile(path, "frame " + std::to_string(f) + " has an unreadable or zero RescaleSlope/"
                                    "RescaleIntercept in its Pixel Value Transformation");
        rescales.push_back({*slope, *intercept});
    }
    return rescales;
}

// The per-frame ImagePositionPatient of an enhanced multi-frame object, when every frame has one.
std::optional<std::vector<glm::dvec3>> framePositions(const gdcm::DataSet& ds, unsigned frames) {
    std::vector<glm::dvec3> positions;
    for (unsigned f = 1; f <= frames; ++f) {
        const gdcm::DataSet* item = frameGroupItem(ds, f, kPlanePositionSequence);
        const auto p = item ? tagVector3(*item, kImagePositionPatient) : std::nullopt;
        if (!p) return std::nullopt;
        positions.push_back(*p);
    }
    return positions;
}

// One file: a multi-frame object or a single image (a one-slice volume).
Volume readFile(const fs::path& path, const ReadOptions& options) {
    Header h;
    {
        std::string why;
        const DicomFile kind = checkStructure(path, &why);
        if (kind == DicomFile::NotDicom) throw NotMyFormat(path, "not a DICOM file (" + why + ")");
        const bool preamble = kind == DicomFile::WithPreamble;
        gdcm::Reader plain;
        plain.SetFileName(path.c_str());
        if (!plain.Read()) {
            if (preamble) throw DamagedFile(path, "DICOM file cannot be parsed (truncated or damaged)");
            throw NotMyFormat(path, "not a DICOM file");
        }
        h = readHeader(plain.GetFile(), path);
        if (!isImage(h) || !plain.GetFile().GetDataSet().FindDataElement(kPixelData))
            throw FileError(path, "not an image (" + h.sopClass + " has no pixel data); volscope reads DICOM images only");
    }
    gdcm::ImageReader reader;
    readImage(path, reader);
    const gdcm::File& file = reader.GetFile();
    const gdcm::Image& image = reader.GetImage();
    const unsigned frames = image.GetNumberOfDimensions() >= 3 ? std::max(1u, image.GetDimension(2)) : 1;
    const gdcm::PixelFormat format = image.GetPixelFormat();
    const Target target = targetFor(path, format);

    const double* cosines = image.GetDirectionCosines();
    VolumeGeometry geometry;
    geometry.dims = {static_cast<int>(image.GetColumns()), static_cast<int>(image.GetRows()), static_cast<int>(frames)};
    geometry.direction = orientation(path, {cosines[0], cosines[1], cosines[2]}, {cosines[3], cosines[4], cosines[5]});
    geometry.spacing = {image.GetSpacing(0), image.GetSpacing(1), image.GetSpacing(2)};
    geometry.origin = {image.GetOrigin(0), image.GetOrigin(1), image.GetOrigin(2)};

    std::vector<std::size_t> order(frames);
    for (unsigned f = 0; f < frames; ++f) order[f] = f;
    Stack stack;
    if (frames > 1) {
        if (const auto positions = framePositions(file.GetDataSet(), frames)) {
            std::vector<Plane> planes;
            for (unsigned f = 0; f < frames; ++f) planes.push_back({"frame " + std::to_string(f + 1), (*positions)[f]});
            stack = stackPlanes(path, planes, geometry.direction, {geometry.spacing.x, geometry.spacing.y});
            order = stack.order;
            geometry.spacing.z = stack.spacing;
            geometry.origin = (*positions)[order.front()];
        }
        // Otherwise GDCM's geometry: the first frame's origin and its spacing between frames (e.g. RT Dose's
        // GridFrameOffsetVector), frames in stored order.
    }
    io::checkGeometry(path, geometry, scalarTypeOf(target));

    // Frames with rescales of their own become float32 in data units, as a series of differently rescaled slices does.
    ValueMapping mapping{h.slope, h.intercept};
    std::optional<std::vector<ValueMapping>> rescales = frameRescales(path, file.GetDataSet(), frames);
    if (rescales && std::all_of(rescales->begin(), rescales->end(), [&](const ValueMapping& m) {
            return m.slope == rescales->front().slope && m.intercept == rescales->front().intercept;
        })) {
        mapping = rescales->front();
        rescales.reset();
    }
    const std::vector<char> buffer = decodePixels(path, image, image.GetColumns(), image.GetRows(), frames);
    const std::size_t frameVoxels = std::size_t{image.GetColumns()} * image.GetRows();
    VoxelStorage voxels = allocate(rescales ? Target::Float32 : target, frameVoxels * frames);
    for (std::size_t k = 0; k < order.size(); ++k)
        copyPixels(path, buffer.data() + order[k] * frameVoxels * format.GetPixelSize(), frameVoxels,
                   format.GetScalarType(), voxels, k * frameVoxels, rescales ? &(*rescales)[order[k]] : nullptr);
    if (rescales) mapping = ValueMapping{};
    if (!stack.tiltShift.empty()) resampleTilt(geometry, voxels, stack);
    Volume v = io::finishVolume(path, geometry, std::move(voxels), mapping, options);
    v.modality = h.modality;
    v.description = h.description;
    if (!stack.tiltShift.empty()) v.notes.push_back(tiltNote(stack));
    return v;
}

// A series of single-frame files.
Volume readSeries(const fs::path& dir, const std::vector<Header>& headers, const ReadOptions& options) {
    const Header& first = headers.front();
    const auto differ = [](const glm::dvec3& a, const glm::dvec3& b, double tolerance) {
        return glm::length(a - b) > tolerance;
    };
    for (const Header& h : headers) {
        const std::string pair = first.file.filename().string() + " and " + h.file.filename().string();
        if (h.frames != 1)
            throw DamagedFile(dir, h.file.filename().string() + " is a multi-frame object inside a series of " +
                                       std::to_string(headers.size()) + " files; volscope reads one or the other");
        if (h.rows != first.rows || h.columns != first.columns)
            throw DamagedFile(dir, "mixed image sizes: " + pair + " are " + std::to_string(first.columns) + " x " +
                                       std::to_string(first.rows) + " and " + std::to_string(h.columns) + " x " +
                                       std::to_string(h.rows));
        if (differ(h.row, first.row, 1e-4) || differ(h.column, first.column, 1e-4))
            throw DamagedFile(dir, "mixed orientations (ImageOrientationPatient) in " + pair);
        if (std::abs(h.spacing.x - first.spacing.x) > 1e-4 * first.spacing.x ||
            std::abs(h.spacing.y - first.spacing.y) > 1e-4 * first.spacing.y)
            throw DamagedFile(dir, "mixed pixel spacings in " + pair);
        if (!(h.format == first.format))
            throw DamagedFile(dir, "mixed pixel formats in " + pair + " (bits allocated, stored or signedness)");
        if (!h.position && headers.size() > 1)
            throw DamagedFile(h.file, "no ImagePositionPatient, so its place in the series is unknown");
    }
    const Target sharedTarget = targetFor(first.file, first.format);

    VolumeGeometry geometry;
    geometry.direction = orientation(first.file, first.row, first.column);
    std::vector<Plane> planes;
    for (const Header& h : headers) planes.push_back({h.file.filename().string(), h.position.value_or(glm::dvec3(0))});
    const Stack stack = stackPlanes(dir, planes, geometry.direction, glm::dvec2(first.spacing));
    geometry.dims = {static_cast<int>(first.columns), static_cast<int>(first.rows), static_cast<int>(headers.size())};
    geometry.spacing = {first.spacing.x, first.spacing.y, headers.size() > 1 ? stack.spacing : first.spacing.z};
    geometry.origin = planes[stack.order.front()].position;

    // One rescale for the whole series keeps the stored type; slices with different rescales (some PET and
    // scanners that rescale per slice) are converted to float32 in data units, as ITK does.
    bool sameRescale = true;
    for (const Header& h : headers) sameRescale = sameRescale && h.slope == first.slope && h.intercept == first.intercept;
    const Target target = sameRescale ? sharedTarget : Target::Float32;
    io::checkGeometry(dir, geometry, scalarTypeOf(target));
    const std::size_t sliceVoxels = std::size_t{first.columns} * first.rows;
    VoxelStorage voxels;
    try {
        voxels = allocate(target, sliceVoxels * headers.size());
    } catch (const std::bad_alloc&) {
        throw FileError(dir, "not enough memory for " + std::to_string(sliceVoxels * headers.size()) + " voxels");
    }
    // Slices are read and decoded on all cores, a batch at a time; between batches the progress is told on this
    // thread, and a failure is reported for the first broken slice in stack order, as a serial read would.
    const std::size_t slices = stack.order.size();
    constexpr std::size_t kBatch = 32;  // slices between progress reports: a few per second at 512x512
    std::vector<std::exception_ptr> failures(slices);
    const auto readSlice = [&](std::size_t k) {
        const Header& h = headers[stack.order[k]];
        gdcm::ImageReader reader;
        readImage(h.file, reader);
        const gdcm::Image& image = reader.GetImage();
        if (!(image.GetPixelFormat() == first.format))
            throw DamagedFile(h.file, "pixel data format differs from its header's");
        const std::vector<char> buffer = decodePixels(h.file, image, first.columns, first.rows, 1);
        const ValueMapping rescale{h.slope, h.intercept};
        copyPixels(h.file, buffer.data(), sliceVoxels, image.GetPixelFormat().GetScalarType(), voxels,
                   k * sliceVoxels, sameRescale ? nullptr : &rescale);
    };
    for (std::size_t batch = 0; batch < slices; batch += kBatch) {
        const std::size_t end = std::min(slices, batch + kBatch);
        tbb::parallel_for(tbb::blocked_range<std::size_t>(batch, end, 1),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                              for (std::size_t k = r.begin(); k != r.end(); ++k) {
                                  try {
                                      readSlice(k);
                                  } catch (...) {
                                      failures[k] = std::current_exception();
                                  }
                              }
                          });
        for (std::size_t k = batch; k < end; ++k)
            if (failures[k]) std::rethrow_exception(failures[k]);
        if (options.progress) options.progress(double(end) / double(slices));
    }
    if (!stack.tiltShift.empty()) resampleTilt(geometry, voxels, stack);
    const ValueMapping mapping = sameRescale ? ValueMapping{first.slope, first.intercept} : ValueMapping{};
    Volume v = io::finishVolume(dir, geometry, std::move(voxels), mapping, options);
    v.modality = first.modality;
    v.description = first.description;
    if (!stack.tiltShift.empty()) v.notes.push_back(tiltNote(stack));
    return v;
}

Volume readDirectory(const fs::path& dir, const ReadOptions& options) {
    int dicomFiles = 0;
    const std::vector<Header> headers = scanDirectory(dir, dicomFiles);
    if (headers.empty())
        throw FileError(dir, dicomFiles == 0 ? "no DICOM image files"
                                             : "no DICOM image files (" + std::to_string(dicomFiles) +
                                                   " DICOM files, none of them an image)");
    const std::vector<DicomSeriesInfo> series = groupSeries(headers);
    const DicomSeriesInfo* chosen = &series.front();
    if (!options.dicomSeries.empty()) {
        chosen = nullptr;
        std::string uids;
        for (const DicomSeriesInfo& s : series) {
            if (s.uid == options.dicomSeries) chosen = &s;
            uids += (uids.empty() ? "" : ", ") + s.uid;
        }
        if (!chosen)
            throw FileError(dir, "no series with SeriesInstanceUID " + options.dicomSeries + " (the folder holds " +
                                     uids + ")");
    }
    std::vector<Header> members;
    for (const Header& h : headers)
        if (h.seriesUid == chosen->uid) members.push_back(h);
    if (members.size() == 1 && members.front().frames > 1) return readFile(members.front().file, options);
    return readSeries(dir, members, options);
}

class DicomReader final : public VolumeReader {
public:
    std::string_view name() const override { return "DICOM"; }
    bool claims(const fs::path& path, std::span<const std::byte> head) const override {
        if (head.size() >= 132 && std::memcmp(head.data() + 128, "DICM", 4) == 0) return true;
        return io::hasSuffix(path, ".dcm") || io::hasSuffix(path, ".dicom") || io::hasSuffix(path, ".ima");
    }
    Volume read(const fs::path& path, const ReadOptions& options) const override { return readDicom(path, options); }
};

}  // namespace

// GDCM reads in a child process (io/child_process.h): an assertion of GDCM's on a damaged file then ends the child,
// and volscope says so, instead of aborting.
std::vector<DicomSeriesInfo> listDicomSeries(const fs::path& dir) {
    return io::readInChildProcess(dir, "GDCM", std::function<std::vector<DicomSeriesInfo>()>([&] {
        setUpGdcm();
        int dicomFiles = 0;
        const std::vector<Header> headers = scanDirectory(dir, dicomFiles);
        if (headers.empty()) throw FileError(dir, "no DICOM image files");
        return groupSeries(headers);
    }));
}

Volume readDicom(const fs::path& path, const ReadOptions& options) {
    std::error_code ec;
    const bool folder = fs::is_directory(path, ec);
    if (!folder && !fs::exists(path, ec)) throw FileError(path, "no such file");
    return io::readInChildProcess(path, "GDCM", std::function<Volume()>([&] {
        setUpGdcm();
        return folder ? readDirectory(path, options) : readFile(path, options);
    }));
}

namespace io {
std::unique_ptr<VolumeReader> makeDicomReader() { return std::make_unique<DicomReader>(); }
}  // namespace io

}  // namespace volscope
