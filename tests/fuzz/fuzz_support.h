// What the libFuzzer targets share: the input written to a file of a given name (the readers take paths and pick
// themselves by name and first bytes), and the one outcome allowed besides success, a volscope error that names the
// file (exit codes 2 or 3). Anything else (another exception, a failed VS_CHECK, a crash, a sanitizer report, an
// allocation over -rss_limit_mb or -malloc_limit_mb) is a bug the fuzzer reports.
//
// The same targets are built two ways: with -fsanitize=fuzzer by VOLSCOPE_FUZZ=ON (scripts/fuzz.sh), and as
// replay_main.cpp's plain programs that run every file of a corpus once, which CTest runs on the seed corpora and
// on every input that ever crashed (tests/fuzz/corpus/<target>/), so a crash once found stays fixed.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"

namespace volscope::fuzz {

// A scratch folder of this process, made on first use and removed at exit (also when the fuzzer stops the process
// through exit(), as it does at -max_total_time; a crash leaves it, in the system's temporary folder). Its owner is
// a function-local static, whose destructor exit() runs.
struct ScratchDirectory {
    std::filesystem::path path;
    ScratchDirectory() {
        std::string pattern = (std::filesystem::temp_directory_path() / "volscope-fuzz-XXXXXX").string();
        if (!mkdtemp(pattern.data())) {
            std::perror("volscope fuzz: mkdtemp");
            std::abort();
        }
        path = pattern;
    }
    ~ScratchDirectory() {
        std::error_code ignored;
        std::filesystem::remove_all(path, ignored);
    }
};

inline const std::filesystem::path& scratchDirectory() {
    static const ScratchDirectory dir;
    return dir.path;
}

// Writes `data` to <scratch>/<name> and returns the path.
inline std::filesystem::path writeInput(const std::string& name, const std::uint8_t* data, std::size_t size) {
    const std::filesystem::path path = scratchDirectory() / name;
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    out.close();
    if (!out) {
        std::perror("volscope fuzz: writing the input");
        std::abort();
    }
    return path;
}

// Runs f; a volscope user or input error is the expected refusal of a bad file, anything else aborts.
// With VOLSCOPE_FUZZ_VERBOSE set, says which inputs were read and why the others were refused (to check seeds).
template <class F>
void expectOnlyInputErrors(F&& f) {
    static const bool verbose = std::getenv("VOLSCOPE_FUZZ_VERBOSE") != nullptr;
    try {
        f();
        if (verbose) std::fprintf(stderr, "  read\n");
    } catch (const Error& e) {
        if (verbose) std::fprintf(stderr, "  refused: %s\n", e.what());
        if (e.code() != ExitCode::BadInput && e.code() != ExitCode::Usage) {
            std::fprintf(stderr, "volscope fuzz: an error that is not about the input: %s\n", e.what());
            std::abort();
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "volscope fuzz: an exception volscope does not map to an exit code: %s\n", e.what());
        std::abort();
    }
}

// Runs f, which must not throw at all (what volscope wrote, it must read back).
template <class F>
void expectNoError(const char* what, F&& f) {
    try {
        f();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "volscope fuzz: %s does not read back: %s\n", what, e.what());
        std::abort();
    }
}

}  // namespace volscope::fuzz
