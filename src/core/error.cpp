#include "core/error.h"

namespace volscope::detail {

void checkFailed(const char* expr, const char* file, int line, const std::string& values) {
    std::string message = std::string("internal check failed: ") + expr + " at " + file + ":" + std::to_string(line);
    if (!values.empty()) message += " (" + values + ")";
    throw Error(message, ExitCode::Internal);
}

}  // namespace volscope::detail
