// Errors that reach the user. User and file errors are exceptions with context, caught once in main()
// and mapped to exit codes; internal invariants use VS_CHECK, which prints the values involved.
#pragma once

#include <filesystem>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <string>

namespace volscope {

// Exit codes main() maps each kind of error to.
enum class ExitCode : int { Ok = 0, Internal = 1, Usage = 2, BadInput = 3, BadOutput = 4, NoGl = 5 };

class Error : public std::runtime_error {
public:
    explicit Error(const std::string& message, ExitCode code = ExitCode::Internal)
        : std::runtime_error(message), code_(code) {}
    ExitCode code() const { return code_; }

private:
    ExitCode code_;
};

// A bad option or argument on the command line, or an unknown preset name.
class UsageError : public Error {
public:
    explicit UsageError(const std::string& message) : Error(message, ExitCode::Usage) {}
};

// A file that could not be read: the message is "<path>: <problem>".
class FileError : public Error {
public:
    FileError(const std::filesystem::path& path, const std::string& problem, ExitCode code = ExitCode::BadInput)
        : Error(path.string() + ": " + problem, code), path_(path), problem_(problem) {}
    const std::filesystem::path& path() const { return path_; }
    const std::string& problem() const { return problem_; }

private:
    std::filesystem::path path_;
    std::string problem_;
};

// The file is not in the format this reader handles: the next reader may try it.
class NotMyFormat : public FileError {
public:
    using FileError::FileError;
};

// The file is in this reader's format but is damaged or inconsistent: no other reader should try it.
class DamagedFile : public FileError {
public:
    using FileError::FileError;
};

// An output that could not be written.
class OutputError : public FileError {
public:
    OutputError(const std::filesystem::path& path, const std::string& problem)
        : FileError(path, problem, ExitCode::BadOutput) {}
};

// No OpenGL context could be made; the CPU renderers still work.
class GlUnavailable : public Error {
public:
    explicit GlUnavailable(const std::string& message) : Error(message, ExitCode::NoGl) {}
};

// Runs a program's body: an exception becomes one line on stderr, "volscope: error: <what>", and the exit code its
// kind maps to (an Error's own, Internal for anything else). For main() of each program.
int reportErrors(const std::function<int()>& body);

namespace detail {
[[noreturn]] void checkFailed(const char* expr, const char* file, int line, const std::string& values);
template <class A, class B>
std::string describePair(const A& a, const B& b) {
    std::ostringstream s;
    s << a << " vs " << b;
    return s.str();
}
}  // namespace detail

}  // namespace volscope

// Internal invariants: a failure is a bug in volscope, not in the input.
#define VS_CHECK(cond)                                                                   \
    do {                                                                                 \
        if (!(cond)) ::volscope::detail::checkFailed(#cond, __FILE__, __LINE__, "");     \
    } while (0)
#define VS_CHECK_OP(a, op, b)                                                                            \
    do {                                                                                                 \
        if (!((a)op(b)))                                                                                 \
            ::volscope::detail::checkFailed(#a " " #op " " #b, __FILE__, __LINE__,                       \
                                            ::volscope::detail::describePair((a), (b)));                 \
    } while (0)
#define VS_CHECK_EQ(a, b) VS_CHECK_OP(a, ==, b)
#define VS_CHECK_LT(a, b) VS_CHECK_OP(a, <, b)
#define VS_CHECK_LE(a, b) VS_CHECK_OP(a, <=, b)
#define VS_CHECK_GT(a, b) VS_CHECK_OP(a, >, b)
