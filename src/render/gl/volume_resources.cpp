#include "render/gl/volume_resources.h"

#include <algorithm>

#include "core/volume_pyramid.h"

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
    const auto [limit, budget] = brickBudget(bricking);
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

VolumeResources::BrickBudget VolumeResources::brickBudget(const BrickingOptions& bricking) {
    GLint glLimit = 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &glLimit);
    const int limit = bricking.textureLimit > 0 ? std::min(bricking.textureLimit, int(glLimit)) : int(glLimit);
    if (bricking.gpuMemoryMib == 0 && !gpuMemoryMib_) gpuMemoryMib_ = defaultGpuMemoryMib();
    return {limit, std::size_t(bricking.gpuMemoryMib > 0 ? bricking.gpuMemoryMib : *gpuMemoryMib_) << 20};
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
    u.setFloat("inverseBrickSize", 1.0 / l.brickSize);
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

bool ResolutionLevels::fits(std::size_t level, const TfTable& table, bool allBricks, const BrickingOptions& bricking,
                            int occupancyBrickSize, const VolumeResources::BrickBudget& budget, std::size_t& needed,
                            std::size_t& capacity) {
    const Volume& volume = level == 0 ? *volumeKey_ : *levels_[level];
    const std::size_t bytesPerVoxel = volumeTextureFormat(volume).bytesPerVoxel();
    if (!needsBricks(volume.dims(), bytesPerVoxel, budget.textureLimit, budget.bytes, bricking.brickSize)) return true;
    BrickLayout layout;
    try {
        layout = planBrickLayout(volume.dims(), bytesPerVoxel,
                                 bricking.brickSize > 0 ? bricking.brickSize : kDefaultBrickSize, budget.textureLimit,
                                 budget.bytes, 16);
    } catch (const UsageError&) {
        throw;  // the budget holds no brick at all: no level helps
    } catch (const Error& e) {
        if (e.code() != ExitCode::BadInput) throw;
        return false;  // the texture limit cannot hold this level's pool
    }
    capacity = std::size_t(layout.capacity());
    if (allBricks) {
        needed = layout.bricks();
    } else {
        // As refreshBricks picks the pool's ranges: from the occupancy grid, coarsened, where the sizes allow.
        std::optional<BrickGrid>& grid = grids_[level];
        if (!grid || gridBrickSize_ != occupancyBrickSize) grid = computeBrickGrid(volume, occupancyBrickSize);
        const BrickGrid pool = layout.brickSize % occupancyBrickSize == 0
                                   ? coarsenBrickGrid(*grid, layout.brickSize / occupancyBrickSize)
                                   : computeBrickGrid(volume, layout.brickSize);
        const std::vector<std::uint8_t> occupancy = brickOccupancy(pool, table);
        needed = std::size_t(std::count(occupancy.begin(), occupancy.end(), std::uint8_t{1}));
    }
    return needed <= capacity;
}

const Scene& ResolutionLevels::sceneToDraw(const Scene& scene, bool allBricks, const BrickingOptions& bricking,
                                           int occupancyBrickSize, VolumeResources& resources) {
    const Volume& volume = scene.volume();
    if (volumeKey_ != &volume || volumeOwner_.expired() || volumeOwner_.lock() != scene.sharedVolume()) {
        levels_ = {nullptr};  // level 0 is the scene's: no reference kept, the scene owns it
        grids_.assign(1, std::nullopt);
        volumeKey_ = &volume;
        volumeOwner_ = scene.sharedVolume();
        sceneKey_ = nullptr;
    }
    const bool sameBricking = bricking.gpuMemoryMib == bricking_.gpuMemoryMib &&
                              bricking.brickSize == bricking_.brickSize && bricking.textureLimit == bricking_.textureLimit;
    if (sceneKey_ != &scene || tfRevision_ != scene.transferFunctionRevision() || allBricks_ != allBricks ||
        !sameBricking || gridBrickSize_ != occupancyBrickSize) {
        const VolumeResources::BrickBudget budget = resources.brickBudget(bricking);
        std::size_t level = 0, needed = 0, capacity = 0, firstNeeded = 0, firstCapacity = 0;
        for (;; ++level) {
            if (level == levels_.size()) {
                const Volume& finest = levels_.size() == 1 ? volume : *levels_.back();
                if (finest.dims() == glm::ivec3(1))
                    throw Error("the volume's bricks do not fit the GPU-memory budget even at its coarsest level: " +
                                    std::to_string(firstNeeded) + " bricks needed at full resolution, " +
                                    std::to_string(firstCapacity) + " fit (" + std::to_string(budget.bytes >> 20) +
                                    " MiB, --gpu-memory)",
                                ExitCode::BadInput);
                levels_.push_back(std::make_shared<const Volume>(halveVolume(finest)));
                grids_.emplace_back(std::nullopt);
            }
            const bool ok = fits(level, scene.tfTable(), allBricks, bricking, occupancyBrickSize, budget, needed, capacity);
            gridBrickSize_ = occupancyBrickSize;
            if (level == 0) firstNeeded = needed, firstCapacity = capacity;
            if (ok) break;
        }
        level_ = int(level);
        standIn_.reset();
        if (level > 0) {
            const glm::dmat4 indexFromOriginal =
                levels_[level]->geometry().indexFromWorld() * volume.geometry().worldFromIndex();
            standIn_.emplace(scene.withVolume(levels_[level], indexFromOriginal));
        }
        sceneKey_ = &scene;
        tfRevision_ = scene.transferFunctionRevision();
        allBricks_ = allBricks;
        bricking_ = bricking;
    }
    return standIn_ ? *standIn_ : scene;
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
