#include "render/gl/shader_library.h"

#include <set>
#include <sstream>

#include "core/error.h"

namespace volscope::gl {

std::string_view shaderSource(std::string_view name) {
    for (int i = 0; i < detail::kEmbeddedShaderCount; ++i)
        if (name == detail::kEmbeddedShaders[i].name) return detail::kEmbeddedShaders[i].source;
    throw Error("no embedded shader named " + std::string(name) + " (is it in shaders/?)");
}

namespace {

void appendResolved(std::string_view name, std::set<std::string, std::less<>>& included, std::string& out) {
    if (!included.emplace(name).second) return;
    std::istringstream lines{std::string(shaderSource(name))};
    out += "// ---- " + std::string(name) + "\n";
    for (std::string line; std::getline(lines, line);) {
        const std::string_view directive = "#include \"";
        if (line.rfind(directive, 0) == 0) {
            const std::size_t end = line.find('"', directive.size());
            if (end == std::string::npos) throw Error(std::string(name) + ": malformed #include: " + line);
            appendResolved(std::string_view(line).substr(directive.size(), end - directive.size()), included, out);
            out += "// ---- " + std::string(name) + " (continued)\n";
            continue;
        }
        out += line;
        out += '\n';
    }
}

}  // namespace

std::string composeShader(std::string_view name, const std::vector<std::string>& defines, int glslVersion) {
    std::string out = "#version " + std::to_string(glslVersion) + " core\n";
    for (const std::string& d : defines) out += "#define " + d + "\n";
    std::set<std::string, std::less<>> included;
    appendResolved(name, included, out);
    return out;
}

}  // namespace volscope::gl
