// A progress bar on the terminal for work that may take a while (loading a volume, the benchmark's runs): one line
// on stderr, "label [#######.......] 42%", redrawn in place and erased when the work is done. Nothing is drawn
// before `delaySeconds` have passed, so quick work prints nothing, and nothing at all where stderr is not a
// terminal (a log, CI), unless logTenths asks for a line at each tenth of the steps there.
#pragma once

#include <chrono>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>

#include "io/volume_reader.h"

namespace volscope {

// How a ProgressBar shows itself.
struct ProgressStyle {
    double delaySeconds = 1.0;     // the bar appears only for work that lasts longer than this
    bool logTenths = false;        // not on a terminal: a line "label: 3/10 what" at each tenth of the steps
    std::FILE* out = stderr;
    std::optional<bool> terminal = std::nullopt;  // whether `out` is a terminal; isatty() when not set
};

class ProgressBar {
public:
    using Style = ProgressStyle;

    // `steps` > 0: progress counted by step(); 0: told as a fraction by set().
    explicit ProgressBar(std::string label, int steps = 0, Style style = {});
    ~ProgressBar();  // erases the bar
    ProgressBar(const ProgressBar&) = delete;
    ProgressBar& operator=(const ProgressBar&) = delete;

    // The fraction done (clamped to [0, 1]) and, optionally, what is being done.
    void set(double fraction, std::string_view what = {});
    // One more of `steps` done; `what` is shown beside the count.
    void step(std::string_view what);
    // A line printed above the bar, which the bar does not overwrite.
    void message(std::string_view line);
    // Erases the bar now (the destructor does it otherwise).
    void finish();
    // set() as a reader's progress callback (ReadOptions::progress); valid while this bar lives.
    ProgressCallback callback();

private:
    void draw(double fraction, std::string_view what, bool force);

    std::string label_;
    int steps_ = 0, done_ = 0;
    Style style_;
    bool terminal_ = false;
    bool shown_ = false;  // a bar is on the line now
    std::chrono::steady_clock::time_point start_, lastDraw_;
};

}  // namespace volscope
