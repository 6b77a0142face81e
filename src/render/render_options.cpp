#include "render/render_options.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <tuple>
#include <utility>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/volume.h"

namespace volscope {

using nlohmann::json;

namespace {

constexpr int kMaxImageSide = 16384;

// Builders for the table's entries: the field an option edits, as a function of the config.
RenderOption entry(std::string name, std::string key, OptionType type, std::string help, std::string renderers) {
    RenderOption o;
    o.name = std::move(name);
    o.sessionKey = std::move(key);
    o.type = type;
    o.help = std::move(help);
    o.renderers = std::move(renderers);
    return o;
}

template <class Field>
RenderOption flag(std::string name, std::string key, std::string help, std::string renderers, Field field) {
    RenderOption o = entry(std::move(name), std::move(key), OptionType::Flag, std::move(help), std::move(renderers));
    o.get = [field](const RenderConfig& c) { return OptionValue(field(const_cast<RenderConfig&>(c))); };
    o.set = [field](RenderConfig& c, const OptionValue& v) { field(c) = std::get<bool>(v); };
    return o;
}

template <class Field>
RenderOption real(std::string name, std::string key, std::string help, std::string renderers, double min, double max,
                  Field field) {
    RenderOption o = entry(std::move(name), std::move(key), OptionType::Real, std::move(help), std::move(renderers));
    o.min = min;
    o.max = max;
    o.get = [field](const RenderConfig& c) { return OptionValue(double(field(const_cast<RenderConfig&>(c)))); };
    o.set = [field](RenderConfig& c, const OptionValue& v) { field(c) = std::get<double>(v); };
    return o;
}

template <class Field>
RenderOption integer(std::string name, std::string key, std::string help, std::string renderers, double min,
                     double max, Field field) {
    RenderOption o = entry(std::move(name), std::move(key), OptionType::Integer, std::move(help), std::move(renderers));
    o.min = min;
    o.max = max;
    o.get = [field](const RenderConfig& c) { return OptionValue(std::int64_t(field(const_cast<RenderConfig&>(c)))); };
    o.set = [field](RenderConfig& c, const OptionValue& v) {
        using T = std::remove_reference_t<decltype(field(c))>;
        field(c) = T(std::get<std::int64_t>(v));
    };
    return o;
}

RenderOption choice(std::string name, std::string key, std::string help, std::string renderers,
                    std::vector<std::string> choices, std::function<std::string(const RenderConfig&)> get,
                    std::function<void(RenderConfig&, const std::string&)> set) {
    RenderOption o = entry(std::move(name), std::move(key), OptionType::Choice, std::move(help), std::move(renderers));
    o.choices = std::move(choices);
    o.get = [get](const RenderConfig& c) { return OptionValue(get(c)); };
    o.set = [set](RenderConfig& c, const OptionValue& v) { set(c, std::get<std::string>(v)); };
    return o;
}

// A flag that sets a second renderer's field too (its getter reads the first's).
template <class Field>
RenderOption both(RenderOption o, Field second) {
    o.set = [first = o.set, second](RenderConfig& c, const OptionValue& v) {
        first(c, v);
        second(c) = std::get<bool>(v);
    };
    return o;
}

RenderOption experimental(RenderOption o) {
    o.experimental = true;
    return o;
}

RenderOption remakes(RenderOption o) {
    o.remakesRenderer = true;
    return o;
}

// The shortest text that reads back as the same double (0.125, 1000), as io's formatNumber writes numbers.
std::string formatReal(double v) {
    char buffer[64];
    const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
    return ec == std::errc() ? std::string(buffer, end) : std::to_string(v);
}

// Clip planes as --clip-plane writes them: "x,y,z,nx,ny,nz" each, ";" between them, "none" for none.
std::string formatPlanes(const std::vector<ClipPlane>& planes) {
    if (planes.empty()) return "none";
    std::string s;
    for (const ClipPlane& p : planes) {
        if (!s.empty()) s += ";";
        for (int i = 0; i < 6; ++i) s += (i ? "," : "") + formatReal(i < 3 ? p.point[i] : p.normal[i - 3]);
    }
    return s;
}

std::vector<ClipPlane> parsePlanes(const std::string& text, const std::string& where) {
    std::vector<ClipPlane> planes;
    if (text == "none") return planes;
    std::size_t at = 0;
    while (at <= text.size()) {
        const std::size_t end = std::min(text.find(';', at), text.size());
        const std::string one = text.substr(at, end - at);
        double v[6];
        const char* p = one.c_str();
        int n = 0;
        for (; n < 6; ++n) {
            char* next = nullptr;
            v[n] = std::strtod(p, &next);
            if (next == p || !std::isfinite(v[n])) break;
            p = next;
            if (n < 5 && *p++ != ',') break;
        }
        const glm::dvec3 normal(v[3], v[4], v[5]);
        if (n != 6 || *p != '\0')
            throw UsageError(where + " must be x,y,z,nx,ny,nz: a point and a normal in patient LPS mm, six finite "
                             "numbers, got '" + one + "'");
        if (normal == glm::dvec3(0.0)) throw UsageError(where + " needs a non-zero normal, got '" + one + "'");
        planes.push_back({glm::dvec3(v[0], v[1], v[2]), normal});
        at = end + 1;
    }
    if (int(planes.size()) > kMaxClipPlanes)
        throw UsageError(where + ": at most " + std::to_string(kMaxClipPlanes) + " clip planes, got " +
                         std::to_string(planes.size()));
    return planes;
}

std::vector<RenderOption> makeTable() {
    std::vector<RenderOption> t;
    RenderOption size = entry("size", "size", OptionType::Size, "Image size WxH in pixels", "");
    size.min = 1;
    size.max = kMaxImageSide;
    size.get = [](const RenderConfig& c) {
        return OptionValue(std::to_string(c.settings.width) + "x" + std::to_string(c.settings.height));
    };
    size.set = [](RenderConfig& c, const OptionValue& v) {
        const std::string& s = std::get<std::string>(v);
        const auto x = s.find('x');
        c.settings.width = std::stoi(s.substr(0, x));
        c.settings.height = std::stoi(s.substr(x + 1));
    };
    t.push_back(size);

    std::vector<std::string> modes;
    for (CompositeMode m : {CompositeMode::Composite, CompositeMode::Mip, CompositeMode::MinIp, CompositeMode::Average})
        modes.push_back(compositeModeName(m));
    t.push_back(choice(
        "mode", "mode", "How a ray's samples combine (slice: composite only; fourier: average only)", "", modes,
        [](const RenderConfig& c) { return compositeModeName(c.settings.mode); },
        [](RenderConfig& c, const std::string& v) { c.settings.mode = *parseCompositeMode(v); }));
    // Quality levels (quality_levels.h), before every knob a level sets: applied in the table's order, the options
    // given with it then override the level's (the command line, and sessions: renderConfigFromJson reads it first).
    std::vector<std::string> levels;
    for (QualityLevel level : kQualityLevels) levels.emplace_back(qualityLevelName(level));
    t.push_back(remakes(choice(
        "quality", "quality",
        "Trade time for error: each renderer's knobs for the level (draft: a preview, high: nearest the reference)",
        "", levels, [](const RenderConfig& c) { return std::string(qualityLevelName(c.quality)); },
        [](RenderConfig& c, const std::string& v) { applyQualityLevel(c, *parseQualityLevel(v)); })));
    // Shear-warp deluxe (shearwarp/post_classified.h, Sweeney & Mueller 2002).
    t.push_back(remakes(flag("post-classified", "postClassified",
                             "Classify and shade samples interpolated from values (shear-warp deluxe; parallel views)",
                             "shearwarp", [](RenderConfig& c) -> bool& { return c.options.shearWarp.postClassified; })));
    t.push_back(remakes(integer("intermediate-slices", "intermediateSlices",
                                "Samples per voxel slice, interpolated between slices (needs --post-classified)",
                                "shearwarp", 1, 16,
                                [](RenderConfig& c) -> int& { return c.options.shearWarp.intermediateSlices; })));
    t.push_back(remakes(real("matched-sampling", "matchedSampling",
                             "On zoom, intermediate pixels per final pixel (0: off, 1: matched; needs --post-classified)",
                             "shearwarp", 0.0, 4.0,
                             [](RenderConfig& c) -> double& { return c.options.shearWarp.matchedSampling; })));
    // The upper end is a sample every 1000 voxels: coarser says nothing of the volume. The lower end is per volume
    // (checkSampleCount), since what overflows is a ray's sample count.
    RenderOption step = real("step", "step", "Sample spacing along a ray, in voxels of the smallest spacing",
                             "raymarch, slice, reference", 0.0, 1000.0,
                             [](RenderConfig& c) -> double& { return c.settings.stepVoxels; });
    step.minOpen = true;
    t.push_back(step);
    t.push_back(flag("early-termination", "earlyTermination",
                     "Stop a ray once its opacity reaches --termination-alpha (off by default for the reference)", "",
                     [](RenderConfig& c) -> bool& { return c.settings.earlyTermination; }));
    RenderOption terminationAlpha =
        real("termination-alpha", "terminationAlpha", "The opacity at which early termination stops a ray", "", 0.0,
             1.0, [](RenderConfig& c) -> double& { return c.settings.terminationAlpha; });
    // 0 would call the empty background opaque (and shear-warp's opaque-pixel links would run past the image).
    terminationAlpha.minOpen = true;
    t.push_back(terminationAlpha);
    t.push_back(integer("threads", "threads", "Worker threads (0: all cores); the image does not depend on it",
                        "reference, shearwarp, splat, fourier", 0, 4096,
                        [](RenderConfig& c) -> int& { return c.settings.threads; }));
    t.push_back(integer("seed", "seed", "Seed of the jitter", "raymarch", 0, 9007199254740992.0 /* 2^53: exact in a session's JSON */,
                        [](RenderConfig& c) -> std::uint64_t& { return c.settings.seed; }));
    // Drawn onto the finished image (core/legend.h), by the CPU, whatever the renderer.
    t.push_back(flag("legend", "legend",
                     "Draw a colour bar (the TF against the volume's values) and a scale bar (mm, parallel projection)",
                     "", [](RenderConfig& c) -> bool& { return c.settings.legend; }));
    // Two renderers' knobs under one option: the ray-marcher's field is read, both are set.
    t.push_back(remakes(both(flag("empty-space-skipping", "emptySpaceSkipping",
                                  "Leap over (draw no polygons in) bricks the transfer function makes empty",
                                  "raymarch, slice",
                                  [](RenderConfig& c) -> bool& { return c.options.raymarch.emptySpaceSkipping; }),
                             [](RenderConfig& c) -> bool& { return c.options.slicing.emptySpaceSkipping; })));
    t.push_back(remakes(flag("jitter", "jitter", "Jitter ray starts against wood-grain artefacts (seeded by --seed)",
                             "raymarch", [](RenderConfig& c) -> bool& { return c.options.raymarch.jitter; })));
    t.push_back(remakes(both(flag("preintegration", "preintegration",
                                  "Pre-integrated classification of a 1D transfer function (Engel, Kraus & Ertl 2001)",
                                  "raymarch, slice",
                                  [](RenderConfig& c) -> bool& { return c.options.raymarch.preintegration; }),
                             [](RenderConfig& c) -> bool& { return c.options.slicing.preintegration; })));
    // Bricked GPU volumes (gl/brick_pool.h), both GL renderers: the budget, and the hooks that force bricks.
    for (auto [name, key, help, min, max, member] :
         {std::tuple{"gpu-memory", "gpuMemory", "GPU memory for the volume's bricks, MiB (0: from the GL, or half the RAM)",
                     0.0, double(gl::kMaxGpuMemoryMib), &gl::BrickingOptions::gpuMemoryMib},
          std::tuple{"brick-size", "brickSize", "Cut the volume into bricks of this edge (0: only when it needs)", 0.0,
                     4096.0, &gl::BrickingOptions::brickSize},
          std::tuple{"texture-limit", "textureLimit", "Use a 3D-texture limit below the GL's (0: the GL's)", 0.0,
                     65536.0, &gl::BrickingOptions::textureLimit}}) {
        const auto field = member;  // a structured binding cannot be captured before C++20's clang 16
        RenderOption o = integer(name, key, help, "raymarch, slice", min, max,
                                 [field](RenderConfig& c) -> int& { return c.options.raymarch.bricking.*field; });
        o.set = [field](RenderConfig& c, const OptionValue& v) {
            c.options.raymarch.bricking.*field = c.options.slicing.bricking.*field = int(std::get<std::int64_t>(v));
        };
        t.push_back(std::string(name) == "gpu-memory" ? remakes(o) : experimental(remakes(o)));
    }
    t.push_back(experimental(remakes(both(
        flag("whole-volume-level", "wholeVolumeLevel",
             "Past the budget, draw the whole volume from one pyramid level, not mixed levels per brick", "raymarch, slice",
             [](RenderConfig& c) -> bool& { return c.options.raymarch.bricking.wholeVolumeLevel; }),
        [](RenderConfig& c) -> bool& { return c.options.slicing.bricking.wholeVolumeLevel; }))));
    // RaymarchOptions::filtering: the texture unit's weights are quantised on GPUs (NVIDIA: 8 fractional bits).
    static constexpr std::pair<RaymarchOptions::Filtering, const char*> kFilterings[] = {
        {RaymarchOptions::Filtering::Auto, "auto"},
        {RaymarchOptions::Filtering::Exact, "exact"},
        {RaymarchOptions::Filtering::Hardware, "hardware"}};
    t.push_back(remakes(choice(
        "filtering", "filtering",
        "How samples are interpolated: exact (by hand, as the reference), hardware (the texture unit), or auto "
        "(hardware where this context's filtering measures exact)",
        "raymarch", {"auto", "exact", "hardware"},
        [](const RenderConfig& c) {
            for (const auto& [f, name] : kFilterings)
                if (f == c.options.raymarch.filtering) return std::string(name);
            return std::string("auto");
        },
        [](RenderConfig& c, const std::string& v) {
            for (const auto& [f, name] : kFilterings)
                if (v == name) c.options.raymarch.filtering = f;
        })));
    RenderOption backToFront = entry("back-to-front", "backToFront", OptionType::Flag,
                                     "Blend planes back to front (front to back, the default, allows early termination)",
                                     "slice");
    backToFront.get = [](const RenderConfig& c) {
        return OptionValue(c.options.slicing.blendOrder == SlicingOptions::BlendOrder::BackToFront);
    };
    backToFront.set = [](RenderConfig& c, const OptionValue& v) {
        c.options.slicing.blendOrder =
            std::get<bool>(v) ? SlicingOptions::BlendOrder::BackToFront : SlicingOptions::BlendOrder::FrontToBack;
    };
    t.push_back(remakes(backToFront));
    RenderOption threshold = real("opacity-threshold", "opacityThreshold",
                                  "Voxels of opacity at or below this are skipped", "shearwarp", 0.0, 1.0,
                                  [](RenderConfig& c) -> double& { return c.options.shearWarp.opacityThreshold; });
    threshold.maxOpen = true;
    t.push_back(remakes(threshold));
    // The splat ranges are the renderer's own (splat_renderer.cpp): below 0.5 voxel a kernel leaves gaps.
    t.push_back(remakes(real("splat-radius", "splatRadius", "Gaussian kernel radius, voxels", "splat", 0.5, 4.0,
                             [](RenderConfig& c) -> double& { return c.options.splat.radius; })));
    t.push_back(remakes(real("splat-sigma", "splatSigma", "Gaussian sigma, voxels (at most the radius)", "splat", 0.1,
                             4.0, [](RenderConfig& c) -> double& { return c.options.splat.sigma; })));
    t.push_back(remakes(real("splat-sheet", "splatSheet",
                             "Sheet-buffer slab thickness, voxels of the smallest spacing", "splat", 0.05, 4.0,
                             [](RenderConfig& c) -> double& { return c.options.splat.sheetVoxels; })));
    std::vector<std::string> filters;
    for (SpectrumFilter f : {SpectrumFilter::Linear, SpectrumFilter::Keys, SpectrumFilter::Lanczos3})
        filters.emplace_back(spectrumFilterName(f));
    t.push_back(remakes(choice(
        "fourier-filter", "fourierFilter", "Spectrum resampling filter", "fourier", filters,
        [](const RenderConfig& c) { return std::string(spectrumFilterName(c.options.fourier.filter)); },
        [](RenderConfig& c, const std::string& v) { c.options.fourier.filter = *parseSpectrumFilter(v); })));
    t.push_back(remakes(real("fourier-padding", "fourierPadding", "Zero padding, times each dimension", "fourier", 1.0,
                             4.0, [](RenderConfig& c) -> double& { return c.options.fourier.padding; })));
    // The viewer's preview (app/render_scheduler.h, choosePreview): 100 ms, ten frames a second while dragging, twice
    // the five that issue 26 asks of a clinical CT on llvmpipe; 10 ms is below a display frame's refresh budget.
    t.push_back(real("interactive-frame-ms", "interactiveFrameMs",
                     "The viewer's frame-time target while dragging: picks the preview's renderer and resolution from "
                     "the frames measured (renders from the command line take no preview)",
                     "", 10.0, 10000.0, [](RenderConfig& c) -> double& { return c.interactiveFrameMs; }));
    // Volumetric shadows (issue 28): the renderers listed draw them; the command line refuses the others.
    t.push_back(flag("shadows", "shadows",
                     "Shadow each sample by the material between it and the light (composite mode, shaded TFs)",
                     "reference, slice, raymarch", [](RenderConfig& c) -> bool& { return c.settings.shadows; }));
    // The light's strength (core/optics.h, Lighting): shadows leave only the ambient term in the shade, which ct-bone's
    // 0.1 makes nearly black; --ambient raises it. Up to 10: the preset's coefficient times that stays a display's
    // range for the bundled presets (ambient 0.1 to 0.2). Translucency weighs the forward-scattered light in [0, 1].
    t.push_back(real("light-intensity", "lightIntensity",
                     "Brightness of the light: scales its colour, every term it lights", "",
                     0.0, 10.0, [](RenderConfig& c) -> double& { return c.settings.lighting.intensity; }));
    t.push_back(real("ambient", "ambient",
                     "Times the preset's ambient term: light that reaches every sample, in shadow or not", "",
                     0.0, 10.0,
                     [](RenderConfig& c) -> double& { return c.settings.lighting.ambient; }));
    t.push_back(real("translucency", "translucency",
                     "Forward-scattered light through translucent material, tinted by its colour (Kniss et al. 2003; "
                     "with --shadows)",
                     "reference, slice, raymarch", 0.0, 1.0,
                     [](RenderConfig& c) -> double& { return c.settings.lighting.translucency; }));
    t.push_back(experimental(remakes(integer(
        "light-buffer", "lightBuffer", "Half-angle slicing's light buffer, texels on its longer side", "slice", 16,
        8192, [](RenderConfig& c) -> int& { return c.options.slicing.lightBufferSize; }))));
    t.push_back(experimental(remakes(real(
        "shadow-batch", "shadowBatch",
        "Half-angle slicing's voxels along the light between two light-buffer updates (0: every plane)", "slice", 0.0,
        16.0, [](RenderConfig& c) -> double& { return c.options.slicing.shadowBatchVoxels; }))));
    t.push_back(experimental(remakes(integer(
        "near-shadow", "nearShadow", "The ray-marcher's short shadow ray before the light volume, voxels", "raymarch",
        0, 16, [](RenderConfig& c) -> int& { return c.options.raymarch.nearShadowVoxels; }))));
    // Measurements only (docs/BENCHMARKS.md, "Slicing"): both are slower or less exact than the defaults.
    RenderOption eightBit = entry("8-bit-target", "eightBitTarget", OptionType::Flag,
                                  "Blend into RGBA8 instead of RGBA32F, to measure what it costs", "slice");
    eightBit.get = [](const RenderConfig& c) { return OptionValue(!c.options.slicing.floatTarget); };
    eightBit.set = [](RenderConfig& c, const OptionValue& v) { c.options.slicing.floatTarget = !std::get<bool>(v); };
    t.push_back(experimental(remakes(eightBit)));
    t.push_back(experimental(remakes(choice(
        "slice-proxy", "sliceProxy", "Proxy polygons made on the cpu or in the vertex shader (Rezk-Salama & Kolb 2005)",
        "slice", {"cpu", "vertex"},
        [](const RenderConfig& c) { return std::string(sliceProxyName(c.options.slicing.proxy)); },
        [](RenderConfig& c, const std::string& v) { c.options.slicing.proxy = *parseSliceProxy(v); }))));
    // Clipping planes (Scene::clipPlanes): every renderer that samples rays clips them; fourier cannot (its
    // projection is of the whole volume's spectrum) and refuses them.
    RenderOption clip = entry("clip-plane", "clipPlanes", OptionType::Planes,
                              "A clipping plane x,y,z,nx,ny,nz: a point and a normal in patient LPS mm; the half the "
                              "normal points into is kept (repeat for up to 6)",
                              "reference, raymarch, slice, shearwarp, splat");
    clip.get = [](const RenderConfig& c) { return OptionValue(formatPlanes(c.clipPlanes)); };
    clip.set = [](RenderConfig& c, const OptionValue& v) {
        c.clipPlanes = parsePlanes(std::get<std::string>(v), "--clip-plane");
    };
    t.push_back(clip);
    return t;
}

std::string rangeText(const RenderOption& o) {
    return std::string(o.minOpen ? "(" : "[") + formatReal(o.min) + ", " + formatReal(o.max) + (o.maxOpen ? ")" : "]");
}

std::string choicesText(const RenderOption& o) {
    std::string s;
    for (const std::string& c : o.choices) s += (s.empty() ? "" : ", ") + c;
    return s;
}

[[noreturn]] void refuse(const std::string& where, const std::string& expected, const std::string& got) {
    throw UsageError(where + " must be " + expected + ", got '" + got + "'");
}

}  // namespace

bool RenderOption::appliesTo(std::string_view renderer) const {
    if (renderers.empty()) return true;
    std::string_view rest = renderers;
    while (!rest.empty()) {
        const auto comma = rest.find(',');
        std::string_view item = rest.substr(0, comma);
        while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
        if (item == renderer) return true;
        if (comma == std::string_view::npos) break;
        rest.remove_prefix(comma + 1);
    }
    return false;
}

std::span<const RenderOption> renderOptions() {
    static const std::vector<RenderOption> table = makeTable();
    return table;
}

const RenderOption* findRenderOption(std::string_view nameOrKey) {
    for (const RenderOption& o : renderOptions())
        if (o.name == nameOrKey || o.sessionKey == nameOrKey) return &o;
    return nullptr;
}

OptionValue checkValue(const RenderOption& o, const OptionValue& value, const std::string& where) {
    switch (o.type) {
        case OptionType::Flag:
            if (!std::holds_alternative<bool>(value)) refuse(where, "true or false", formatValue(o, value));
            return value;
        case OptionType::Integer: {
            std::int64_t n = 0;
            if (const auto* i = std::get_if<std::int64_t>(&value)) n = *i;
            else if (const auto* d = std::get_if<double>(&value); d && std::isfinite(*d) && *d == std::floor(*d) &&
                                                                 std::fabs(*d) < 9e18)
                n = std::int64_t(*d);
            else refuse(where, "a whole number in " + rangeText(o), formatValue(o, value));
            if (double(n) < o.min || double(n) > o.max)
                refuse(where, "a whole number in " + rangeText(o), std::to_string(n));
            return n;
        }
        case OptionType::Real: {
            double d = 0.0;
            if (const auto* r = std::get_if<double>(&value)) d = *r;
            else if (const auto* i = std::get_if<std::int64_t>(&value)) d = double(*i);
            else refuse(where, "a number in " + rangeText(o), formatValue(o, value));
            const bool inRange = (o.minOpen ? d > o.min : d >= o.min) && (o.maxOpen ? d < o.max : d <= o.max);
            if (!std::isfinite(d) || !inRange) refuse(where, "a finite number in " + rangeText(o), formatReal(d));
            return d;
        }
        case OptionType::Choice: {
            const auto* s = std::get_if<std::string>(&value);
            if (!s || std::find(o.choices.begin(), o.choices.end(), *s) == o.choices.end())
                refuse(where, "one of " + choicesText(o), formatValue(o, value));
            return value;
        }
        case OptionType::Size: {
            const auto* s = std::get_if<std::string>(&value);
            int w = 0, h = 0;
            if (s) {
                const auto x = s->find_first_of("xX");
                const char* end = s->data() + s->size();
                if (x != std::string::npos) {
                    const auto a = std::from_chars(s->data(), s->data() + x, w);
                    const auto b = std::from_chars(s->data() + x + 1, end, h);
                    if (a.ptr != s->data() + x || b.ptr != end || a.ec != std::errc() || b.ec != std::errc()) w = h = 0;
                }
            }
            if (w < 1 || h < 1 || w > o.max || h > o.max)
                refuse(where, "WxH with each 1.." + std::to_string(int(o.max)), formatValue(o, value));
            return std::to_string(w) + "x" + std::to_string(h);
        }
        case OptionType::Planes: {
            const auto* s = std::get_if<std::string>(&value);
            if (!s) refuse(where, "x,y,z,nx,ny,nz", formatValue(o, value));
            return formatPlanes(parsePlanes(*s, where));
        }
    }
    return value;
}

std::string formatValue(const RenderOption& o, const OptionValue& value) {
    if (const auto* b = std::get_if<bool>(&value)) return o.type == OptionType::Flag ? (*b ? "on" : "off") : (*b ? "true" : "false");
    if (const auto* i = std::get_if<std::int64_t>(&value)) return std::to_string(*i);
    if (const auto* d = std::get_if<double>(&value)) return formatReal(*d);
    return std::get<std::string>(value);
}

OptionValue parseValue(const RenderOption& o, std::string_view text) {
    const std::string where = o.flagName();
    const std::string s(text);
    switch (o.type) {
        case OptionType::Flag:
            if (s == "on" || s == "true" || s == "1") return true;
            if (s == "off" || s == "false" || s == "0") return false;
            refuse(where, "on or off", s);
        case OptionType::Integer: {
            std::int64_t n = 0;
            const auto r = std::from_chars(s.data(), s.data() + s.size(), n);
            if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size())
                refuse(where, "a whole number in " + rangeText(o), s);
            return checkValue(o, n, where);
        }
        case OptionType::Real: {
            char* end = nullptr;
            const double d = std::strtod(s.c_str(), &end);
            if (s.empty() || end != s.c_str() + s.size()) refuse(where, "a number in " + rangeText(o), s);
            return checkValue(o, d, where);
        }
        case OptionType::Choice:
        case OptionType::Size:
        case OptionType::Planes: return checkValue(o, s, where);
    }
    return s;
}

