// Atomic output: every file volscope writes goes to a temporary beside its destination and is renamed into place
// when complete, so that a failed write (full disk, bad data, an exception half way) never leaves a partial file.
#pragma once

#include <filesystem>
#include <system_error>

#include "core/error.h"

namespace volscope {

// Throws OutputError when `path`'s directory does not exist or `path` is a directory.
void checkWritableDestination(const std::filesystem::path& path);

// Writes through `write(partPath)` to `path` + ".part", then renames it into place; on any exception the
// temporary is removed and the exception becomes an OutputError naming `path`.
template <class WriteFn>
void writeAtomically(const std::filesystem::path& path, WriteFn&& write);

template <class WriteFn>
void writeAtomically(const std::filesystem::path& path, WriteFn&& write) {
    checkWritableDestination(path);
    std::filesystem::path part = path;
    part += ".part";
    try {
        write(part);
        std::error_code ec;
        std::filesystem::rename(part, path, ec);
        if (ec) throw OutputError(path, "cannot move the finished file into place: " + ec.message());
    } catch (const OutputError&) {
        std::error_code ignored;
        std::filesystem::remove(part, ignored);
        throw;
    } catch (const std::exception& e) {
        std::error_code ignored;
        std::filesystem::remove(part, ignored);
        throw OutputError(path, e.what());
    }
}

}  // namespace volscope
