// Transfer-function presets: volscope's JSON files (tf_presets/*.json) and 3D Slicer's presets.xml.
//
// JSON layout (all values in data units; colours in [0,1]):
//   { "name": "ct-bone", "description": "...",
//     "color":   [[value, r, g, b], ...],          "opacity": [[value, alpha], ...],
//     "gradientOpacity": [[|gradient|, factor], ...],                                  (optional)
//     "widgets": [{"shape": "triangle|rectangle|gaussian", "center": v, "width": w, "height": g,
//                  "shear": s, "gradientMin": g0, "gradientCenter": gc, "color": [r,g,b], "opacity": a,
//                  "boundaryEmphasis": 0..1, "secondDerivativeWidth": HU/mm^2}],   (optional; emphasis: both optional)
//     "unitDistance": mm,                                                                (optional; 0 = 1 mm)
//     "shading": {"enabled": true, "ambient": 0.1, "diffuse": 0.9, "specular": 0.2, "specularPower": 10} }
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "core/optics.h"
#include "core/transfer_function.h"

namespace volscope {

struct Preset {
    TransferFunction transferFunction;
    Material material;
    std::string description;
};

// `where` names the source in error messages (a file, or "session.json: transferFunction").
Preset presetFromJson(const nlohmann::json& json, const std::string& where);
nlohmann::json presetToJson(const Preset& preset);

// A volscope JSON preset, or a 3D Slicer presets.xml (then `slicerName` picks the VolumeProperty; it may be empty
// only when the file holds exactly one).
Preset readPresetFile(const std::filesystem::path& path, const std::string& slicerName = {});
void writePresetFile(const Preset& preset, const std::filesystem::path& path);

// Every VolumeProperty of a 3D Slicer presets.xml. Its arrays are a count followed by that many numbers:
// scalarOpacity (value, alpha) pairs, colorTransfer (value, r, g, b), gradientOpacity (|gradient|, factor) pairs.
std::vector<Preset> importSlicerPresets(const std::filesystem::path& path);

// The folder holding the bundled presets: $VOLSCOPE_PRESETS, else share/volscope/presets in the executable's
// prefix (installed) or build tree.
std::filesystem::path presetDirectory();
std::vector<std::string> presetNames();
// A bundled preset by name ("ct-bone"); an unknown name is a UsageError listing the known ones.
Preset findPreset(const std::string& name);

}  // namespace volscope