std::string describeOption(const RenderOption& o) {
    std::string d;
    if (!o.renderers.empty()) d += "Renderers: " + o.renderers + ". ";
    if (o.type == OptionType::Real || o.type == OptionType::Integer) d += "In " + rangeText(o) + ". ";
    if (o.type == OptionType::Choice) d += "One of " + choicesText(o) + ". ";
    if (o.experimental) d += "Experimental: for measurements, may change or go. ";
    d += "Default " + formatValue(o, o.get(RenderConfig{})) + ".";
    return d;
}

void setOption(RenderConfig& config, const RenderOption& option, std::string_view text) {
    option.set(config, parseValue(option, text));
}

void setOption(RenderConfig& config, const RenderOption& option, const json& value, const std::string& where) {
    OptionValue v;
    if (value.is_boolean()) v = value.get<bool>();
    else if (value.is_number_integer()) v = value.get<std::int64_t>();
    else if (value.is_number()) v = value.get<double>();
    else if (value.is_string()) v = value.get<std::string>();
    else if (option.type == OptionType::Planes && value.is_array()) {
        // [{"point": [x,y,z], "normal": [nx,ny,nz]}, ...], as renderConfigToJson writes them.
        std::string planes;
        for (const json& p : value) {
            if (!p.is_object() || !p.contains("point") || !p.contains("normal"))
                throw UsageError(where + ": each clip plane must be {\"point\": [x,y,z], \"normal\": [nx,ny,nz]}, "
                                 "found " + p.dump());
            std::string one;
            for (const char* key : {"point", "normal"}) {
                const json& xyz = p[key];
                if (!xyz.is_array() || xyz.size() != 3)
                    throw UsageError(where + "." + key + " must be 3 numbers, found " + xyz.dump());
                for (const json& n : xyz) {
                    if (!n.is_number()) throw UsageError(where + "." + key + " must be 3 numbers, found " + xyz.dump());
                    one += (one.empty() ? "" : ",") + formatReal(n.get<double>());
                }
            }
            planes += (planes.empty() ? "" : ";") + one;
        }
        v = planes.empty() ? std::string("none") : planes;
    } else throw UsageError(where + ": expected a number, true/false or a string, found " + value.dump());
    option.set(config, checkValue(option, v, where));
}

