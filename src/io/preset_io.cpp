#include "io/preset_io.h"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <pugixml.hpp>

#include "core/error.h"
#include "io/atomic_write.h"

namespace volscope {

using nlohmann::json;

namespace {

double number(const json& j, const std::string& where) {
    if (!j.is_number()) throw UsageError(where + ": expected a number, found " + j.dump());
    return j.get<double>();
}

const json& arrayField(const json& object, const char* key, const std::string& where) {
    const json& a = object.at(key);
    if (!a.is_array()) throw UsageError(where + ": '" + key + "' must be an array");
    return a;
}

std::vector<double> rowOf(const json& row, std::size_t width, const std::string& where) {
    if (!row.is_array() || row.size() != width)
        throw UsageError(where + ": expected rows of " + std::to_string(width) + " numbers, found " + row.dump());
    std::vector<double> out;
    for (const json& v : row) out.push_back(number(v, where));
    return out;
}

std::vector<ScalarPoint> scalarPoints(const json& object, const char* key, const std::string& where) {
    std::vector<ScalarPoint> points;
    if (!object.contains(key)) return points;
    for (const json& row : arrayField(object, key, where)) {
        const auto r = rowOf(row, 2, where + ": " + key);
        points.push_back({r[0], r[1]});
    }
    return points;
}

TfWidget::Shape parseShape(const std::string& s, const std::string& where) {
    if (s == "triangle") return TfWidget::Shape::Triangle;
    if (s == "rectangle") return TfWidget::Shape::Rectangle;
    if (s == "gaussian") return TfWidget::Shape::Gaussian;
    throw UsageError(where + ": unknown widget shape '" + s + "' (triangle, rectangle, gaussian)");
}

const char* shapeName(TfWidget::Shape s) {
    switch (s) {
        case TfWidget::Shape::Triangle: return "triangle";
        case TfWidget::Shape::Rectangle: return "rectangle";
        case TfWidget::Shape::Gaussian: return "gaussian";
    }
    return "triangle";
}

// "N v1 ... vN" as Slicer writes its arrays.
std::vector<double> slicerArray(const char* text, std::size_t tupleSize, const std::string& where) {
    std::istringstream in(text ? text : "");
    std::size_t count = 0;
    if (!(in >> count)) return {};
    std::vector<double> values;
    double v;
    while (values.size() < count && in >> v) values.push_back(v);
    if (values.size() != count || count % tupleSize != 0)
        throw DamagedFile(where, "array declares " + std::to_string(count) + " values but holds " +
                                     std::to_string(values.size()) + " (or not a multiple of " +
                                     std::to_string(tupleSize) + ")");
    return values;
}

std::string readText(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) throw FileError(path, "no such file");
    if (std::filesystem::file_size(path, ec) > (64u << 20)) throw DamagedFile(path, "larger than 64 MiB");
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    if (!in && !in.eof()) throw FileError(path, "cannot read");
    return s.str();
}

}  // namespace

Preset presetFromJson(const json& j, const std::string& where) {
    if (!j.is_object()) throw UsageError(where + ": a preset must be a JSON object");
    Preset p;
    TransferFunction& tf = p.transferFunction;
    try {
        tf.name = j.value("name", std::string());
        p.description = j.value("description", std::string());
        if (j.contains("color"))
            for (const json& row : arrayField(j, "color", where)) {
                const auto r = rowOf(row, 4, where + ": color");
                tf.colorPoints.push_back({r[0], {r[1], r[2], r[3]}});
            }
        tf.opacityPoints = scalarPoints(j, "opacity", where);
        tf.gradientOpacityPoints = scalarPoints(j, "gradientOpacity", where);
        if (j.contains("widgets"))
            for (const json& w : arrayField(j, "widgets", where)) {
                TfWidget widget;
                widget.shape = parseShape(w.value("shape", std::string("triangle")), where);
                widget.center = w.value("center", 0.0);
                widget.width = w.value("width", 1.0);
                widget.height = w.value("height", 1.0);
                widget.shear = w.value("shear", 0.0);
                widget.gradientMin = w.value("gradientMin", 0.0);
                widget.gradientCenter = w.value("gradientCenter", 0.0);
                widget.opacity = w.value("opacity", 1.0);
                // The third axis (absent in older files: no emphasis).
                widget.boundaryEmphasis = w.value("boundaryEmphasis", 0.0);
                widget.secondDerivativeWidth = w.value("secondDerivativeWidth", widget.secondDerivativeWidth);
                if (w.contains("color")) {
                    const auto c = rowOf(w["color"], 3, where + ": widget color");
                    widget.rgb = {c[0], c[1], c[2]};
                }
                tf.widgets.push_back(widget);
            }
        tf.unitDistance = j.value("unitDistance", 0.0);
        if (j.contains("shading")) {
            const json& s = j["shading"];
            p.material.shade = s.value("enabled", true);
            p.material.ambient = s.value("ambient", p.material.ambient);
            p.material.diffuse = s.value("diffuse", p.material.diffuse);
            p.material.specular = s.value("specular", p.material.specular);
            p.material.specularPower = s.value("specularPower", p.material.specularPower);
        }
    } catch (const json::exception& e) {
        throw UsageError(where + ": " + e.what());
    }
    tf.validate(where);
    return p;
}

