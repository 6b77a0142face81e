#include "io/image_io.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <OpenImageIO/imageio.h>

#include "core/error.h"
#include "io/atomic_write.h"

namespace volscope {

namespace {

std::string lowerExtension(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    return ext;
}

}  // namespace

void writeImage(const Image& image, const std::filesystem::path& path) {
    const std::string ext = lowerExtension(path);
    const bool png = ext == ".png";
    if (!png && ext != ".exr") throw OutputError(path, "unknown image format '" + ext + "' (use .png or .exr)");
    if (image.empty()) throw OutputError(path, "image is empty");
    writeAtomically(path, [&](const std::filesystem::path& part) {
        // OpenImageIO picks the format by extension: name the plugin explicitly, since the temporary ends in .part.
        auto out = OIIO::ImageOutput::create(png ? "png" : "openexr");
        if (!out) throw OutputError(path, "OpenImageIO has no writer for " + ext);
        // The PNG holds RGB (the colour is already over the background); the EXR keeps alpha too.
        const int channels = png ? 3 : 4;
        OIIO::ImageSpec spec(image.width, image.height, channels, png ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::FLOAT);
        if (!out->open(part.string(), spec)) throw OutputError(path, out->geterror());
        bool ok = false;
        if (png) {
            std::vector<std::uint8_t> bytes(image.pixels.size() * 3);
            for (std::size_t i = 0; i < image.pixels.size(); ++i)
                for (int c = 0; c < 3; ++c)
                    bytes[i * 3 + c] =
                        static_cast<std::uint8_t>(std::lround(std::clamp(image.pixels[i][c], 0.0, 1.0) * 255.0));
            ok = out->write_image(OIIO::TypeDesc::UINT8, bytes.data());
        } else {
            std::vector<float> floats(image.pixels.size() * 4);
            for (std::size_t i = 0; i < image.pixels.size(); ++i)
                for (int c = 0; c < 4; ++c) floats[i * 4 + c] = static_cast<float>(image.pixels[i][c]);
            ok = out->write_image(OIIO::TypeDesc::FLOAT, floats.data());
        }
        if (!ok) throw OutputError(path, out->geterror());
        if (!out->close()) throw OutputError(path, out->geterror());
    });
}

Image readImage(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) throw FileError(path, "no such file");
    auto in = OIIO::ImageInput::open(path.string());
    if (!in) throw FileError(path, "cannot read image: " + OIIO::geterror());
    const OIIO::ImageSpec& spec = in->spec();
    if (spec.width <= 0 || spec.height <= 0 || spec.width > 65536 || spec.height > 65536)
        throw DamagedFile(path, "image size " + std::to_string(spec.width) + "x" + std::to_string(spec.height));
    const int channels = spec.nchannels;
    std::vector<float> data(std::size_t(spec.width) * spec.height * channels);
    if (!in->read_image(0, 0, 0, channels, OIIO::TypeDesc::FLOAT, data.data()))
        throw DamagedFile(path, "cannot read pixels: " + in->geterror());
    Image image(spec.width, spec.height);
    for (std::size_t i = 0; i < image.pixels.size(); ++i) {
        glm::dvec4 p(0.0, 0.0, 0.0, 1.0);
        for (int c = 0; c < std::min(channels, 4); ++c) p[c] = data[i * channels + c];
        if (channels == 1 || channels == 2) p = glm::dvec4(p.r, p.r, p.r, channels == 2 ? p.g : 1.0);
        image.pixels[i] = p;
    }
    return image;
}

}  // namespace volscope
