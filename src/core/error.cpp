#include "core/error.h"

#include <cstdio>
#include <new>

namespace volscope {

int reportErrors(const std::function<int()>& body) {
    try {
        return body();
    } catch (const Error& e) {
        std::fprintf(stderr, "volscope: error: %s\n", e.what());
        return static_cast<int>(e.code());
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "volscope: error: out of memory\n");
        return static_cast<int>(ExitCode::Internal);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "volscope: error: %s\n", e.what());
        return static_cast<int>(ExitCode::Internal);
    }
}

}  // namespace volscope

namespace volscope::detail {

void checkFailed(const char* expr, const char* file, int line, const std::string& values) {
    std::string message = std::string("internal check failed: ") + expr + " at " + file + ":" + std::to_string(line);
    if (!values.empty()) message += " (" + values + ")";
    throw Error(message, ExitCode::Internal);
}

}  // namespace volscope::detail
