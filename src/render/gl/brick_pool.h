// Bricked volume textures (issue 26): a volume with an axis past the 3D-texture limit, or larger than the GPU-memory
// budget, is cut into bricks of brickSize^3 voxels; each brick is copied with an apron into a slot of one pool
// texture, and a page table (an RGBA32I 3D texture, one texel per brick) gives where each brick's voxels lie in the
// pool, or that the brick was left out (Kraus & Ertl, "Adaptive Texture Maps", Graphics Hardware 2002; Beyer, Hadwiger & Pfister,
// "State-of-the-Art in GPU-Based Large-Scale Volume Visualization", CGF 2015, section 5).
//
// A page table rather than one pass per brick blended front to back: the shaders keep their one ray loop and one
// sampleVolume, so every sample sits at its global position (the same entry, step and jitter as unbricked), MIP,
// MinIP and average need no blending rule of their own, and the slicer's planes stay the global ones. The price is
// one page-table fetch per sample and per gradient (shaders/sampling.glsl, blockAt).
//
// The apron: a sample at p reads the trilinear footprint base .. base + 1 of its base voxel
// base = min(floor(clamp(p)), n - 2), and takes the brick of that voxel; the central-difference gradient at p
// (shaders/gradient.glsl) reads p +- 1 on each axis from the same brick, so base - 1 .. base + 2. A slot therefore
// holds voxels start - 1 .. start + brickSize + 1 (kBrickApronLow, kBrickApronHigh), clamped to the volume as the
// one-texture path's CLAMP_TO_EDGE clamps: every texel a sample reads is the one the unbricked texture gives it.
//
// A brick whose value range (brick_grid.h, with its apron) the TF makes transparent need not be resident in
// composite mode: every sample whose base voxel lies in it has alpha 0, and the shaders skip it. MIP, MinIP, average
// and pre-integrated segments (whose ends may lie in two bricks) need every brick.
//
// Mixed levels (issue 26, LOD as in Weiler et al., "Level-of-Detail Volume Rendering via 3D Textures", VolVis 2000,
// and Boada, Navazo & Scopigno, "Multiresolution Volume Visualization with a Texture-Based Octree", TVC 2001): when
// the needed bricks outnumber the slots, a slot may hold a brick of pyramid level L (core/volume_pyramid.h), of the
// same brickSize^3 voxels of that level, so 2^L x 2^L x 2^L bricks of level 0. The page table stays at level 0's
// grid: every level-0 brick it covers points at it with its level, and the shader maps the sample into that level's
// index space (shaders/sampling.glsl, levelPosition). The aprons suffice: a sample at level-0 p in the covered
// region maps to q = (p + 0.5) / 2^L - 0.5, whose footprint, and that of q +- 2^-L (the gradient's level-0 step),
// stays within start - 1 .. start + brickSize + 1 of the level-L brick.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "core/volume.h"
#include "render/gl/brick_grid.h"
#include "render/gl/gl_objects.h"
#include "render/gl/gl_textures.h"

namespace volscope::gl {

// What both GL renderers take (RaymarchOptions::bricking, SlicingOptions::bricking).
struct BrickingOptions {
    // GPU memory the volume's bricks may take, in MiB (--gpu-memory); 0: defaultGpuMemoryMib() of the context.
    int gpuMemoryMib = 0;
    // Measurement and test hooks (--x-brick-size, --x-texture-limit, --x-whole-volume-level), never needed for a
    // correct image: a brick edge that forces the bricked path (0: kDefaultBrickSize, and one texture where the
    // volume fits), a 3D-texture limit below GL's (0: GL_MAX_3D_TEXTURE_SIZE), and the whole volume drawn from one
    // pyramid level when its bricks do not fit instead of mixing levels per brick (the fallback mixed levels
    // replaced, to compare against).
    int brickSize = 0;
    int textureLimit = 0;
    bool wholeVolumeLevel = false;
    bool operator==(const BrickingOptions&) const = default;
};

// 128: a 512x512x864 CT is 4x4x7 bricks, a slot of 131^3 texels (4.3 MiB in R16) costs 7% apron, and the page table
// and the per-brick upload calls stay negligible. A multiple of the occupancy grid's 8 and 16 (brick_grid.h), so the
// pool's brick ranges are unions of the occupancy's (coarsenBrickGrid), with no pass over the voxels.
constexpr int kDefaultBrickSize = 128;
constexpr int kBrickApronLow = 1, kBrickApronHigh = 2;
// --gpu-memory's range, MiB: 1 MiB holds a slot of 64^3 int16 voxels; 2^24 MiB is 16 TiB.
constexpr int kMinGpuMemoryMib = 1, kMaxGpuMemoryMib = 1 << 24;

// The GPU memory a context offers the volume, MiB: 3/4 of GL_NVX_gpu_memory_info's dedicated memory or of
// GL_ATI_meminfo's free texture memory (the rest for render targets, tables and other programs); where neither
// extension is present (llvmpipe, whose textures live in this process's RAM), 1/2 of the physical memory: the CPU
// copy of the volume (1x) and the pool (1x plus 7% apron) then both fit, with room for the OS and the reader.
int defaultGpuMemoryMib();

struct BrickLayout {
    glm::ivec3 volumeDims{0};
    int brickSize = 0;        // voxels per brick edge, every axis
    glm::ivec3 brickCount{0};
    int slotSize = 0;         // brickSize + the aprons, texels per slot edge
    glm::ivec3 slotGrid{0};   // slots per pool axis
    std::size_t bytesPerVoxel = 0;

