// Reading in a child process. GDCM 3.0.21, as Debian builds it, keeps its assertions: a value it does not expect
// deep in its image reader (an unknown PhotometricInterpretation, NumberOfFrames 0, an odd overlay group ...) aborts
// the whole process. dicom_structure.h refuses broken structure before GDCM sees a file; what is left is contained
// here: the read runs in a fork()ed child, which sends its result (a Volume, a series list, or the volscope error it
// threw) back through a pipe, and a child that dies becomes a one-line error about the file.
#pragma once

#include <filesystem>
#include <functional>
#include <vector>

#include "core/volume.h"
#include "io/dicom.h"

namespace volscope::io {

// Runs `read` in a child process and returns what it returned, or throws what it threw (FileError and its kinds,
// UsageError, OutputError, other volscope errors as themselves; anything else as an internal Error). A child killed
// by a signal throws DamagedFile(path, "... aborted ..."), naming `library`.
Volume readInChildProcess(const std::filesystem::path& path, const char* library, const std::function<Volume()>& read);
std::vector<DicomSeriesInfo> readInChildProcess(const std::filesystem::path& path, const char* library,
                                                const std::function<std::vector<DicomSeriesInfo>()>& read);

}  // namespace volscope::io
