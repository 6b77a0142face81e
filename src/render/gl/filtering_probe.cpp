#include "render/gl/filtering_probe.h"

#include <cmath>
#include <string>
#include <vector>

#include "render/gl/gl_objects.h"
#include "render/gl/gl_textures.h"
#include "render/gl/shader_library.h"

namespace volscope::gl {

namespace {

constexpr int kFractions = 997;  // prime, so that the fractions k / 997 hit no binary fraction but 0

}  // namespace

double measureLinearFilterError(GLenum internalFormat, bool is3D) {
    StateGuard guard;
    const GLenum target = is3D ? GL_TEXTURE_3D : GL_TEXTURE_2D;
    Texture texture = makeTexture();
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(target, texture.id());
    setTextureSampling(target, true);
    // Texels 0 and 1 (as floats: GL converts to the internal format, 1.0 becoming the format's largest value).
    const float texels[2 * 4] = {0, 0, 0, 0, 1, 1, 1, 1};
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    if (is3D)
        glTexImage3D(target, 0, GLint(internalFormat), 2, 1, 1, 0, GL_RGBA, GL_FLOAT, texels);
    else
        glTexImage2D(target, 0, GLint(internalFormat), 2, 1, 0, GL_RGBA, GL_FLOAT, texels);
    const std::string sampler = is3D ? "sampler3D" : "sampler2D";
    const std::string coordinate = is3D ? "vec3(u, 0.5, 0.5)" : "vec2(u, 0.5)";
    const std::string fragment = "#version 330 core\nuniform " + sampler + R"( probe;
        out vec4 color;
        void main() {
            float f = floor(gl_FragCoord.x) / )" + std::to_string(kFractions) + R"(.0;
            float u = (0.5 + f) / 2.0;  // between the two texel centres, a fraction f from the first
            color = vec4(texture(probe, )" + coordinate + R"().r - f, 0.0, 0.0, 1.0);
        })";
    const Shader vs = compileShader(GL_VERTEX_SHADER, composeShader("fullscreen.vert", {}, 330), "fullscreen.vert");
    const Shader fs = compileShader(GL_FRAGMENT_SHADER, fragment, "filtering probe");
    const Program program = linkProgram(vs, fs, "filtering probe");
    Texture result = makeTexture();
    glBindTexture(GL_TEXTURE_2D, result.id());
    glTexImage2D(GL_TEXTURE_2D, 0, GL_R32F, kFractions, 1, 0, GL_RED, GL_FLOAT, nullptr);
    Framebuffer framebuffer = makeFramebuffer();
    glBindFramebuffer(GL_FRAMEBUFFER, framebuffer.id());
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, result.id(), 0);
    const GLenum drawBuffer = GL_COLOR_ATTACHMENT0;
    glDrawBuffers(1, &drawBuffer);
    VertexArray vertexArray = makeVertexArray();
    glBindVertexArray(vertexArray.id());
    glUseProgram(program.id());
    glUniform1i(glGetUniformLocation(program.id(), "probe"), 0);
    glBindTexture(target, texture.id());
    glViewport(0, 0, kFractions, 1);
    glDisable(GL_BLEND);
    glDisable(GL_SCISSOR_TEST);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    std::vector<float> differences(kFractions);
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    glReadPixels(0, 0, kFractions, 1, GL_RED, GL_FLOAT, differences.data());
    checkGlError("measuring linear filtering");
    double worst = 0.0;
    for (float d : differences) worst = std::max(worst, std::isfinite(d) ? std::abs(double(d)) : 1.0);
    return worst;
}

double FilteringProbe::error(GLenum internalFormat, bool is3D) {
    const auto key = std::pair{internalFormat, is3D};
    auto it = cache_.find(key);
    if (it == cache_.end()) it = cache_.emplace(key, measureLinearFilterError(internalFormat, is3D)).first;
    return it->second;
}

}  // namespace volscope::gl