json presetToJson(const Preset& p) {
    const TransferFunction& tf = p.transferFunction;
    json j;
    j["name"] = tf.name;
    if (!p.description.empty()) j["description"] = p.description;
    j["color"] = json::array();
    for (const ColorPoint& c : tf.colorPoints) j["color"].push_back({c.value, c.rgb.r, c.rgb.g, c.rgb.b});
    j["opacity"] = json::array();
    for (const ScalarPoint& o : tf.opacityPoints) j["opacity"].push_back({o.x, o.y});
    if (!tf.gradientOpacityPoints.empty()) {
        j["gradientOpacity"] = json::array();
        for (const ScalarPoint& o : tf.gradientOpacityPoints) j["gradientOpacity"].push_back({o.x, o.y});
    }
    if (!tf.widgets.empty()) {
        j["widgets"] = json::array();
        for (const TfWidget& w : tf.widgets) {
            json jw = {{"shape", shapeName(w.shape)}, {"center", w.center}, {"width", w.width},
                       {"height", w.height}, {"shear", w.shear}, {"gradientMin", w.gradientMin},
                       {"gradientCenter", w.gradientCenter}, {"opacity", w.opacity},
                       {"color", {w.rgb.r, w.rgb.g, w.rgb.b}}};
            if (w.usesEmphasis()) {  // written only when on, so files without emphasis stay as they were
                jw["boundaryEmphasis"] = w.boundaryEmphasis;
                jw["secondDerivativeWidth"] = w.secondDerivativeWidth;
            }
            j["widgets"].push_back(jw);
        }
    }
    if (tf.unitDistance > 0) j["unitDistance"] = tf.unitDistance;
    j["shading"] = {{"enabled", p.material.shade},   {"ambient", p.material.ambient},
                    {"diffuse", p.material.diffuse}, {"specular", p.material.specular},
                    {"specularPower", p.material.specularPower}};
    return j;
}

std::vector<Preset> importSlicerPresets(const std::filesystem::path& path) {
    const std::string text = readText(path);
    pugi::xml_document doc;
    const pugi::xml_parse_result parsed = doc.load_buffer(text.data(), text.size());
    if (!parsed) throw DamagedFile(path, std::string("not well-formed XML: ") + parsed.description());
    std::vector<Preset> presets;
    for (const pugi::xpath_node& node : doc.select_nodes("//VolumeProperty")) {
        const pugi::xml_node e = node.node();
        Preset p;
        TransferFunction& tf = p.transferFunction;
        tf.name = e.attribute("name").as_string();
        const std::string where = path.string() + ": " + (tf.name.empty() ? "VolumeProperty" : tf.name);
        const auto opacity = slicerArray(e.attribute("scalarOpacity").as_string(), 2, where);
        for (std::size_t i = 0; i + 1 < opacity.size(); i += 2) tf.opacityPoints.push_back({opacity[i], opacity[i + 1]});
        const auto color = slicerArray(e.attribute("colorTransfer").as_string(), 4, where);
        for (std::size_t i = 0; i + 3 < color.size(); i += 4)
            tf.colorPoints.push_back({color[i], {color[i + 1], color[i + 2], color[i + 3]}});
        const auto gradient = slicerArray(e.attribute("gradientOpacity").as_string(), 2, where);
        for (std::size_t i = 0; i + 1 < gradient.size(); i += 2)
            tf.gradientOpacityPoints.push_back({gradient[i], gradient[i + 1]});
        // Slicer's default gradient opacity is 1 everywhere: keep the TF 1D then (no gradient lookups to pay for).
        if (std::all_of(tf.gradientOpacityPoints.begin(), tf.gradientOpacityPoints.end(),
                        [](const ScalarPoint& q) { return q.y == 1.0; }))
            tf.gradientOpacityPoints.clear();
        p.material.shade = e.attribute("shade").as_int(1) != 0;
        p.material.ambient = e.attribute("ambient").as_double(p.material.ambient);
        p.material.diffuse = e.attribute("diffuse").as_double(p.material.diffuse);
        p.material.specular = e.attribute("specular").as_double(p.material.specular);
        p.material.specularPower = e.attribute("specularPower").as_double(p.material.specularPower);
        p.description = "imported from 3D Slicer presets (" + tf.name + ")";
        tf.validate(where);
        presets.push_back(std::move(p));
    }
    if (presets.empty()) throw DamagedFile(path, "no VolumeProperty element");
    return presets;
}

