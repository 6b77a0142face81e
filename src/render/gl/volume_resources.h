// The GL resources the volume renderers sample, owned once (one set per renderer, on its context) and each remade
// only when what it is made from changes:
//   volume texture or brick pool; brick grid, gradient, f''  the scene's volume (object and shared pointer), and
//                                                             the bricking options (brick_pool.h)
//   the pool's resident bricks                                the TF and the mode (every brick, or the visible)
//   TF table, its per-value maximum alpha, emphasis table     (scene, transferFunctionRevision, table storage)
//   brick occupancy (bytes, and a 3D texture when asked)      the TF and the brick size
//   pre-integration table                                     the TF, the segment length and the table size
// The value mapping into shader units is gl_textures.h's (format()); the texture units below are the ones the shared
// shader includes read from, set for a program by bindSamplers.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <optional>
#include <vector>

#include "core/camera.h"
#include "core/preintegration.h"
#include "core/scene.h"
#include "render/gl/brick_grid.h"
#include "render/gl/brick_pool.h"
#include "render/gl/filtering_probe.h"
#include "render/gl/gl_textures.h"

namespace volscope::gl {

enum TextureUnit : GLint {
    kVolumeUnit = 0,
    kTfUnit = 1,
    kTfMaxAlphaUnit = 2,
    kOccupancyUnit = 3,
    kGradientUnit = 4,
    kPreintegrationUnit = 5,
    kTfEmphasisUnit = 6,       // the third axis: the emphasis table
    kSecondDerivativeUnit = 7,  // and the per-voxel f''
    kPageTableUnit = 8          // the brick pool's page table (brick_pool.h)
};

class VolumeResources {
public:
    // What a frame samples besides the volume and the TF table (the others are bound to 0).
    struct Use {
        bool occupancy = false, gradients = false, preintegration = false, secondDerivative = false;
    };

    // Each refresh returns whether it uploaded (or recomputed) this time.
    // What every frame samples: the volume and the TF textures (refreshVolume, refreshTf).
    struct SceneUploads {
        bool volume = false, tf = false;
    };
    SceneUploads refreshScene(const Scene& scene, const BrickingOptions& bricking = {}) {
        const bool volume = refreshVolume(scene, bricking);
        return {volume, refreshTf(scene)};
    }
    // The volume texture of the scene's volume, or, where it needs bricks (needsBricks), the brick pool with no brick
    // resident yet; a new volume drops the brick grid, gradients and f''. Throws UsageError when the budget cannot
    // hold one brick.
    bool refreshVolume(const Scene& scene, const BrickingOptions& bricking = {});
    // Bricked only: makes resident the bricks a frame samples, every brick (`allBricks`: MIP, MinIP, average,
    // pre-integration) or those some sample of which the TF makes visible; a TF edit uploads only the bricks it makes
    // newly visible. `occupancyBrickSize` is the renderer's occupancy grid, whose ranges the pool's are made from.
    // Returns the bricks uploaded; throws Error (exit 3) when the visible bricks do not fit the budget.
    // With mixed levels set (setBrickLevels, for this volume), the bricks and levels that says instead.
    std::size_t refreshBricks(const Volume& volume, const TfTable& table, bool allBricks, int occupancyBrickSize);
    // Mixed levels (brick_pool.h): per level-0 brick of `volume`'s pool the level it is drawn from (-1: absent), from
    // `coarserLevels` ([L - 1] level L, kept here until the next call); an empty `levelOfBrick` ends it.
    void setBrickLevels(const Volume* volume, std::vector<std::shared_ptr<const Volume>> coarserLevels,
                        std::vector<int> levelOfBrick);
    bool bricked() const { return bricked_; }
    // The texture limit and the budget in bytes the bricking options give on this context.
    struct BrickBudget {
        int textureLimit = 0;
        std::size_t bytes = 0;
    };
    BrickBudget brickBudget(const BrickingOptions& bricking);
    const BrickPool& brickPool() const { return pool_; }
    // Bricked only: VS_BRICKED's uniforms (shaders/sampling.glsl). The program must be in use.
    void setBrickUniforms(GLuint program) const;
    // The TF textures of the scene's table; a new table makes the occupancy and the pre-integration table stale.
    bool refreshTf(const Scene& scene);
    // The brick grid of `brickSize` voxels (per volume) and its occupancy under the current table.
    bool refreshOccupancy(const Volume& volume, const TfTable& table, int brickSize);
    // The occupancy as an R8UI 3D texture, brick (x, y, z) at texel (x, y, z); after refreshOccupancy.
    bool refreshOccupancyTexture();
    // The pre-integration table (core/preintegration.h) of the current table for segments of `segmentLength` mm.
    bool refreshPreintegration(const TfTable& table, double segmentLength, int size);
    // The grid gradients (uploadGridGradients) and the per-voxel f'' of the current volume, made once per volume.
    bool refreshGradients(const Volume& volume);
    bool refreshSecondDerivatives(const Volume& volume);

    // Whether the texture unit's filtering measures exact (filtering_probe.h) for the volume's format, the TF
    // table's and, when a frame samples it, the gradient texture's.
    bool hardwareFilteringIsExact(bool withGradients);
    // LINEAR or NEAREST on the textures the shaders may filter by hardware (volume, TF table, gradients,
    // pre-integration table): the mode may change between frames without a re-upload.
    void setFiltering(bool hardware);
    // Binds the textures to their units and points the program's samplers (volumeTexture, tfTexture, ...) there.
    // The program must be in use.
    void bindSamplers(GLuint program, const Use& use) const;

