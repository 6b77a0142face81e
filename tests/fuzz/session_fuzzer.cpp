// libFuzzer target for session files (`render --session FILE`): read, written back and read again. The volume the
// session names is not opened (readSession only resolves its path).
#include <cstdint>

#include "fuzz_support.h"
#include "io/session_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace volscope;
    const auto path = fuzz::writeInput("session.json", data, size);
    fuzz::expectOnlyInputErrors([&] {
        const Session session = readSession(path);
        const auto again = fuzz::scratchDirectory() / "again.json";
        writeSession(session, again);
        fuzz::expectNoError("the session written back", [&] { (void)readSession(again); });
    });
    return 0;
}
