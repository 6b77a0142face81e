#include "render/gl/gl_objects.h"

#include <cstdio>
#include <vector>

namespace volscope::gl {

std::string glErrorName(GLenum error) {
    switch (error) {
        case GL_NO_ERROR: return "GL_NO_ERROR";
        case GL_INVALID_ENUM: return "GL_INVALID_ENUM";
        case GL_INVALID_VALUE: return "GL_INVALID_VALUE";
        case GL_INVALID_OPERATION: return "GL_INVALID_OPERATION";
        case GL_INVALID_FRAMEBUFFER_OPERATION: return "GL_INVALID_FRAMEBUFFER_OPERATION";
        case GL_OUT_OF_MEMORY: return "GL_OUT_OF_MEMORY";
        default: {
            char s[16];
            std::snprintf(s, sizeof s, "0x%04x", error);
            return s;
        }
    }
}

void checkGlError(const std::string& what) {
    const GLenum first = glGetError();
    if (first == GL_NO_ERROR) return;
    while (glGetError() != GL_NO_ERROR) {
    }
    throw GlResourceError(what + " failed: " + glErrorName(first) +
                          (first == GL_OUT_OF_MEMORY ? " (not enough GPU memory; a CPU renderer still works)" : ""));
}

namespace detail {
void deleteTexture(GLuint id) { glDeleteTextures(1, &id); }
void deleteBuffer(GLuint id) { glDeleteBuffers(1, &id); }
void deleteFramebuffer(GLuint id) { glDeleteFramebuffers(1, &id); }
void deleteRenderbuffer(GLuint id) { glDeleteRenderbuffers(1, &id); }
void deleteVertexArray(GLuint id) { glDeleteVertexArrays(1, &id); }
void deleteQuery(GLuint id) { glDeleteQueries(1, &id); }
void deleteShader(GLuint id) { glDeleteShader(id); }
void deleteProgram(GLuint id) { glDeleteProgram(id); }
}  // namespace detail

#define VOLSCOPE_GL_MAKER(Type, gen)   \
    Type make##Type() {                \
        GLuint id = 0;                 \
        gen(1, &id);                   \
        return Type(id);               \
    }
VOLSCOPE_GL_MAKER(Texture, glGenTextures)
VOLSCOPE_GL_MAKER(Buffer, glGenBuffers)
VOLSCOPE_GL_MAKER(Framebuffer, glGenFramebuffers)
VOLSCOPE_GL_MAKER(Renderbuffer, glGenRenderbuffers)
VOLSCOPE_GL_MAKER(VertexArray, glGenVertexArrays)
VOLSCOPE_GL_MAKER(Query, glGenQueries)
#undef VOLSCOPE_GL_MAKER

VertexArray makeVertexArray(const Buffer& buffer, int components) {
    VertexArray vertexArray = makeVertexArray();
    glBindVertexArray(vertexArray.id());
    glBindBuffer(GL_ARRAY_BUFFER, buffer.id());
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, components, GL_FLOAT, GL_FALSE, GLsizei(components * sizeof(float)), nullptr);
    glBindVertexArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    return vertexArray;
}

void fillBuffer(const Buffer& buffer, std::size_t bytes, const void* data, GLenum usage) {
    glBindBuffer(GL_ARRAY_BUFFER, buffer.id());
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(bytes), data, usage);
}

std::uint64_t samplesPassed(const Query& query, const std::function<void()>& draw) {
    glBeginQuery(GL_SAMPLES_PASSED, query.id());
    draw();
    glEndQuery(GL_SAMPLES_PASSED);
    GLuint64 passed = 0;
    glGetQueryObjectui64v(query.id(), GL_QUERY_RESULT, &passed);
    return passed;
}

namespace {
std::string shaderLog(GLuint id, bool program) {
    GLint length = 0;
    program ? glGetProgramiv(id, GL_INFO_LOG_LENGTH, &length) : glGetShaderiv(id, GL_INFO_LOG_LENGTH, &length);
    std::vector<char> log(std::size_t(std::max(length, 1)), '\0');
    program ? glGetProgramInfoLog(id, length, nullptr, log.data()) : glGetShaderInfoLog(id, length, nullptr, log.data());
    return std::string(log.data());
}
}  // namespace

Shader compileShader(GLenum stage, const std::string& source, const std::string& name) {
    Shader shader(glCreateShader(stage));
    const char* text = source.c_str();
    glShaderSource(shader.id(), 1, &text, nullptr);
    glCompileShader(shader.id());
    GLint ok = GL_FALSE;
    glGetShaderiv(shader.id(), GL_COMPILE_STATUS, &ok);
    if (!ok) throw Error("shader " + name + " does not compile:\n" + shaderLog(shader.id(), false));
    return shader;
}

