// Implementation of writeAtomically (see image_io.h).
#pragma once

#include <system_error>

#include "core/error.h"

namespace volscope {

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
