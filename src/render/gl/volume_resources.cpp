#include "render/gl/volume_resources.h"

#include <algorithm>

#include "render/gl/volume_uniforms.h"

namespace volscope::gl {

bool VolumeResources::refreshVolume(const Scene& scene, const BrickingOptions& bricking) {
    const Volume& volume = scene.volume();
    const bool sameBricking = bricking.gpuMemoryMib == bricking_.gpuMemoryMib &&
                              bricking.brickSize == bricking_.brickSize && bricking.textureLimit == bricking_.textureLimit;
    if (volumeKey_ == &volume && !volumeOwner_.expired() && volumeOwner_.lock() == scene.sharedVolume() && sameBricking)
        return false;
    volume_ = {};
    pool_ = {};
    volumeKey_ = nullptr;  // a failed upload must not leave the old key pointing at an empty texture
    volumeOwner_.reset();
    bricking_ = bricking;
    GLint glLimit = 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &glLimit);
    const int limit = bricking.textureLimit > 0 ? std::min(bricking.textureLimit, int(glLimit)) : int(glLimit);
    if (bricking.gpuMemoryMib == 0 && !gpuMemoryMib_) gpuMemoryMib_ = defaultGpuMemoryMib();
    const std::size_t budget = std::size_t(bricking.gpuMemoryMib > 0 ? bricking.gpuMemoryMib : *gpuMemoryMib_) << 20;
    const VolumeTextureFormat format = volumeTextureFormat(volume);
    bricked_ = needsBricks(volume.dims(), format.bytesPerVoxel(), limit, budget, bricking.brickSize);
    if (bricked_) {
        // A multiple of 16 (the slicer's occupancy grid, and so the ray-marcher's 8) where it can be.
        const BrickLayout layout =
            planBrickLayout(volume.dims(), format.bytesPerVoxel(),
                            bricking.brickSize > 0 ? bricking.brickSize : kDefaultBrickSize, limit, budget, 16);
        pool_.create(volume, format, layout);
        volume_.format = format;
    } else {
        volume_ = uploadVolume(volume, false);
    }
    havePoolGrid_ = false;
    poolCurrent_ = false;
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
    poolCurrent_ = false;
    return true;
}

std::size_t VolumeResources::refreshBricks(const Volume& volume, const TfTable& table, bool allBricks,
                                           int occupancyBrickSize) {
    VS_CHECK(bricked_);  // was refreshVolume called, and did the volume need bricks?
    if (poolCurrent_ && poolAllBricks_ == allBricks) return 0;
    const BrickLayout& layout = pool_.layout();
    std::vector<std::uint8_t> needed(layout.bricks(), std::uint8_t{1});
    if (!allBricks) {
        if (!havePoolGrid_) {
            if (layout.brickSize % occupancyBrickSize == 0) {
                refreshOccupancy(volume, table, occupancyBrickSize);
                poolGrid_ = coarsenBrickGrid(bricks_, layout.brickSize / occupancyBrickSize);
            } else {
                poolGrid_ = computeBrickGrid(volume, layout.brickSize);
            }
            havePoolGrid_ = true;
        }
        needed = brickOccupancy(poolGrid_, table);
    }
    const std::size_t uploaded = pool_.makeResident(needed);
    poolCurrent_ = true;
    poolAllBricks_ = allBricks;
    return uploaded;
}

void VolumeResources::setBrickUniforms(GLuint program) const {
    VS_CHECK(bricked_);
    const BrickLayout& l = pool_.layout();
    const Uniforms u(program);
    u.setInt("poolBrickSize", l.brickSize);
    u.setInt("slotSize", l.slotSize);
    u.setIvec3("slotGrid", l.slotGrid);
    u.setVec3("poolDims", glm::dvec3(l.poolDims()));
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
    if (bricked_) {
        const bool made = !pool_.secondDerivatives();
        pool_.enableSecondDerivatives();
        return made;
    }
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
    Texture& volumeTexture = bricked_ ? pool_.volumeTexture() : volume_.texture;
    for (auto [target, texture] : {std::pair{GL_TEXTURE_3D, &volumeTexture}, std::pair{GL_TEXTURE_2D, &tf_},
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
        {"volumeTexture", kVolumeUnit, GL_TEXTURE_3D, bricked_ ? pool_.volumeTexture().id() : volume_.texture.id()},
        {"tfTexture", kTfUnit, GL_TEXTURE_2D, tf_.id()},
        {"tfMaxAlphaTexture", kTfMaxAlphaUnit, GL_TEXTURE_2D, tfMaxAlpha_.id()},
        {"occupancyTexture", kOccupancyUnit, GL_TEXTURE_3D, use.occupancy ? occupancyTexture_.id() : 0},
        {"gradientTexture", kGradientUnit, GL_TEXTURE_3D, use.gradients ? gradients_.id() : 0},
        {"preintegrationTexture", kPreintegrationUnit, GL_TEXTURE_2D, use.preintegration ? preintegration_.id() : 0},
        {"tfEmphasisTexture", kTfEmphasisUnit, GL_TEXTURE_2D, use.secondDerivative ? tfEmphasis_.id() : 0},
        {"secondDerivativeTexture", kSecondDerivativeUnit, GL_TEXTURE_3D,
         use.secondDerivative ? (bricked_ ? pool_.secondDerivatives().id() : secondDerivatives_.id()) : 0},
        {"pageTable", kPageTableUnit, GL_TEXTURE_3D, bricked_ ? pool_.pageTable().id() : 0}};
    for (const Binding& b : bindings) {
        glUniform1i(glGetUniformLocation(program, b.sampler), b.unit);
        glActiveTexture(GLenum(GL_TEXTURE0 + b.unit));
        glBindTexture(b.target, b.texture);
    }
}

void addBrickStats(const VolumeResources& r, std::size_t uploadedBricks, std::map<std::string, double>& extra) {
    const bool bricked = r.bricked();
    const BrickLayout& l = r.brickPool().layout();
    extra["bricked"] = bricked ? 1.0 : 0.0;
    extra["brick_size"] = bricked ? double(l.brickSize) : 0.0;
    extra["bricks_resident"] = bricked ? double(r.brickPool().residentBricks()) : 0.0;
    extra["bricks_uploaded"] = double(uploadedBricks);
    extra["brick_pool_mib"] = bricked ? double(l.slotBytes()) * l.capacity() / (1024.0 * 1024.0) : 0.0;
}

}  // namespace volscope::gl
