// The GL renderers' programs, compiled once per (vertex shader, fragment shader, defines) for the context's GLSL
// version and kept for the context's lifetime (owned by a renderer, like every GL object).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "render/gl/gl_context.h"
#include "render/gl/gl_objects.h"

namespace volscope::gl {

// 450 on a 4.5 (or newer) context, else 330: every shader in shaders/ is written for 3.3 core and compiles as 4.5.
int glslVersionFor(const GlContextInfo& info);

class ProgramCache {
public:
    explicit ProgramCache(int glslVersion) : glslVersion_(glslVersion) {}

    // The program of shaders/<vertexName> and shaders/<fragmentName>, both composed with `defines`
    // (shader_library.h); compiled and linked on first use. Throws Error with the info log when it does not build.
    const Program& get(const std::string& vertexName, const std::string& fragmentName,
                       const std::vector<std::string>& defines);
    // The compute program of shaders/<computeName> (GL 4.3; the context's GLSL version must be 450), likewise.
    const Program& getCompute(const std::string& computeName, const std::vector<std::string>& defines);
    int glslVersion() const { return glslVersion_; }
    std::size_t size() const { return programs_.size(); }

private:
    int glslVersion_;
    std::map<std::string, Shader> vertexShaders_;  // by name and defines: fragments share a vertex shader
    std::map<std::string, Program> programs_;
};

}  // namespace volscope::gl
