#include "io/child_process.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <new>
#include <optional>
#include <string>
#include <type_traits>

#include "core/error.h"

namespace volscope::io {

namespace fs = std::filesystem;

namespace {

// The child's answer: what comes first on the pipe.
enum class Answer : std::uint8_t { Result = 1, Error = 2 };
// Which volscope error the child threw, so that the parent throws the same kind.
enum class ErrorKind : std::uint8_t { Error, Usage, File, NotMyFormat, Damaged, Output };

// One end of the pipe, written or read in whole values. A short read means the child died mid-answer.
class Channel {
public:
    explicit Channel(int fd) : fd_(fd) {}

    void bytes(const void* data, std::size_t n) {
        const char* p = static_cast<const char*>(data);
        while (n > 0) {
            const ssize_t w = ::write(fd_, p, n);
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) _exit(3);  // the parent is gone: nobody to answer
            p += w;
            n -= static_cast<std::size_t>(w);
        }
    }
    bool fill(void* data, std::size_t n) {
        char* p = static_cast<char*>(data);
        while (n > 0) {
            const ssize_t r = ::read(fd_, p, n);
            if (r < 0 && errno == EINTR) continue;
            if (r <= 0) return false;
            p += r;
            n -= static_cast<std::size_t>(r);
        }
        return true;
    }

    template <class T>
        requires std::is_trivially_copyable_v<T>
    void put(const T& v) {
        bytes(&v, sizeof v);
    }
    void put(const std::string& s) {
        put(static_cast<std::uint64_t>(s.size()));
        bytes(s.data(), s.size());
    }

    template <class T>
        requires std::is_trivially_copyable_v<T>
    void get(T& v) {
        if (!fill(&v, sizeof v)) throw Truncated{};
    }
    void get(std::string& s) {
        std::uint64_t n = 0;
        get(n);
        s.resize(n);
        if (!fill(s.data(), s.size())) throw Truncated{};
    }