json renderConfigToJson(const RenderConfig& config) {
    json j = json::object();
    for (const RenderOption& o : renderOptions()) {
        const OptionValue v = o.get(config);
        if (o.type == OptionType::Size) {
            j["width"] = config.settings.width;
            j["height"] = config.settings.height;
        } else if (o.type == OptionType::Planes) {
            json planes = json::array();
            for (const ClipPlane& p : config.clipPlanes)
                planes.push_back({{"point", {p.point.x, p.point.y, p.point.z}},
                                  {"normal", {p.normal.x, p.normal.y, p.normal.z}}});
            j[o.sessionKey] = planes;
        } else if (const auto* b = std::get_if<bool>(&v)) j[o.sessionKey] = *b;
        else if (const auto* i = std::get_if<std::int64_t>(&v)) j[o.sessionKey] = *i;
        else if (const auto* d = std::get_if<double>(&v)) j[o.sessionKey] = *d;
        else j[o.sessionKey] = std::get<std::string>(v);
    }
    return j;
}

void renderConfigFromJson(const json& object, RenderConfig& config, const std::string& where) {
    if (!object.is_object()) throw UsageError(where + ": must be a JSON object");
    // The quality level first: the knobs written beside it override it, as on the command line.
    if (const auto q = object.find("quality"); q != object.end())
        setOption(config, *findRenderOption("quality"), *q, where + ".quality");
    for (const auto& [key, value] : object.items()) {
        if (key == "quality") continue;
        const std::string at = where + "." + key;
        if (key == "width" || key == "height") {
            const std::int64_t n = value.is_number_integer() ? value.get<std::int64_t>() : 0;
            if (n < 1 || n > kMaxImageSide) throw UsageError(at + " must be a whole number 1.." + std::to_string(kMaxImageSide));
            const int other = key == "width" ? config.settings.height : config.settings.width;
            const std::string size = key == "width" ? std::to_string(n) + "x" + std::to_string(other)
                                                    : std::to_string(other) + "x" + std::to_string(n);
            const RenderOption& o = *findRenderOption("size");
            o.set(config, checkValue(o, size, at));
            continue;
        }
        const RenderOption* o = findRenderOption(key);
        if (!o || o->sessionKey != key || o->type == OptionType::Size) {
            std::string known = "width, height";
            for (const RenderOption& k : renderOptions())
                if (k.type != OptionType::Size) known += ", " + k.sessionKey;
            throw UsageError(at + ": unknown render option (known: " + known + ")");
        }
        setOption(config, *o, value, at);
    }
}

void checkSampleCount(const RenderSettings& settings, const VolumeGeometry& geometry) {
    // placeSamples (core/sampling.h, shaders/sampling.glsl) counts a ray's samples in an int, and the GLSL's
    // float(fullSteps) * step is exact only up to 2^24.
    constexpr double kMaxSamplesPerRay = 16777216.0;
    const double chord = glm::length(glm::dvec3(geometry.dims) * geometry.spacing);
    const double samples = chord / (settings.stepVoxels * geometry.smallestSpacing());
    if (!(samples <= kMaxSamplesPerRay)) {
        char text[256];
        std::snprintf(text, sizeof text,
                      "--step %g is too fine for this volume: a ray across it would take %.3g samples, more than 2^24 "
                      "(the most a float counts exactly)",
                      settings.stepVoxels, samples);
        throw UsageError(text);
    }
}

}  // namespace volscope
