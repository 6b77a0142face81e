#include "render/gl/program_cache.h"

#include "render/gl/shader_library.h"

namespace volscope::gl {

int glslVersionFor(const GlContextInfo& info) {
    return info.majorVersion * 100 + info.minorVersion * 10 >= 450 ? 450 : 330;
}

const Program& ProgramCache::get(const std::string& vertexName, const std::string& fragmentName,
                                 const std::vector<std::string>& defines) {
    std::string definesKey;
    for (const std::string& d : defines) definesKey += d + ";";
    const std::string key = vertexName + "|" + fragmentName + "|" + definesKey;
    if (auto it = programs_.find(key); it != programs_.end()) return it->second;
    const std::string vertexKey = vertexName + "|" + definesKey;
    auto vertex = vertexShaders_.find(vertexKey);
    if (vertex == vertexShaders_.end())
        vertex = vertexShaders_
                     .emplace(vertexKey, compileShader(GL_VERTEX_SHADER, composeShader(vertexName, defines, glslVersion_),
                                                       vertexName + " [" + definesKey + "]"))
                     .first;
    const Shader fragment = compileShader(GL_FRAGMENT_SHADER, composeShader(fragmentName, defines, glslVersion_),
                                          fragmentName + " [" + definesKey + "]");
    return programs_.emplace(key, linkProgram(vertex->second, fragment, key)).first->second;
}

const Program& ProgramCache::getCompute(const std::string& computeName, const std::vector<std::string>& defines) {
    std::string definesKey;
    for (const std::string& d : defines) definesKey += d + ";";
    const std::string key = computeName + "|" + definesKey;
    if (auto it = programs_.find(key); it != programs_.end()) return it->second;
    const Shader compute = compileShader(GL_COMPUTE_SHADER, composeShader(computeName, defines, glslVersion_),
                                         computeName + " [" + definesKey + "]");
    return programs_.emplace(key, linkProgram(compute, key)).first->second;
}

}  // namespace volscope::gl
