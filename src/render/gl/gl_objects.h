// Move-only owners for every OpenGL object volscope makes (as tev's GL wrappers): the destructor frees the object,
// so no raw glGen*/glDelete* appears outside src/render/gl/. An owner must die while its context is current
// (renderers make their context current in their destructors, and the context outlives what it made).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>

#include <glad/gl.h>

#include "core/error.h"

namespace volscope::gl {

// A GL resource the renderer could not get (a volume larger than GL_MAX_3D_TEXTURE_SIZE, GL_OUT_OF_MEMORY, an
// incomplete framebuffer). Like GlUnavailable it maps to the "no GL" exit code: the CPU renderers still work.
class GlResourceError : public Error {
public:
    explicit GlResourceError(const std::string& message) : Error(message, ExitCode::NoGl) {}
};

// Throws GlResourceError naming `what` when glGetError reports anything (GL_OUT_OF_MEMORY above all).
void checkGlError(const std::string& what);
std::string glErrorName(GLenum error);

template <void (*Delete)(GLuint)>
class Handle {
public:
    Handle() = default;
    explicit Handle(GLuint id) : id_(id) {}
    ~Handle() { reset(); }
    Handle(Handle&& other) noexcept : id_(std::exchange(other.id_, 0)) {}
    Handle& operator=(Handle&& other) noexcept {
        if (this != &other) {
            reset();
            id_ = std::exchange(other.id_, 0);
        }
        return *this;
    }
    Handle(const Handle&) = delete;
    Handle& operator=(const Handle&) = delete;

    GLuint id() const { return id_; }
    explicit operator bool() const { return id_ != 0; }
    void reset() {
        if (id_) Delete(std::exchange(id_, 0));
    }

private:
    GLuint id_ = 0;
};

namespace detail {
void deleteTexture(GLuint id);
void deleteBuffer(GLuint id);
void deleteFramebuffer(GLuint id);
void deleteRenderbuffer(GLuint id);
void deleteVertexArray(GLuint id);
void deleteQuery(GLuint id);
void deleteShader(GLuint id);
void deleteProgram(GLuint id);
}  // namespace detail

using Texture = Handle<detail::deleteTexture>;
using Buffer = Handle<detail::deleteBuffer>;
using Framebuffer = Handle<detail::deleteFramebuffer>;
using Renderbuffer = Handle<detail::deleteRenderbuffer>;
using VertexArray = Handle<detail::deleteVertexArray>;
using Query = Handle<detail::deleteQuery>;
using Shader = Handle<detail::deleteShader>;
using Program = Handle<detail::deleteProgram>;

Texture makeTexture();
Buffer makeBuffer();
Framebuffer makeFramebuffer();
Renderbuffer makeRenderbuffer();
VertexArray makeVertexArray();
Query makeQuery();

// A vertex array whose attribute 0 reads `components` floats a vertex, tightly packed, from `buffer`; leaves no
// vertex array and no array buffer bound.
VertexArray makeVertexArray(const Buffer& buffer, int components);
// Replaces the contents of `buffer` (usage GL_STATIC_DRAW, GL_STREAM_DRAW, ...); leaves it bound to GL_ARRAY_BUFFER.
void fillBuffer(const Buffer& buffer, std::size_t bytes, const void* data, GLenum usage);
// The samples that pass the fragment tests while `draw` runs, counted by `query` (GL_SAMPLES_PASSED) and waited for.
std::uint64_t samplesPassed(const Query& query, const std::function<void()>& draw);

// Compiles one stage; throws Error with the info log (and `name`) when it does not compile.
Shader compileShader(GLenum stage, const std::string& source, const std::string& name);
Program linkProgram(const Shader& vertex, const Shader& fragment, const std::string& name);
// A compute program (GL 4.3) of one shader.
Program linkProgram(const Shader& compute, const std::string& name);

// Saves the GL state a pass changes and puts it back on destruction (as Dear ImGui's GL backend does): bound
// framebuffers, viewport, program, vertex array, array buffer, the active texture unit and the 3D/2D textures on
// units 0..7, pixel-store alignment, the depth, blend, cull-face and scissor switches, the blend functions, the depth
// function and write mask, and the colour write mask.
class StateGuard {
public:
    StateGuard();
    ~StateGuard();
    StateGuard(const StateGuard&) = delete;
    StateGuard& operator=(const StateGuard&) = delete;

    static constexpr int kTextureUnits = 8;

private:
    GLint drawFramebuffer_ = 0, readFramebuffer_ = 0, viewport_[4] = {}, program_ = 0, vertexArray_ = 0;
    GLint activeTexture_ = 0, texture3D_[kTextureUnits] = {}, texture2D_[kTextureUnits] = {};
    GLint packAlignment_ = 4, unpackAlignment_ = 4;
    GLboolean depthTest_ = GL_FALSE, blend_ = GL_FALSE, cullFace_ = GL_FALSE, scissorTest_ = GL_FALSE;
    GLint arrayBuffer_ = 0;
    GLint blendSrcRgb_ = GL_ONE, blendDstRgb_ = GL_ZERO, blendSrcAlpha_ = GL_ONE, blendDstAlpha_ = GL_ZERO;
    GLint depthFunc_ = GL_LESS;
    GLboolean depthMask_ = GL_TRUE, colorMask_[4] = {GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE};
};

}  // namespace volscope::gl