    glm::ivec3 poolDims() const { return slotGrid * slotSize; }
    int capacity() const { return slotGrid.x * slotGrid.y * slotGrid.z; }
    std::size_t bricks() const { return std::size_t(brickCount.x) * brickCount.y * brickCount.z; }
    std::size_t slotBytes() const { return std::size_t(slotSize) * slotSize * slotSize * bytesPerVoxel; }
    glm::ivec3 slotOrigin(int slot) const {
        return glm::ivec3(slot % slotGrid.x, (slot / slotGrid.x) % slotGrid.y, slot / (slotGrid.x * slotGrid.y)) *
               slotSize;
    }
};

// Whether the volume goes to the bricked path: an axis past `textureLimit`, more bytes than the budget, or a forced
// brick size.
bool needsBricks(const glm::ivec3& dims, std::size_t bytesPerVoxel, int textureLimit, std::size_t budgetBytes,
                 int forcedBrickSize);

// The layout for a volume: brick edge min(requested, textureLimit - aprons) (rounded down to a multiple of
// `multipleOf` when that leaves at least one), and as many slots as there are bricks, the budget and the texture
// limit allow. Throws UsageError when the budget cannot hold one slot.
BrickLayout planBrickLayout(const glm::ivec3& dims, std::size_t bytesPerVoxel, int requestedBrickSize, int textureLimit,
                            std::size_t budgetBytes, int multipleOf);

// The pool: the volume's resident bricks in one texture (and, for boundary emphasis, their f'' in another of the
// same layout), and the page table.
class BrickPool {
public:
    // Allocates the pool (uninitialised) and an all-absent page table.
    void create(const Volume& volume, const VolumeTextureFormat& format, const BrickLayout& layout);
    // The coarser levels a slot may hold, [L - 1] level L (each halveVolume of the one before); they must outlive
    // their use. Resident bricks of levels no longer given are dropped.
    void setLevels(std::vector<const Volume*> coarserLevels);
    // Makes the bricks with `needed[b]` resident, uploading only those not resident yet; bricks no longer needed stay
    // until their slot is wanted. Throws Error (exit 3) naming the bricks' size and the budget, before uploading
    // anything, when the needed bricks outnumber the slots. Returns the bricks uploaded.
    std::size_t makeResident(const std::vector<std::uint8_t>& needed);
    // The same per level-0 brick b with the level it is drawn from, levelOfBrick[b] (-1: not needed); all the level-0
    // bricks one level-L brick covers must name L alike (chooseBrickLevels does).
    std::size_t makeResident(const std::vector<int>& levelOfBrick);
    // Per level, the slots holding a brick the page table points at.
    std::vector<std::size_t> slotsPerLevel() const;
    // The per-voxel f'' pool (core/second_derivative.h), for the resident bricks and those made resident later.
    void enableSecondDerivatives();

    const BrickLayout& layout() const { return layout_; }
    Texture& volumeTexture() { return pool_; }
    const Texture& volumeTexture() const { return pool_; }
    const Texture& pageTable() const { return pageTable_; }
    const Texture& secondDerivatives() const { return secondDerivatives_; }
    std::size_t residentBricks() const { return resident_; }
    std::size_t uploadedBricks() const { return uploaded_; }  // since create

private:
    // Brick keys: level L's bricks (x fastest) follow those of the levels before, from levelBase_[L].
    int levelOfKey(std::size_t key) const;
    glm::ivec3 levelBrickCount(int level) const;
    void uploadBrick(std::size_t key, int slot);
    void uploadSecondDerivativeBrick(std::size_t key, int slot);
    void uploadPageTable();

    const Volume* volume_ = nullptr;
    std::vector<const Volume*> levels_;  // [0] volume_
    std::vector<std::size_t> levelBase_;
    VolumeTextureFormat format_;
    BrickLayout layout_;
    Texture pool_, pageTable_, secondDerivatives_;
    std::vector<int> slotOfBrick_;  // per key, -1: not resident
    std::vector<int> brickOfSlot_;  // the key, -1: free
    std::vector<int> levelOfBrick_;  // per level-0 brick, as last made resident
    std::size_t resident_ = 0, uploaded_ = 0;
};

// The level each level-0 brick is drawn from when the `needed` ones (per level-0 brick of a grid of `brickCount`)
// outnumber the `capacity` slots: all start at the finest level whose bricks covering a needed one fit, then, in the
// order of `priority` (per level-0 brick, smaller first; a coarse brick takes its covered needed bricks' least), a
// coarse brick is split into its needed children wherever the slots left allow (greedy fill). Bricks covered by a
// coarse one take its level, the others not needed -1. Levels go no further than `maxLevel`; throws Error (exit 3)
// when even that level's bricks do not fit.
std::vector<int> chooseBrickLevels(const glm::ivec3& brickCount, const std::vector<std::uint8_t>& needed,
                                   const std::vector<double>& priority, std::size_t capacity, int maxLevel);

}  // namespace volscope::gl
