#include "io/atomic_write.h"

namespace volscope {

void checkWritableDestination(const std::filesystem::path& path) {
    const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec))
        throw OutputError(path, "directory " + dir.string() + " does not exist");
    if (std::filesystem::is_directory(path, ec)) throw OutputError(path, "is a directory");
}

}  // namespace volscope