    struct Truncated {};

private:
    int fd_;
};

// Volume: geometry, value mapping, stored type and voxels, then the strings a reader fills in.
void put(Channel& c, const Volume& v) {
    c.put(v.geometry());
    c.put(v.valueMapping());
    c.put(v.scalarType());
    std::visit(
        [&](const auto& voxels) {
            c.put(static_cast<std::uint64_t>(voxels.size()));
            c.bytes(voxels.data(), voxels.size() * sizeof voxels[0]);
        },
        v.voxels());
    c.put(v.description);
    c.put(v.modality);
    c.put(static_cast<std::uint64_t>(v.notes.size()));
    for (const std::string& n : v.notes) c.put(n);
}

template <class T>
VoxelStorage getVoxels(Channel& c) {
    std::uint64_t n = 0;
    c.get(n);
    std::vector<T> voxels(n);
    if (!c.fill(voxels.data(), voxels.size() * sizeof(T))) throw Channel::Truncated{};
    return voxels;
}

Volume get(Channel& c, std::type_identity<Volume>) {
    VolumeGeometry geometry;
    ValueMapping mapping;
    ScalarType type{};
    c.get(geometry);
    c.get(mapping);
    c.get(type);
    VoxelStorage voxels;
    switch (type) {
        case ScalarType::UInt8: voxels = getVoxels<std::uint8_t>(c); break;
        case ScalarType::Int16: voxels = getVoxels<std::int16_t>(c); break;
        case ScalarType::UInt16: voxels = getVoxels<std::uint16_t>(c); break;
        case ScalarType::Float32: voxels = getVoxels<float>(c); break;
    }
    Volume out(geometry, std::move(voxels), mapping);
    c.get(out.description);
    c.get(out.modality);
    std::uint64_t notes = 0;
    c.get(notes);
    out.notes.resize(notes);
    for (std::string& n : out.notes) c.get(n);
    return out;
}

void put(Channel& c, const std::vector<DicomSeriesInfo>& series) {
    c.put(static_cast<std::uint64_t>(series.size()));
    for (const DicomSeriesInfo& s : series) {
        c.put(s.uid);
        c.put(s.description);
        c.put(s.modality);
        c.put(s.sliceCount);
        c.put(s.rows);
        c.put(s.columns);
        c.put(static_cast<std::uint64_t>(s.files.size()));
        for (const fs::path& f : s.files) c.put(f.string());
    }
}

std::vector<DicomSeriesInfo> get(Channel& c, std::type_identity<std::vector<DicomSeriesInfo>>) {
    std::uint64_t n = 0;
    c.get(n);
    std::vector<DicomSeriesInfo> series(n);
    for (DicomSeriesInfo& s : series) {
        c.get(s.uid);
        c.get(s.description);
        c.get(s.modality);
        c.get(s.sliceCount);
        c.get(s.rows);
        c.get(s.columns);
        std::uint64_t files = 0;
        c.get(files);
        s.files.resize(files);
        for (fs::path& f : s.files) {
            std::string name;
            c.get(name);
            f = name;
        }
    }
    return series;
}

void putError(Channel& c, ErrorKind kind, ExitCode code, const std::string& path, const std::string& text) {
    c.put(Answer::Error);
    c.put(kind);
    c.put(code);
    c.put(path);
    c.put(text);
}

// In a child, where its answer goes and what it reads: the assertion handler below answers through them.
int gAnswerFd = -1;
const char* gLibrary = "";
std::string gPath;

// The child's side: run, answer, and leave with _exit (no atexit handlers or buffers of the parent's run twice).
template <class T>
[[noreturn]] void answer(int fd, const fs::path& path, const char* library, const std::function<T()>& read) {
    gAnswerFd = fd;
    gLibrary = library;
    gPath = path.string();
    Channel c(fd);
    try {
        const T result = read();
        c.put(Answer::Result);
        put(c, result);
    } catch (const OutputError& e) {
        putError(c, ErrorKind::Output, e.code(), e.path().string(), e.problem());
    } catch (const NotMyFormat& e) {
        putError(c, ErrorKind::NotMyFormat, e.code(), e.path().string(), e.problem());
    } catch (const DamagedFile& e) {
        putError(c, ErrorKind::Damaged, e.code(), e.path().string(), e.problem());
    } catch (const FileError& e) {
        putError(c, ErrorKind::File, e.code(), e.path().string(), e.problem());
    } catch (const UsageError& e) {
        putError(c, ErrorKind::Usage, e.code(), {}, e.what());
    } catch (const Error& e) {
        putError(c, ErrorKind::Error, e.code(), {}, e.what());
    } catch (const std::bad_alloc&) {
        putError(c, ErrorKind::Error, ExitCode::Internal, {}, "out of memory while reading");
    } catch (const std::exception& e) {
        putError(c, ErrorKind::Error, ExitCode::Internal, {}, e.what());
    }
    ::close(fd);
    _exit(0);
}

[[noreturn]] void rethrow(Channel& c) {
    ErrorKind kind{};
    ExitCode code{};
    std::string path, text;
    c.get(kind);
    c.get(code);
    c.get(path);
    c.get(text);
    switch (kind) {
        case ErrorKind::Output: throw OutputError(path, text);
        case ErrorKind::NotMyFormat: throw NotMyFormat(path, text, code);
        case ErrorKind::Damaged: throw DamagedFile(path, text, code);
        case ErrorKind::File: throw FileError(path, text, code);
        case ErrorKind::Usage: throw UsageError(text);
        case ErrorKind::Error: break;
    }
    throw Error(text, code);
}

template <class T>
T run(const fs::path& path, const char* library, const std::function<T()>& read) {
    int fds[2];
    if (::pipe(fds) != 0) throw Error(std::string("cannot create a pipe for the reader: ") + std::strerror(errno));
    const pid_t pid = ::fork();
    if (pid < 0) {
        ::close(fds[0]);
        ::close(fds[1]);
        throw Error(std::string("cannot start the reader's process: ") + std::strerror(errno));
    }
    if (pid == 0) {
        ::close(fds[0]);
        answer<T>(fds[1], path, library, read);
    }
    ::close(fds[1]);
    Channel c(fds[0]);
    std::optional<T> result;
    std::exception_ptr error;
    try {
        Answer a{};
        c.get(a);
        if (a == Answer::Result)
            result = get(c, std::type_identity<T>{});
        else
            rethrow(c);
    } catch (const Channel::Truncated&) {
        // the child died before it finished answering: its status says how
    } catch (...) {
        error = std::current_exception();
    }
    ::close(fds[0]);  // a child still writing gets EPIPE and ends
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    if (error) std::rethrow_exception(error);
    if (result) return std::move(*result);
    // Not the file's fault as far as anyone knows: a crash (or a sanitizer's report) in the reader is a bug, and
    // stays one for the fuzzers and the sanitized tests.
    if (WIFSIGNALED(status))
        throw Error(path.string() + ": " + library + "'s reader crashed (signal " + std::to_string(WTERMSIG(status)) +
                    ", " + strsignal(WTERMSIG(status)) + ")");
    throw Error(path.string() + ": " + library + "'s reader stopped without an answer (exit status " +
                std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
}

}  // namespace

// glibc's assert() calls this; a definition in the program takes the place of libc's for every library, GDCM's
// included. In a reader's child, a failed assertion is the library refusing the file: it becomes the child's answer
// (the file is damaged), with the assertion's text. Anywhere else it does what libc's does.
extern "C" [[noreturn]] void __assert_fail(const char* assertion, const char* file, unsigned int line,
                                           const char* function) noexcept {
    if (gAnswerFd >= 0) {
        Channel c(gAnswerFd);
        const std::string where = fs::path(file).filename().string() + ":" + std::to_string(line);
        std::string check = assertion;
        if (check.size() > 80) check = check.substr(0, 77) + "...";
        putError(c, ErrorKind::Damaged, ExitCode::BadInput, gPath,
                 std::string(gLibrary) + " cannot read it: its check `" + check + "` (" + where +
                     ") failed, so the file is damaged or holds values " + gLibrary + " does not take");
        _exit(0);
    }
    std::fprintf(stderr, "%s:%u: %s: Assertion `%s' failed.\n", file, line, function, assertion);
    std::abort();
}

Volume readInChildProcess(const fs::path& path, const char* library, const std::function<Volume()>& read) {
    return run<Volume>(path, library, read);
}

std::vector<DicomSeriesInfo> readInChildProcess(const fs::path& path, const char* library,
                                                const std::function<std::vector<DicomSeriesInfo>()>& read) {
    return run<std::vector<DicomSeriesInfo>>(path, library, read);
}

}  // namespace volscope::io
