#include "render/gl/render_target.h"

#include "render/gl/gl_textures.h"

namespace volscope::gl {

namespace {
bool isIntegerFormat(GLenum internalFormat) { return internalFormat == GL_RGBA32UI; }
}  // namespace

bool RenderTarget::ensure(int width, int height, const std::vector<GLenum>& colorFormats, bool depth,
                          const std::string& what) {
    if (framebuffer_ && width == width_ && height == height_ && colorFormats == formats_ && depth == hasDepth_)
        return false;
    GLint maxSize = 0;
    glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &maxSize);
    if (width > maxSize || height > maxSize)
        throw GlResourceError("image of " + std::to_string(width) + "x" + std::to_string(height) +
                              " pixels exceeds this OpenGL's largest render target (" + std::to_string(maxSize) + ")");
    *this = {};
    framebuffer_ = makeFramebuffer();
    for (GLenum internalFormat : colorFormats) {
        Texture& texture = colors_.emplace_back(makeTexture());
        glBindTexture(GL_TEXTURE_2D, texture.id());
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        const bool integer = isIntegerFormat(internalFormat);
        glTexImage2D(GL_TEXTURE_2D, 0, GLint(internalFormat), width, height, 0, integer ? GL_RGBA_INTEGER : GL_RGBA,
                     integer ? GL_UNSIGNED_INT : GL_FLOAT, nullptr);
    }
    if (depth) {
        depth_ = makeRenderbuffer();
        glBindRenderbuffer(GL_RENDERBUFFER, depth_.id());
        glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width, height);
    }
    checkGlError("allocating the " + std::to_string(width) + "x" + std::to_string(height) + " render target");
    glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_.id());
    for (std::size_t i = 0; i < colors_.size(); ++i)
        glFramebufferTexture2D(GL_FRAMEBUFFER, GLenum(GL_COLOR_ATTACHMENT0 + i), GL_TEXTURE_2D, colors_[i].id(), 0);
    if (depth) glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_.id());
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE)
        throw GlResourceError("the " + what + " is incomplete (status " + glErrorName(status) + ")");
    formats_ = colorFormats;
    hasDepth_ = depth;
    width_ = width;
    height_ = height;
    return true;
}

void RenderTarget::bindForDrawing() const {
    VS_CHECK(framebuffer_);
    glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_.id());
    std::vector<GLenum> drawBuffers;
    for (std::size_t i = 0; i < colors_.size(); ++i) drawBuffers.push_back(GLenum(GL_COLOR_ATTACHMENT0 + i));
    glDrawBuffers(GLsizei(drawBuffers.size()), drawBuffers.data());
    glViewport(0, 0, width_, height_);
}

void RenderTarget::clear(const glm::vec4& color) const {
    bindForDrawing();
    for (std::size_t i = 0; i < colors_.size(); ++i) glClearBufferfv(GL_COLOR, GLint(i), &color.x);
    if (hasDepth_) {
        const GLfloat farthest = 1.0f;
        glClearBufferfv(GL_DEPTH, 0, &farthest);
    }
}

void RenderTarget::blitToWindow() const {
    VS_CHECK(framebuffer_);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, framebuffer_.id());
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    glBlitFramebuffer(0, 0, width_, height_, 0, 0, width_, height_, GL_COLOR_BUFFER_BIT, GL_NEAREST);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
}

Image RenderTarget::readImage(std::size_t attachment) const {
    VS_CHECK_LT(attachment, colors_.size());
    glBindFramebuffer(GL_READ_FRAMEBUFFER, framebuffer_.id());
    return gl::readImage(width_, height_, GLenum(GL_COLOR_ATTACHMENT0 + attachment));
}

std::vector<std::uint32_t> RenderTarget::readUnsigned(std::size_t attachment) const {
    VS_CHECK_LT(attachment, colors_.size());
    VS_CHECK(isIntegerFormat(formats_[attachment]));
    std::vector<std::uint32_t> values(std::size_t(width_) * height_ * 4);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, framebuffer_.id());
    glReadBuffer(GLenum(GL_COLOR_ATTACHMENT0 + attachment));
    glReadPixels(0, 0, width_, height_, GL_RGBA_INTEGER, GL_UNSIGNED_INT, values.data());
    checkGlError("reading back the integer target");
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    return values;
}

std::vector<std::uint8_t> RenderTarget::readBytes(std::size_t attachment) const {
    VS_CHECK_LT(attachment, colors_.size());
    std::vector<std::uint8_t> bytes(std::size_t(width_) * height_ * 4);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, framebuffer_.id());
    glReadBuffer(GLenum(GL_COLOR_ATTACHMENT0 + attachment));
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, bytes.data());
    checkGlError("reading back the frame");
    return bytes;
}

}  // namespace volscope::gl
