#include "render/gl/volume_resources.h"

#include <algorithm>
#include <cmath>

#include "core/volume_pyramid.h"

#include "render/gl/volume_uniforms.h"

namespace volscope::gl {

bool VolumeResources::refreshVolume(const Scene& scene, const BrickingOptions& bricking) {
    const Volume& volume = scene.volume();
    if (volumeKey_ == &volume && !volumeOwner_.expired() && volumeOwner_.lock() == scene.sharedVolume() &&
        bricking == bricking_)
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
    if (levelsVolume_ == &volume && !levelOfBrick_.empty()) {
        std::vector<const Volume*> levels;
        for (const auto& level : coarserLevels_) levels.push_back(level.get());
        pool_.setLevels(std::move(levels));
        const std::size_t uploaded = pool_.makeResident(levelOfBrick_);
        poolCurrent_ = true;
        poolAllBricks_ = allBricks;
        return uploaded;
    }
    pool_.setLevels({});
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

void VolumeResources::setBrickLevels(const Volume* volume, std::vector<std::shared_ptr<const Volume>> coarserLevels,
                                     std::vector<int> levelOfBrick) {
    levelsVolume_ = volume;
    coarserLevels_ = std::move(coarserLevels);
    levelOfBrick_ = std::move(levelOfBrick);
    poolCurrent_ = false;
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
    const Volume& volume = levelVolume(level);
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
    const std::vector<std::uint8_t> occupancy = neededBricks(level, layout, table, allBricks, occupancyBrickSize);
    needed = std::size_t(std::count(occupancy.begin(), occupancy.end(), std::uint8_t{1}));
    return needed <= capacity;
}

const Volume& ResolutionLevels::levelVolume(std::size_t level) {
    while (levels_.size() <= level) {
        levels_.push_back(std::make_shared<const Volume>(halveVolume(levels_.size() == 1 ? *volumeKey_ : *levels_.back())));
        grids_.emplace_back(std::nullopt);
    }
    return level == 0 ? *volumeKey_ : *levels_[level];
}

std::vector<std::uint8_t> ResolutionLevels::neededBricks(std::size_t level, const BrickLayout& layout,
                                                         const TfTable& table, bool allBricks, int occupancyBrickSize) {
    if (allBricks) return std::vector<std::uint8_t>(layout.bricks(), std::uint8_t{1});
    // As refreshBricks picks the pool's ranges: from the occupancy grid, coarsened, where the sizes allow.
    const Volume& volume = levelVolume(level);
    std::optional<BrickGrid>& grid = grids_[level];
    if (!grid || grid->brickSize != occupancyBrickSize) grid = computeBrickGrid(volume, occupancyBrickSize);
    return brickOccupancy(layout.brickSize % occupancyBrickSize == 0
                              ? coarsenBrickGrid(*grid, layout.brickSize / occupancyBrickSize)
                              : computeBrickGrid(volume, layout.brickSize),
                          table);
}

const Scene& ResolutionLevels::sceneToDraw(const Scene& scene, const Camera& camera, bool allBricks,
                                           const BrickingOptions& bricking, int occupancyBrickSize,
                                           VolumeResources& resources) {
    const Volume& volume = scene.volume();
    if (volumeKey_ != &volume || volumeOwner_.expired() || volumeOwner_.lock() != scene.sharedVolume()) {
        levels_ = {nullptr};  // level 0 is the scene's: no reference kept, the scene owns it
        grids_.assign(1, std::nullopt);
        volumeKey_ = &volume;
        volumeOwner_ = scene.sharedVolume();
        sceneKey_ = nullptr;
    }
    const glm::dmat4 worldFromView = camera.worldFromView();
    const glm::dvec3 eye(worldFromView[3]), forward = glm::normalize(-glm::dvec3(worldFromView[2]));
    bool cameraMoved = false;
    if (mixed_) {
        cameraMoved = glm::dot(forward, choiceForward_) < std::cos(glm::radians(kLevelChoiceTurnDegrees)) ||
                      glm::length(eye - choiceEye_) > kLevelChoiceMove * volume.geometry().diagonalLength();
    }
    if (sceneKey_ == &scene && tfRevision_ == scene.transferFunctionRevision() && allBricks_ == allBricks &&
        bricking == bricking_ && gridBrickSize_ == occupancyBrickSize && !cameraMoved)
        return standIn_ ? *standIn_ : scene;
    sceneKey_ = &scene;
    tfRevision_ = scene.transferFunctionRevision();
    allBricks_ = allBricks;
    bricking_ = bricking;
    mixed_ = false;
    level_ = 0;
    standIn_.reset();
    const VolumeResources::BrickBudget budget = resources.brickBudget(bricking);
    std::size_t needed = 0, capacity = 0;
    const bool fitsWhole = fits(0, scene.tfTable(), allBricks, bricking, occupancyBrickSize, budget, needed, capacity);
    gridBrickSize_ = occupancyBrickSize;
    const std::size_t firstNeeded = needed, firstCapacity = capacity;
    if (fitsWhole) {
        resources.setBrickLevels(nullptr, {}, {});
        return scene;
    }
    const std::size_t bytesPerVoxel = volumeTextureFormat(volume).bytesPerVoxel();
    std::optional<BrickLayout> layout;
    if (!bricking.wholeVolumeLevel && capacity > 0)
        layout = planBrickLayout(volume.dims(), bytesPerVoxel,
                                 bricking.brickSize > 0 ? bricking.brickSize : kDefaultBrickSize, budget.textureLimit,
                                 budget.bytes, 16);
    if (layout) {
        // Mixed levels: priority is the view depth of each level-0 brick's centre, nearest first.
        const glm::dmat4 viewFromIndex = camera.viewFromWorld() * volume.geometry().worldFromIndex();
        const glm::ivec3 n = layout->brickCount;
        std::vector<double> depth(layout->bricks());
        for (std::size_t b = 0; b < depth.size(); ++b) {
            const glm::dvec3 brick(double(b % std::size_t(n.x)), double(b / std::size_t(n.x) % std::size_t(n.y)),
                                   double(b / (std::size_t(n.x) * n.y)));
            const glm::dvec3 centre = (brick + 0.5) * double(layout->brickSize) - 0.5;
            depth[b] = -(viewFromIndex * glm::dvec4(centre, 1.0)).z;
        }
        int maxLevel = 0;
        while (glm::any(glm::greaterThan((n + (1 << maxLevel) - 1) >> maxLevel, glm::ivec3(1)))) ++maxLevel;
        std::vector<int> levelOfBrick =
            chooseBrickLevels(n, neededBricks(0, *layout, scene.tfTable(), allBricks, occupancyBrickSize), depth,
                              capacity, maxLevel);
        level_ = *std::max_element(levelOfBrick.begin(), levelOfBrick.end());
        std::vector<std::shared_ptr<const Volume>> coarser;
        for (int l = 1; l <= level_; ++l) {
            levelVolume(std::size_t(l));
            coarser.push_back(levels_[std::size_t(l)]);
        }
        resources.setBrickLevels(&volume, std::move(coarser), std::move(levelOfBrick));
        mixed_ = true;
        choiceEye_ = eye;
        choiceForward_ = forward;
        return scene;
    }
    // The whole volume from the first level whose bricks fit.
    resources.setBrickLevels(nullptr, {}, {});
    std::size_t level = 1;
    for (;; ++level) {
        if (levelVolume(level - 1).dims() == glm::ivec3(1))
            throw Error("the volume's bricks do not fit the GPU-memory budget even at its coarsest level: " +
                            std::to_string(firstNeeded) + " bricks needed at full resolution, " +
                            std::to_string(firstCapacity) + " fit (" + std::to_string(budget.bytes >> 20) +
                            " MiB, --gpu-memory)",
                        ExitCode::BadInput);
        if (fits(level, scene.tfTable(), allBricks, bricking, occupancyBrickSize, budget, needed, capacity)) break;
    }
    level_ = int(level);
    const glm::dmat4 indexFromOriginal = levels_[level]->geometry().indexFromWorld() * volume.geometry().worldFromIndex();
    standIn_.emplace(scene.withVolume(levels_[level], indexFromOriginal));
    return *standIn_;
}

void addBrickStats(const VolumeResources& r, std::size_t uploadedBricks, std::map<std::string, double>& extra) {
    const bool bricked = r.bricked();
    const BrickLayout& l = r.brickPool().layout();
    extra["bricked"] = bricked ? 1.0 : 0.0;
    extra["brick_size"] = bricked ? double(l.brickSize) : 0.0;
    extra["bricks_resident"] = bricked ? double(r.brickPool().residentBricks()) : 0.0;
    extra["bricks_uploaded"] = double(uploadedBricks);
    extra["brick_pool_mib"] = bricked ? double(l.slotBytes()) * l.capacity() / (1024.0 * 1024.0) : 0.0;
    if (!bricked) return;
    const std::vector<std::size_t> slots = r.brickPool().slotsPerLevel();
    if (slots.size() < 2) return;
    for (std::size_t level = 0; level < slots.size(); ++level)
        extra["bricks_level_" + std::to_string(level)] = double(slots[level]);
}

}  // namespace volscope::gl
