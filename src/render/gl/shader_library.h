// The GLSL sources of shaders/, embedded into the binary at build time (embed_shaders.cmake), and their composition:
// a program is one file with `#include "name.glsl"` lines resolved here (each file once), a #version line for the
// context, and the #defines that choose its mode.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace volscope::gl {

namespace detail {
struct EmbeddedShader {
    const char* name;
    const char* source;
};
extern const EmbeddedShader kEmbeddedShaders[];
extern const int kEmbeddedShaderCount;
}  // namespace detail

// The embedded source of shaders/<name>; throws Error for an unknown name.
std::string_view shaderSource(std::string_view name);

// "#version <glslVersion> core", the defines (each "NAME" or "NAME VALUE"), then `name` with its includes resolved.
std::string composeShader(std::string_view name, const std::vector<std::string>& defines, int glslVersion);

}  // namespace volscope::gl