Program linkProgram(const Shader& vertex, const Shader& fragment, const std::string& name) {
    Program program(glCreateProgram());
    glAttachShader(program.id(), vertex.id());
    glAttachShader(program.id(), fragment.id());
    glLinkProgram(program.id());
    GLint ok = GL_FALSE;
    glGetProgramiv(program.id(), GL_LINK_STATUS, &ok);
    glDetachShader(program.id(), vertex.id());
    glDetachShader(program.id(), fragment.id());
    if (!ok) throw Error("program " + name + " does not link:\n" + shaderLog(program.id(), true));
    return program;
}

Program linkProgram(const Shader& compute, const std::string& name) {
    Program program(glCreateProgram());
    glAttachShader(program.id(), compute.id());
    glLinkProgram(program.id());
    GLint ok = GL_FALSE;
    glGetProgramiv(program.id(), GL_LINK_STATUS, &ok);
    glDetachShader(program.id(), compute.id());
    if (!ok) throw Error("program " + name + " does not link:\n" + shaderLog(program.id(), true));
    return program;
}

StateGuard::StateGuard() {
    glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &drawFramebuffer_);
    glGetIntegerv(GL_READ_FRAMEBUFFER_BINDING, &readFramebuffer_);
    glGetIntegerv(GL_VIEWPORT, viewport_);
    glGetIntegerv(GL_CURRENT_PROGRAM, &program_);
    glGetIntegerv(GL_VERTEX_ARRAY_BINDING, &vertexArray_);
    glGetIntegerv(GL_ACTIVE_TEXTURE, &activeTexture_);
    for (int u = 0; u < kTextureUnits; ++u) {
        glActiveTexture(GLenum(GL_TEXTURE0 + u));
        glGetIntegerv(GL_TEXTURE_BINDING_3D, &texture3D_[u]);
        glGetIntegerv(GL_TEXTURE_BINDING_2D, &texture2D_[u]);
    }
    glActiveTexture(GLenum(activeTexture_));
    glGetIntegerv(GL_PACK_ALIGNMENT, &packAlignment_);
    glGetIntegerv(GL_UNPACK_ALIGNMENT, &unpackAlignment_);
    depthTest_ = glIsEnabled(GL_DEPTH_TEST);
    blend_ = glIsEnabled(GL_BLEND);
    cullFace_ = glIsEnabled(GL_CULL_FACE);
    scissorTest_ = glIsEnabled(GL_SCISSOR_TEST);
    glGetIntegerv(GL_ARRAY_BUFFER_BINDING, &arrayBuffer_);
    glGetIntegerv(GL_BLEND_SRC_RGB, &blendSrcRgb_);
    glGetIntegerv(GL_BLEND_DST_RGB, &blendDstRgb_);
    glGetIntegerv(GL_BLEND_SRC_ALPHA, &blendSrcAlpha_);
    glGetIntegerv(GL_BLEND_DST_ALPHA, &blendDstAlpha_);
    glGetIntegerv(GL_DEPTH_FUNC, &depthFunc_);
    glGetBooleanv(GL_DEPTH_WRITEMASK, &depthMask_);
    glGetBooleanv(GL_COLOR_WRITEMASK, colorMask_);
}

StateGuard::~StateGuard() {
    auto setEnabled = [](GLenum cap, GLboolean on) { on ? glEnable(cap) : glDisable(cap); };
    setEnabled(GL_DEPTH_TEST, depthTest_);
    setEnabled(GL_BLEND, blend_);
    setEnabled(GL_CULL_FACE, cullFace_);
    setEnabled(GL_SCISSOR_TEST, scissorTest_);
    glBlendFuncSeparate(GLenum(blendSrcRgb_), GLenum(blendDstRgb_), GLenum(blendSrcAlpha_), GLenum(blendDstAlpha_));
    glDepthFunc(GLenum(depthFunc_));
    glDepthMask(depthMask_);
    glColorMask(colorMask_[0], colorMask_[1], colorMask_[2], colorMask_[3]);
    glBindBuffer(GL_ARRAY_BUFFER, GLuint(arrayBuffer_));
    glPixelStorei(GL_PACK_ALIGNMENT, packAlignment_);
    glPixelStorei(GL_UNPACK_ALIGNMENT, unpackAlignment_);
    for (int u = 0; u < kTextureUnits; ++u) {
        glActiveTexture(GLenum(GL_TEXTURE0 + u));
        glBindTexture(GL_TEXTURE_3D, GLuint(texture3D_[u]));
        glBindTexture(GL_TEXTURE_2D, GLuint(texture2D_[u]));
    }
    glActiveTexture(GLenum(activeTexture_));
    glBindVertexArray(GLuint(vertexArray_));
    glUseProgram(GLuint(program_));
    glViewport(viewport_[0], viewport_[1], viewport_[2], viewport_[3]);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, GLuint(drawFramebuffer_));
    glBindFramebuffer(GL_READ_FRAMEBUFFER, GLuint(readFramebuffer_));
}

}  // namespace volscope::gl
