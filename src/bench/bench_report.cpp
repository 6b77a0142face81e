// The outputs of `volscope bench`, all in the output folder and each written atomically: records.jsonl (the harness's
// records, harness.h: what scripts/bench_report.py reads), results.csv (one row per measurement), skips.csv, latency.csv, ratios.csv, results.json (all of it, with the machine and the command),
// summary.md (the tables for docs/BENCHMARKS.md) and plot.png (scripts/bench_plot.py, when python3-matplotlib is
// there).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>
#include <tuple>

#include <nlohmann/json.hpp>

#include "bench/bench.h"
#include "bench/harness.h"
#include "io/atomic_write.h"
#include "io/session_io.h"

namespace volscope::bench {

namespace {

std::string number(double v) {
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    if (std::isnan(v)) return "nan";
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

std::string csvField(const std::string& s) {
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
}

std::string stagesText(const Measurement& m) {
    std::string s;
    for (const auto& [stage, ms] : m.medianStageMs) s += (s.empty() ? "" : ";") + stage + "=" + number(ms);
    return s;
}

void writeText(const std::filesystem::path& path, const std::string& text) {
    writeAtomically(path, [&](const std::filesystem::path& part) {
        std::ofstream out(part, std::ios::binary);
        out << text;
        if (!out.flush()) throw OutputError(path, "write failed");
    });
}

std::string resultsCsv(const BenchResults& r) {
    std::ostringstream o;
    o << "scene,view,renderer,settings,mode,peer,frames,median_ms,min_ms,first_frame_ms,upload_ms,classify_ms,rmse,"
         "psnr,ssim,max_abs,samples_taken,samples_skipped,stages,note\n";
    for (const Measurement& m : r.measurements)
        o << csvField(m.scene) << "," << csvField(m.view) << "," << csvField(m.renderer) << "," << csvField(m.settings)
          << "," << compositeModeName(m.mode) << "," << (m.peer ? 1 : 0) << "," << m.frames << ","
          << number(m.medianMs) << "," << number(m.minMs) << ","
          << number(m.firstFrameMs) << "," << number(m.uploadMs) << "," << number(m.classifyMs) << ","
          << number(m.rmse) << "," << number(m.psnr) << "," << number(m.ssim) << "," << number(m.maxAbs) << ","
          << number(m.samplesTaken) << "," << number(m.samplesSkipped) << "," << csvField(stagesText(m)) << ","
          << csvField(m.note) << "\n";
    return o.str();
}

std::string skipsCsv(const BenchResults& r) {
    std::ostringstream o;
    o << "scene,renderer,skip,on_ms,off_ms,speed_up,rmse_on,rmse_off,rmse_added,max_added,note\n";
    for (const SkipRow& s : r.skips)
        o << csvField(s.scene) << "," << csvField(s.renderer) << "," << csvField(s.skip) << "," << number(s.onMs) << ","
          << number(s.offMs) << "," << number(s.speedUp) << "," << number(s.rmseOn) << "," << number(s.rmseOff) << ","
          << number(s.rmseAdded) << "," << number(s.maxAdded) << "," << csvField(s.note) << "\n";
    return o.str();
}

std::string latencyCsv(const BenchResults& r) {
    std::ostringstream o;
    o << "scene,renderer,event,ms,stages,recomputed,verdict\n";
    for (const LatencyRow& l : r.latency)
        o << csvField(l.scene) << "," << csvField(l.renderer) << "," << csvField(l.event) << "," << number(l.ms) << ","
          << csvField(l.stages) << "," << csvField(l.recomputed) << "," << csvField(l.verdict) << "\n";
    return o.str();
}

std::string ratiosCsv(const BenchResults& r) {
    std::ostringstream o;
    o << "scene,view,peer,renderer,settings,peer_ms,peer_rmse,volscope_ms,volscope_rmse,ratio,paired_ratio,"
         "paired_rounds,paired_frames_per_round\n";
    for (const PeerRatio& p : r.ratios)
        o << csvField(p.scene) << "," << csvField(p.view) << "," << csvField(p.peer) << "," << csvField(p.renderer)
          << "," << csvField(p.settings) << "," << number(p.peerMs) << "," << number(p.peerRmse) << ","
          << number(p.volscopeMs) << "," << number(p.volscopeRmse) << "," << number(p.ratio) << ","
          << (p.pairedRounds > 0 ? number(p.pairedRatio) : std::string()) << "," << p.pairedRounds << ","
          << p.pairedFramesPerRound << "\n";
    return o.str();
}

// JSON has no infinity: an identical image's PSNR is written as null.
nlohmann::json finiteOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

std::string resultsJson(const BenchResults& r, const BenchConfig& c) {
    nlohmann::json j;
    j["command"] = c.commandLine;
    j["machine"] = {{"hardware_threads", std::thread::hardware_concurrency()},
                    {"load_average_before", r.loadBefore},
                    {"load_average_after", r.loadAfter},
                    {"gl", r.glDescription}};
    j["config"] = {{"size", c.size}, {"quick", c.quick}, {"frames", c.frames}, {"max_seconds", c.maxSeconds},
                   {"reference_step_voxels", c.referenceStep}, {"peers", c.peers}, {"sweep_view", kSweepView}};
    j["seconds"] = r.seconds;
    j["messages"] = r.messages;
    nlohmann::json& rows = j["results"] = nlohmann::json::array();
    for (const Measurement& m : r.measurements) {
        nlohmann::json stages = nlohmann::json::object();
        for (const auto& [stage, ms] : m.medianStageMs) stages[stage] = ms;
        rows.push_back({{"scene", m.scene}, {"view", m.view}, {"renderer", m.renderer}, {"settings", m.settings},
                        {"mode", compositeModeName(m.mode)}, {"peer", m.peer}, {"frames", m.frames},
                        {"median_ms", m.medianMs}, {"min_ms", m.minMs},
                        {"first_frame_ms", m.firstFrameMs}, {"upload_ms", m.uploadMs}, {"classify_ms", m.classifyMs},
                        {"rmse", m.rmse}, {"psnr", finiteOrNull(m.psnr)}, {"ssim", m.ssim}, {"max_abs", m.maxAbs},
                        {"samples_taken", m.samplesTaken}, {"samples_skipped", m.samplesSkipped},
                        {"median_stage_ms", stages}, {"note", m.note}});
    }
    nlohmann::json& skips = j["skips"] = nlohmann::json::array();
    for (const SkipRow& s : r.skips)
        skips.push_back({{"scene", s.scene}, {"renderer", s.renderer}, {"skip", s.skip}, {"on_ms", s.onMs},
                         {"off_ms", s.offMs}, {"speed_up", s.speedUp}, {"rmse_on", s.rmseOn}, {"rmse_off", s.rmseOff},
                         {"rmse_added", s.rmseAdded}, {"max_added", s.maxAdded}, {"note", s.note}});
    nlohmann::json& latency = j["latency"] = nlohmann::json::array();
    for (const LatencyRow& l : r.latency)
        latency.push_back({{"scene", l.scene}, {"renderer", l.renderer}, {"event", l.event}, {"ms", l.ms},
                           {"stages", l.stages}, {"recomputed", l.recomputed}, {"verdict", l.verdict}});
    nlohmann::json& ratios = j["ratios"] = nlohmann::json::array();
    for (const PeerRatio& p : r.ratios)
        ratios.push_back({{"scene", p.scene}, {"view", p.view}, {"peer", p.peer}, {"renderer", p.renderer},
                          {"settings", p.settings}, {"peer_ms", p.peerMs}, {"peer_rmse", p.peerRmse},
                          {"volscope_ms", p.volscopeMs}, {"volscope_rmse", p.volscopeRmse}, {"ratio", p.ratio},
                          {"paired_ratio", p.pairedRounds > 0 ? nlohmann::json(p.pairedRatio) : nlohmann::json()},
                          {"paired_rounds", p.pairedRounds}, {"paired_frames_per_round", p.pairedFramesPerRound}});
    return j.dump(1) + "\n";
}

std::string fixed(double v, int digits) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.*f", digits, v);
    return buf;
}

std::string sci(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
}

// "raymarch step=0.5 ess=on et=0.99" (a latency row's renderer) -> renderer, variant.
std::pair<std::string, std::string> splitRendererVariant(const std::string& text) {
    const std::size_t space = text.find(' ');
    if (space == std::string::npos) return {text, ""};
    return {text.substr(0, space), text.substr(space + 1)};
}

}  // namespace

std::string recordsJsonl(const BenchResults& r, const BenchConfig& c) {
    std::string out;
    auto add = [&](const Record& record) { out += recordJson(record, r.run) + "\n"; };
    auto base = [&](const char* section) {
        return Record{.program = "volscope-bench", .section = section, .size = squareSize(c.size)};
    };
    for (const Measurement& m : r.measurements) {
        Record x = base(m.peer ? "peer" : "sweep");
        x.scene = m.scene;
        x.view = m.view;
        x.renderer = m.renderer;
        x.variant = m.settings;
        x.mode = compositeModeName(m.mode);
        x.frames = m.frames;
        x.medianMs = m.medianMs;
        x.minMs = m.minMs;
        x.hasError = true;
        x.rmse = m.rmse;
        x.psnr = m.psnr;
        x.ssim = m.ssim;
        x.maxAbs = m.maxAbs;
        x.figures = {{"first_frame_ms", m.firstFrameMs}, {"upload_ms", m.uploadMs}, {"classify_ms", m.classifyMs},
                     {"samples_taken", m.samplesTaken}, {"samples_skipped", m.samplesSkipped}};
        for (const auto& [stage, ms] : m.medianStageMs) x.figures["stage_" + stage + "_ms"] = ms;
        if (!m.note.empty()) x.notes["note"] = m.note;
        add(x);
    }
    for (const SkipRow& s : r.skips) {
        Record x = base("skip");
        x.scene = s.scene;
        x.view = kSweepView;
        x.renderer = s.renderer;
        x.variant = s.skip;
        x.medianMs = s.onMs;
        if (s.note != "not switchable")
            x.figures = {{"on_ms", s.onMs}, {"off_ms", s.offMs}, {"speed_up", s.speedUp}, {"rmse_on", s.rmseOn},
                         {"rmse_off", s.rmseOff}, {"rmse_added", s.rmseAdded}, {"max_added", s.maxAdded}};
        x.notes["note"] = s.note;
        add(x);
    }
    for (const LatencyRow& l : r.latency) {
        Record x = base("latency");
        x.scene = l.scene;
        x.view = kSweepView;
        std::tie(x.renderer, x.variant) = splitRendererVariant(l.renderer);
        x.frames = 1;
        x.medianMs = l.ms;
        x.notes = {{"event", l.event}, {"stages", l.stages}, {"recomputed", l.recomputed}, {"verdict", l.verdict}};
        add(x);
    }
    for (const PeerRatio& p : r.ratios) {
        Record x = base("ratio");
        x.scene = p.scene;
        x.view = p.view;
        x.renderer = p.renderer;
        x.variant = p.settings;
        x.medianMs = p.volscopeMs;
        x.figures = {{"peer_ms", p.peerMs}, {"peer_rmse", p.peerRmse}, {"volscope_ms", p.volscopeMs},
                     {"volscope_rmse", p.volscopeRmse}, {"ratio", p.ratio}};
        if (p.pairedRounds > 0) {
            x.figures["paired_ratio"] = p.pairedRatio;
            x.figures["paired_rounds"] = p.pairedRounds;
            x.figures["paired_frames_per_round"] = p.pairedFramesPerRound;
        }
        x.notes["peer"] = p.peer;
        add(x);
    }
    for (const std::string& m : r.messages) {
        Record x = base("message");
        x.notes["text"] = m;
        add(x);
    }
    return out;
}

std::string summaryMarkdown(const BenchResults& r, const BenchConfig& c) {
    std::ostringstream o;
    o << "Command: `" << c.commandLine << "`; " << fixed(r.seconds, 0) << " s, load average " << fixed(r.loadBefore, 2)
      << " before and " << fixed(r.loadAfter, 2) << " after, " << std::thread::hardware_concurrency()
      << " hardware threads" << (r.glDescription.empty() ? "" : "; GL: " + r.glDescription) << ".\n\n";
    o << "| scene | view | renderer | settings | frames | median ms | first frame ms | upload ms | classify ms | RMSE | "
         "PSNR dB | SSIM | max |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const Measurement& m : r.measurements)
        o << "| " << m.scene << " | " << m.view << " | " << m.renderer << (m.peer ? " (peer)" : "")
          << (m.mode == CompositeMode::Composite ? "" : " (" + compositeModeName(m.mode) + " mode, x-ray ramp)")
          << " | " << m.settings << " | " << m.frames << " | " << fixed(m.medianMs, 1) << " | " << fixed(m.firstFrameMs, 1)
          << " | " << fixed(m.uploadMs, 1) << " | " << fixed(m.classifyMs, 1) << " | " << sci(m.rmse) << " | "
          << (std::isfinite(m.psnr) ? fixed(m.psnr, 1) : std::string("inf")) << " | " << fixed(m.ssim, 4) << " | "
          << sci(m.maxAbs) << " |\n";
    if (!r.skips.empty()) {
        o << "\nSkips (on the " << kSweepView << " view; speed-up = time without / time with; added: the image with "
             "the skip against the image without it):\n\n| scene | renderer | skip | ms with | ms without | speed-up | "
             "RMSE with | RMSE without | RMSE added | max added | note |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
        for (const SkipRow& s : r.skips) {
            if (s.note == "not switchable") {
                o << "| " << s.scene << " | " << s.renderer << " | " << s.skip << " | | | | | | | | always on |\n";
                continue;
            }
            o << "| " << s.scene << " | " << s.renderer << " | " << s.skip << " | " << fixed(s.onMs, 1) << " | "
              << fixed(s.offMs, 1) << " | " << fixed(s.speedUp, 2) << "x | " << sci(s.rmseOn) << " | " << sci(s.rmseOff)
              << " | " << sci(s.rmseAdded) << " | " << sci(s.maxAdded) << " | " << s.note << " |\n";
        }
    }
    if (!r.latency.empty()) {
        o << "\nLatency of two camera moves (5 degrees each) and of a TF edit (every opacity point moved by 1% of the "
             "range), one frame each after warm-up:\n\n| scene | renderer | event | ms | stages (ms) | recomputed | verdict "
             "|\n|---|---|---|---|---|---|---|\n";
        for (const LatencyRow& l : r.latency)
            o << "| " << l.scene << " | " << l.renderer << " | " << l.event << " | " << fixed(l.ms, 1) << " | "
              << l.stages << " | " << l.recomputed << " | " << l.verdict << " |\n";
    }
    if (!r.ratios.empty()) {
        o << "\nvolscope / peer at matched error (each renderer's fastest variant with RMSE at most the peer's; < 1: "
             "volscope is faster). `ratio` divides the medians of the two measurements above, taken at different "
             "times; `paired` is the median over rounds that time the peer and the variant in turn, the ratio taken "
             "within each round (peers that render in this process only), and is the figure to quote on a shared "
             "machine:\n\n| scene | view | peer | peer ms | peer RMSE | renderer | settings | ms | RMSE | ratio | paired "
             "(rounds x frames) |\n"
             "|---|---|---|---|---|---|---|---|---|---|---|\n";
        for (const PeerRatio& p : r.ratios) {
            o << "| " << p.scene << " | " << p.view << " | " << p.peer << " | " << fixed(p.peerMs, 1) << " | "
              << sci(p.peerRmse) << " | "
              << p.renderer << " | " << p.settings << " | " << fixed(p.volscopeMs, 1) << " | " << sci(p.volscopeRmse)
              << " | " << fixed(p.ratio, 3) << " | ";
            if (p.pairedRounds > 0)
                o << fixed(p.pairedRatio, 3) << " (" << p.pairedRounds << " x " << p.pairedFramesPerRound << ")";
            else
                o << "not paired";
            o << " |\n";
        }
    }
    bool accurateHeader = false;
    for (const Measurement& peer : r.measurements) {
        if (!peer.peer) continue;
        for (const auto& [renderer, m] : fastestVariantsWithin(r, peer, kAccurateRmse)) {
            if (!accurateHeader) {
                o << "\nEach renderer's fastest variant within " << kAccurateRmse
                  << " RMSE of the reference against each peer in the same cell, whatever the peer's own error "
                     "(peer / renderer > 1: volscope is faster):\n\n| scene | view | peer | peer ms | peer RMSE | "
                     "renderer | settings | ms | RMSE | peer / renderer |\n|---|---|---|---|---|---|---|---|---|---|\n";
                accurateHeader = true;
            }
            o << "| " << peer.scene << " | " << peer.view << " | " << peer.renderer << " " << peer.settings << " | "
              << fixed(peer.medianMs, 1) << " | " << sci(peer.rmse) << " | " << renderer << " | " << m->settings
              << " | " << fixed(m->medianMs, 1) << " | " << sci(m->rmse) << " | "
              << fixed(peer.medianMs / m->medianMs, 2) << " |\n";
        }
    }
    for (const std::string& m : r.messages) o << "\nNote: " << m << "\n";
    return o.str();
}

void writeResults(const BenchResults& r, const BenchConfig& c) {
    const std::filesystem::path& out = c.output;
    writeText(out / "records.jsonl", recordsJsonl(r, c));
    writeText(out / "results.csv", resultsCsv(r));
    writeText(out / "skips.csv", skipsCsv(r));
    writeText(out / "latency.csv", latencyCsv(r));
    writeText(out / "ratios.csv", ratiosCsv(r));
    writeText(out / "results.json", resultsJson(r, c));
    writeText(out / "summary.md", summaryMarkdown(r, c));
    if (!c.plot) return;
    const std::filesystem::path script = std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "scripts/bench_plot.py";
    const std::string command = "/usr/bin/python3 '" + script.string() + "' '" + (out / "results.csv").string() +
                                "' '" + (out / "plot.png").string() + "'";
    if (std::system(command.c_str()) != 0)
        std::fprintf(stderr, "volscope bench: no plot (scripts/bench_plot.py needs python3-matplotlib); the CSV is "
                             "written\n");
}

}  // namespace volscope::bench
