// DICOM through GDCM: a folder holding one or more series of single-frame images, or one file (a multi-frame object,
// or a single slice read as a one-slice volume).
//
// Geometry comes from the tags, never from file names or their order (as 3D Slicer and ITK's GDCM series reader do):
// - slices are sorted by ImagePositionPatient projected on the slice normal, normal = row x column direction of
//   ImageOrientationPatient; direction columns are (row, column, normal) and the origin is the first slice's position;
// - the spacing between slices comes from those positions (SliceThickness is not a spacing);
// - refused, each with a message naming the files: mixed image sizes, orientations, pixel spacings or pixel formats;
//   two slices at one position; a gap that is a whole number of spacings (missing slices); other non-uniform spacing
//   beyond kDicomSpacingTolerance; positions that stray sideways off a straight line.
// - Gantry tilt (positions that advance along the normal and drift sideways along a straight line) is resampled,
//   within each slice, onto a grid along the normal that covers every slice, and said in Volume::notes.
// - Multi-frame (enhanced) objects: per-frame ImagePositionPatient from the per-frame functional groups when every
//   frame has one (then sorted and checked as a series is), else GDCM's own geometry (gdcm::Image origin, direction
//   cosines and spacing, e.g. RT Dose's GridFrameOffsetVector).
// Values: RescaleSlope/RescaleIntercept become the ValueMapping and the stored type is kept (uint8, int16, uint16;
// int8 -> int16; int32/uint32 -> float32 when exact, as volume_reader.h says). Slices with different rescales are
// converted to float32 in data units, and so are the frames of a multi-frame object with per-frame rescales (Pixel
// Value Transformation in the per-frame functional groups). Compressed transfer syntaxes are decoded by GDCM (JPEG, JPEG-LS, JPEG 2000, RLE).
// Colour images, non-image objects (RT plans, structured reports) and packed 12-bit data are refused.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/volume.h"
#include "io/volume_reader.h"

namespace volscope {

// Slice gaps may differ from the median gap by this fraction before a series counts as non-uniform.
inline constexpr double kDicomSpacingTolerance = 0.01;

struct DicomSeriesInfo {
    std::string uid;  // SeriesInstanceUID (empty when the files have none)
    std::string description;
    std::string modality;
    int sliceCount = 0;  // images, counting each frame of a multi-frame file
    int rows = 0, columns = 0;
    std::vector<std::filesystem::path> files;  // in directory order, not sorted
};

// The image series of the DICOM files directly inside `dir` (not its subfolders), the largest (most slices) first;
// files that are not DICOM are skipped. Throws FileError "<dir>: no DICOM image files" when there are none, and
// DamagedFile for a DICOM file whose header cannot be parsed.
std::vector<DicomSeriesInfo> listDicomSeries(const std::filesystem::path& dir);

// Reads one series from a folder (ReadOptions::dicomSeries, else the largest) or one DICOM file.
Volume readDicom(const std::filesystem::path& path, const ReadOptions& options = {});

namespace io {
// The reader volumeReaders() lists: files with the "DICM" preamble or a .dcm/.dicom/.ima name.
std::unique_ptr<VolumeReader> makeDicomReader();
}  // namespace io

}  // namespace volscope
