// An offscreen target: a framebuffer of colour textures, and a depth renderbuffer where asked, at one size; made
// again only when the size or the formats change. The renderers draw into float targets through it, and the viewer
// draws its window frame into an RGBA8 one.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "core/image.h"
#include "render/gl/gl_objects.h"

namespace volscope::gl {

class RenderTarget {
public:
    // Makes the target unless it has this size, these colour formats (GL_RGBA32F, GL_RGBA8, GL_RGBA32UI; one
    // attachment each, in order) and depth already; returns whether it did. Throws GlResourceError when the size
    // exceeds GL_MAX_RENDERBUFFER_SIZE, GL cannot allocate it, or the framebuffer is incomplete (naming `what`).
    bool ensure(int width, int height, const std::vector<GLenum>& colorFormats, bool depth, const std::string& what);

    explicit operator bool() const { return bool(framebuffer_); }
    int width() const { return width_; }
    int height() const { return height_; }
    GLuint framebuffer() const { return framebuffer_.id(); }
    GLuint colorTexture(std::size_t attachment) const { return colors_.at(attachment).id(); }

    // Binds the framebuffer for drawing into every colour attachment, with a viewport over the whole target.
    void bindForDrawing() const;
    // Every colour attachment set to `color`, and the depth to 1 where there is one (bound for drawing first;
    // through glClearBuffer, so the clear colour and depth of the context stay as they were).
    void clear(const glm::vec4& color) const;
    // Colour attachment 0 copied pixel for pixel into the default framebuffer (a window), which is left bound.
    void blitToWindow() const;
    // Colour attachment `attachment` read back: an RGBA32F one as an Image (row 0 at the top), an RGBA32UI one as
    // 4 integers a pixel in GL's order (row 0 at the bottom); an RGBA8 one as 4 bytes a pixel, GL's order.
    Image readImage(std::size_t attachment) const;
    std::vector<std::uint32_t> readUnsigned(std::size_t attachment) const;
    std::vector<std::uint8_t> readBytes(std::size_t attachment) const;

private:
    Framebuffer framebuffer_;
    std::vector<Texture> colors_;
    std::vector<GLenum> formats_;
    Renderbuffer depth_;
    bool hasDepth_ = false;
    int width_ = 0, height_ = 0;
};

}  // namespace volscope::gl