Preset readPresetFile(const std::filesystem::path& path, const std::string& slicerName) {
    const std::string text = readText(path);
    const auto firstChar = text.find_first_not_of(" \t\r\n\xEF\xBB\xBF");
    if (firstChar != std::string::npos && text[firstChar] == '<') {
        std::vector<Preset> presets = importSlicerPresets(path);
        if (slicerName.empty()) {
            if (presets.size() == 1) return presets.front();
            throw UsageError(path.string() + ": holds " + std::to_string(presets.size()) +
                             " presets; name one with --tf-name (e.g. " + presets.front().transferFunction.name + ")");
        }
        for (Preset& p : presets)
            if (p.transferFunction.name == slicerName) return p;
        throw UsageError(path.string() + ": no preset named '" + slicerName + "'");
    }
    json j;
    try {
        j = json::parse(text);
    } catch (const json::parse_error& e) {
        throw DamagedFile(path, std::string("not valid JSON: ") + e.what());
    }
    return presetFromJson(j, path.string());
}

void writePresetFile(const Preset& preset, const std::filesystem::path& path) {
    const std::string text = presetToJson(preset).dump(2) + "\n";
    writeAtomically(path, [&](const std::filesystem::path& part) {
        std::ofstream out(part, std::ios::binary);
        out << text;
        out.close();
        if (!out) throw OutputError(path, "cannot write");
    });
}

std::filesystem::path presetDirectory() {
    if (const char* env = std::getenv("VOLSCOPE_PRESETS"); env && *env) return env;
    // PREFIX/share/volscope/presets beside PREFIX/bin (installed), or BUILD/share/volscope/presets above BUILD/src,
    // BUILD/tests or BUILD/src/render/X (a build tree, where CMake copies tf_presets/): the executable's folder or
    // one of its three parents.
    std::error_code ec;
    std::filesystem::path dir = std::filesystem::read_symlink("/proc/self/exe", ec).parent_path();
    for (int up = 0; !ec && up < 4 && !dir.empty(); ++up, dir = dir.parent_path()) {
        const std::filesystem::path candidate = dir / "share" / "volscope" / "presets";
        std::error_code missing;
        if (std::filesystem::is_directory(candidate, missing)) return candidate;
        if (dir == dir.parent_path()) break;
    }
    return "share/volscope/presets";  // not found: findPreset's error lists no presets
}

std::vector<std::string> presetNames() {
    std::vector<std::string> names;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator(presetDirectory(), ec))
        if (entry.path().extension() == ".json") names.push_back(entry.path().stem().string());
    std::sort(names.begin(), names.end());
    return names;
}

Preset findPreset(const std::string& name) {
    const std::filesystem::path file = presetDirectory() / (name + ".json");
    std::error_code ec;
    if (name.find('/') != std::string::npos || !std::filesystem::is_regular_file(file, ec)) {
        std::string known;
        for (const std::string& n : presetNames()) known += (known.empty() ? "" : ", ") + n;
        if (known.empty())
            throw UsageError("no bundled presets found for '" + name + "': volscope looks in share/volscope/presets "
                             "of its prefix or build tree, or in $VOLSCOPE_PRESETS");
        throw UsageError("unknown preset '" + name + "' (known: " + known + ")");
    }
    return readPresetFile(file);
}

}  // namespace volscope
