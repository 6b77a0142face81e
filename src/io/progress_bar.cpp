#include "io/progress_bar.h"

#include <algorithm>
#include <unistd.h>

namespace volscope {

namespace {
constexpr int kBarWidth = 30;
// Redraws at most ten times a second: faster is flicker, and each redraw is a write to the terminal.
constexpr std::chrono::milliseconds kRedrawInterval{100};
}  // namespace

ProgressBar::ProgressBar(std::string label, int steps, Style style)
    : label_(std::move(label)), steps_(std::max(steps, 0)), style_(style),
      terminal_(style.terminal ? *style.terminal : isatty(fileno(style.out)) != 0),
      start_(std::chrono::steady_clock::now()) {}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::finish() {
    if (!shown_) return;
    std::fprintf(style_.out, "\r\033[K");  // carriage return, erase to the end of the line (ECMA-48 EL)
    std::fflush(style_.out);
    shown_ = false;
}

void ProgressBar::set(double fraction, std::string_view what) {
    draw(std::clamp(fraction, 0.0, 1.0), what, false);
}

void ProgressBar::step(std::string_view what) {
    const int total = std::max(steps_, 1);
    ++done_;
    if (!terminal_) {
        if (style_.logTenths && 10 * done_ / total != 10 * (done_ - 1) / total)
            std::fprintf(style_.out, "%s: %d/%d %.*s\n", label_.c_str(), done_, total, int(what.size()), what.data());
        return;
    }
    draw(double(std::min(done_, total)) / total, what, true);
}

void ProgressBar::message(std::string_view line) {
    std::fprintf(style_.out, "%s%s: %.*s\n", shown_ ? "\r\033[K" : "", label_.c_str(), int(line.size()), line.data());
    shown_ = false;  // the next draw puts the bar back under the message
    std::fflush(style_.out);
}

ProgressCallback ProgressBar::callback() {
    return [this](double fraction) { set(fraction); };
}

void ProgressBar::draw(double fraction, std::string_view what, bool force) {
    if (!terminal_) return;
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - start_).count() < style_.delaySeconds) return;
    if (shown_ && !force && now - lastDraw_ < kRedrawInterval) return;
    lastDraw_ = now;
    const int filled = static_cast<int>(kBarWidth * fraction);
    const std::string bar = std::string(std::size_t(filled), '#') + std::string(std::size_t(kBarWidth - filled), '.');
    const std::string_view shown = what.substr(0, 60);
    if (steps_ > 0)
        std::fprintf(style_.out, "\r\033[K%s [%s] %d/%d %.*s", label_.c_str(), bar.c_str(), std::min(done_, steps_),
                     steps_, int(shown.size()), shown.data());
    else
        std::fprintf(style_.out, "\r\033[K%s [%s] %3d%% %.*s", label_.c_str(), bar.c_str(),
                     static_cast<int>(100.0 * fraction), int(shown.size()), shown.data());
    std::fflush(style_.out);
    shown_ = true;
}

}  // namespace volscope