    const VolumeTextureFormat& format() const { return volume_.format; }
    const BrickGrid& bricks() const { return bricks_; }
    const std::vector<std::uint8_t>& occupancy() const { return occupancy_; }  // per brick, x fastest
    std::size_t emptyBricks() const { return emptyBricks_; }
    std::uint64_t occupancyRevision() const { return occupancyRevision_; }  // counts the recomputations
    const PreintegrationTable& preintegrationTable() const { return preintegrationTable_; }

private:
    std::weak_ptr<const Volume> volumeOwner_;
    const Volume* volumeKey_ = nullptr;
    VolumeTexture volume_;  // its texture is empty when bricked
    BrickingOptions bricking_;
    bool bricked_ = false;
    BrickPool pool_;
    BrickGrid poolGrid_;  // the pool's bricks' ranges
    bool havePoolGrid_ = false;
    bool poolAllBricks_ = false;
    bool poolCurrent_ = false;
    const Volume* levelsVolume_ = nullptr;  // setBrickLevels'
    std::vector<std::shared_ptr<const Volume>> coarserLevels_;
    std::vector<int> levelOfBrick_;
    std::optional<int> gpuMemoryMib_;  // the context's default, asked once
    Texture gradients_;          // empty until a frame needs gradients
    Texture secondDerivatives_;  // empty until a frame's TF has boundary emphasis
    BrickGrid bricks_;
    bool haveBricks_ = false;

    const Scene* tfScene_ = nullptr;
    std::uint64_t tfRevision_ = 0;
    const void* tfStorage_ = nullptr;
    Texture tf_, tfMaxAlpha_;
    Texture tfEmphasis_;  // empty unless the table has the third axis

    std::vector<std::uint8_t> occupancy_;
    bool occupancyCurrent_ = false;
    std::size_t emptyBricks_ = 0;
    std::uint64_t occupancyRevision_ = 0;
    Texture occupancyTexture_;
    std::uint64_t occupancyTextureRevision_ = 0;

    bool preintegrationCurrent_ = false;
    double preintegrationLength_ = 0.0;
    int preintegrationSize_ = 0;
    PreintegrationTable preintegrationTable_;
    Texture preintegration_;

    FilteringProbe filteringProbe_;
};

// The reduced-resolution fallback (issue 26): when the bricks a frame needs do not fit the budget, the pool holds
// some of them at coarser levels of the pyramid (core/volume_pyramid.h, each level halved; brick_pool.h, mixed
// levels): chooseBrickLevels keeps the bricks nearest the camera (least view depth of a brick's centre) at full
// resolution and fills the budget greedily, counting only the bricks the TF leaves visible. The choice is remade per
// TF revision, mode class and budget, and when the camera has turned by more than kLevelChoiceTurnDegrees or moved its
// eye by more than kLevelChoiceMove of the volume's diagonal since it was made: an orbit re-uploads bricks in steps, not
// every frame. The levels are made once per volume, as far down as a choice needs. Where the level-0 pool cannot be
// planned at all (the texture limit), or the BrickingOptions hook asks for it, the whole volume is drawn from the
// first level whose bricks fit (a stand-in scene).
class ResolutionLevels {
public:
    // `scene` itself (its bricks possibly at mixed levels) or the whole-volume stand-in. Throws UsageError when the
    // budget cannot hold one brick, Error (exit 3) naming the bricks' size and the budget when nothing fits.
    const Scene& sceneToDraw(const Scene& scene, const Camera& camera, bool allBricks, const BrickingOptions& bricking,
                             int occupancyBrickSize, VolumeResources& resources);
    int level() const { return level_; }  // the coarsest level drawn, 0: full resolution

private:
    bool fits(std::size_t level, const TfTable& table, bool allBricks, const BrickingOptions& bricking,
              int occupancyBrickSize, const VolumeResources::BrickBudget& budget, std::size_t& needed,
              std::size_t& capacity);
    // The bricks of `level`'s pool in `layout` that a frame needs, as refreshBricks finds them at level 0.
    std::vector<std::uint8_t> neededBricks(std::size_t level, const BrickLayout& layout, const TfTable& table,
                                           bool allBricks, int occupancyBrickSize);
    const Volume& levelVolume(std::size_t level);  // made on first use

    const Volume* volumeKey_ = nullptr;
    std::weak_ptr<const Volume> volumeOwner_;
    std::vector<std::shared_ptr<const Volume>> levels_;  // [0] empty: the scene's own volume
    std::vector<std::optional<BrickGrid>> grids_;        // per level, at the occupancy grid's brick size
    int gridBrickSize_ = 0;
    const Scene* sceneKey_ = nullptr;
    std::uint64_t tfRevision_ = 0;
    bool allBricks_ = false;
    BrickingOptions bricking_;
    bool mixed_ = false;  // the last choice was of mixed levels, made for this camera:
    glm::dvec3 choiceEye_{0.0}, choiceForward_{0.0};
    int level_ = 0;
    std::optional<Scene> standIn_;
};

// The camera moves that remake a mixed-level choice (ResolutionLevels): 30 degrees of turn, a quarter of the
// volume's diagonal of eye travel. Small enough that the fine bricks stay the near ones during an orbit, large enough
// that a drag re-uploads a few times per half turn.
constexpr double kLevelChoiceTurnDegrees = 30.0, kLevelChoiceMove = 0.25;

// The bricking's stats extras, the same for both GL renderers: bricked (1 when the volume is in a brick pool),
// brick_size, bricks_resident, bricks_uploaded (this frame), brick_pool_mib (the pool's allocation), and with mixed
// levels bricks_level_L (the slots holding level L, for each level the pool has).
void addBrickStats(const VolumeResources& resources, std::size_t uploadedBricks, std::map<std::string, double>& extra);

}  // namespace volscope::gl
