// Images in and out through OpenImageIO: PNG (8-bit, colour rounded to the nearest level) and EXR (float RGBA).
// The format follows the extension. Writes are atomic: a failed write leaves no file behind.
#pragma once

#include <filesystem>

#include "core/image.h"

namespace volscope {

void writeImage(const Image& image, const std::filesystem::path& path);
Image readImage(const std::filesystem::path& path);

}  // namespace volscope
