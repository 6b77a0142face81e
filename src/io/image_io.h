// Images in and out through OpenImageIO: PNG (8-bit, colour rounded to the nearest level) and EXR (float RGBA).
// The format follows the extension. Writes are atomic: a failed write leaves no file behind.
#pragma once

#include <filesystem>

#include "core/image.h"

namespace volscope {

void writeImage(const Image& image, const std::filesystem::path& path);
Image readImage(const std::filesystem::path& path);

// Writes through `write(partPath)` to a temporary beside `path`, then renames it into place; on any exception the
// temporary is removed and the exception becomes an OutputError naming `path`.
template <class WriteFn>
void writeAtomically(const std::filesystem::path& path, WriteFn&& write);

void checkWritableDestination(const std::filesystem::path& path);

}  // namespace volscope

#include "io/atomic_write.inl"
