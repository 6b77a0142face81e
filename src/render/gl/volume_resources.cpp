#include "render/gl/volume_resources.h"

#include <algorithm>

#include "render/gl/volume_uniforms.h"

namespace volscope::gl {

bool VolumeResources::refreshVolume(const Scene& scene) {
    const Volume& volume = scene.volume();
    if (volumeKey_ == &volume && !volumeOwner_.expired() && volumeOwner_.lock() == scene.sharedVolume()) return false;
    volume_ = {};
    volumeKey_ = nullptr;  // a failed upload must not leave the old key pointing at an empty texture
    volumeOwner_.reset();
    volume_ = uploadVolume(volume, false);
    volumeOwner_ = scene.sharedVolume();
    volumeKey_ = &volume;
    haveBricks_ = false;
    occupancyCurrent_ = false;
    gradients_.reset();
    secondDerivatives_.reset();
    return true;
}

bool VolumeResources::refreshTf(const Scene& scene) {
    const TfTable& table = scene.tfTable();
    if (tfScene_ == &scene && tfRevision_ == scene.transferFunctionRevision() && tfStorage_ == table.rgba.data() && tf_)
        return false;
    tf_ = uploadTfTable(table, false);
    tfMaxAlpha_ = uploadTfMaxAlpha(table);
    tfEmphasis_ = table.usesSecondDerivative() ? uploadEmphasisTable(table) : Texture{};
    tfScene_ = &scene;
    tfRevision_ = scene.transferFunctionRevision();
    tfStorage_ = table.rgba.data();
    occupancyCurrent_ = false;
    preintegrationCurrent_ = false;
    return true;
}

bool VolumeResources::refreshOccupancy(const Volume& volume, const TfTable& table, int brickSize) {
    if (!haveBricks_ || bricks_.brickSize != brickSize) {
        bricks_ = computeBrickGrid(volume, brickSize);
        haveBricks_ = true;
        occupancyCurrent_ = false;
    }
    if (occupancyCurrent_) return false;
    occupancy_ = brickOccupancy(bricks_, table);
    emptyBricks_ = std::size_t(std::count(occupancy_.begin(), occupancy_.end(), std::uint8_t{0}));
    occupancyCurrent_ = true;
    ++occupancyRevision_;
    return true;
}

bool VolumeResources::refreshOccupancyTexture() {
    VS_CHECK(occupancyCurrent_);  // was refreshOccupancy called this frame?
    if (occupancyTexture_ && occupancyTextureRevision_ == occupancyRevision_) return false;
    uploadOccupancy(occupancyTexture_, occupancy_, bricks_.count);
    occupancyTextureRevision_ = occupancyRevision_;
    return true;
}

bool VolumeResources::refreshPreintegration(const TfTable& table, double segmentLength, int size) {
    if (preintegrationCurrent_ && preintegrationLength_ == segmentLength && preintegrationSize_ == size) return false;
    preintegrationTable_ = preintegrate(table, segmentLength, size);
    preintegration_ = uploadPreintegrationTable(preintegrationTable_, false);
    preintegrationLength_ = segmentLength;
    preintegrationSize_ = size;
    preintegrationCurrent_ = true;
    return true;
}

bool VolumeResources::refreshGradients(const Volume& volume) {
    if (gradients_) return false;
    gradients_ = uploadGridGradients(volume, volume_.format, false);
    return true;
}

bool VolumeResources::refreshSecondDerivatives(const Volume& volume) {
    if (secondDerivatives_) return false;
    secondDerivatives_ = uploadSecondDerivatives(volume, volume_.format);
    return true;
}

bool VolumeResources::hardwareFilteringIsExact(bool withGradients) {
    return filteringProbe_.isExact(volume_.format.internalFormat, true) && filteringProbe_.isExact(GL_RGBA32F, false) &&
           (!withGradients || filteringProbe_.isExact(GL_RGB32F, true));
}

void VolumeResources::setFiltering(bool hardware) {
    const GLint filter = hardware ? GL_LINEAR : GL_NEAREST;
    for (auto [target, texture] : {std::pair{GL_TEXTURE_3D, &volume_.texture}, std::pair{GL_TEXTURE_2D, &tf_},
                                   std::pair{GL_TEXTURE_3D, &gradients_}, std::pair{GL_TEXTURE_2D, &preintegration_}}) {
        if (!*texture) continue;
        glBindTexture(target, texture->id());
        glTexParameteri(target, GL_TEXTURE_MIN_FILTER, filter);
        glTexParameteri(target, GL_TEXTURE_MAG_FILTER, filter);
    }
}

void VolumeResources::bindSamplers(GLuint program, const Use& use) const {
    struct Binding {
        const char* sampler;
        GLint unit;
        GLenum target;
        GLuint texture;
    };
    const Binding bindings[] = {
        {"volumeTexture", kVolumeUnit, GL_TEXTURE_3D, volume_.texture.id()},
        {"tfTexture", kTfUnit, GL_TEXTURE_2D, tf_.id()},
        {"tfMaxAlphaTexture", kTfMaxAlphaUnit, GL_TEXTURE_2D, tfMaxAlpha_.id()},
        {"occupancyTexture", kOccupancyUnit, GL_TEXTURE_3D, use.occupancy ? occupancyTexture_.id() : 0},
        {"gradientTexture", kGradientUnit, GL_TEXTURE_3D, use.gradients ? gradients_.id() : 0},
        {"preintegrationTexture", kPreintegrationUnit, GL_TEXTURE_2D, use.preintegration ? preintegration_.id() : 0},
        {"tfEmphasisTexture", kTfEmphasisUnit, GL_TEXTURE_2D, use.secondDerivative ? tfEmphasis_.id() : 0},
        {"secondDerivativeTexture", kSecondDerivativeUnit, GL_TEXTURE_3D,
         use.secondDerivative ? secondDerivatives_.id() : 0}};
    for (const Binding& b : bindings) {
        glUniform1i(glGetUniformLocation(program, b.sampler), b.unit);
        glActiveTexture(GLenum(GL_TEXTURE0 + b.unit));
        glBindTexture(b.target, b.texture);
    }
}

}  // namespace volscope::gl
