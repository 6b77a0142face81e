#include "render/gl/brick_pool.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <limits>
#include <queue>
#include <string>

#include <unistd.h>

#include "core/error.h"
#include "core/voxel_grid.h"

namespace volscope::gl {

namespace {

// GL_NVX_gpu_memory_info and GL_ATI_meminfo tokens (not in glad's core profile header).
constexpr GLenum kGpuMemoryInfoDedicatedVidmemNvx = 0x9047;  // KiB
constexpr GLenum kTextureFreeMemoryAti = 0x87FC;             // 4 values, KiB; [0] is the free total

bool hasExtension(const char* name) {
    GLint count = 0;
    glGetIntegerv(GL_NUM_EXTENSIONS, &count);
    for (GLint i = 0; i < count; ++i) {
        const auto* e = reinterpret_cast<const char*>(glGetStringi(GL_EXTENSIONS, GLuint(i)));
        if (e && std::strcmp(e, name) == 0) return true;
    }
    return false;
}

std::string mibText(double bytes) {
    char text[32];
    std::snprintf(text, sizeof text, "%.1f MiB", bytes / (1024.0 * 1024.0));
    return text;
}

std::string dimsText(const glm::ivec3& d) {
    return std::to_string(d.x) + "x" + std::to_string(d.y) + "x" + std::to_string(d.z);
}

}  // namespace

int defaultGpuMemoryMib() {
    GLint kib[4] = {0, 0, 0, 0};
    if (hasExtension("GL_NVX_gpu_memory_info")) {
        glGetIntegerv(kGpuMemoryInfoDedicatedVidmemNvx, kib);
    } else if (hasExtension("GL_ATI_meminfo")) {
        glGetIntegerv(kTextureFreeMemoryAti, kib);
    }
    while (glGetError() != GL_NO_ERROR) {
    }
    if (kib[0] > 0) return std::max(kMinGpuMemoryMib, int(std::int64_t{kib[0]} * 3 / 4 / 1024));
    const long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGESIZE);
    const std::int64_t mib = pages > 0 && pageSize > 0 ? std::int64_t{pages} * pageSize / 2 / (1024 * 1024) : 1024;
    return int(std::clamp<std::int64_t>(mib, kMinGpuMemoryMib, kMaxGpuMemoryMib));
}

bool needsBricks(const glm::ivec3& dims, std::size_t bytesPerVoxel, int textureLimit, std::size_t budgetBytes,
                 int forcedBrickSize) {
    const std::size_t bytes = std::size_t(dims.x) * dims.y * dims.z * bytesPerVoxel;
    return forcedBrickSize > 0 || dims.x > textureLimit || dims.y > textureLimit || dims.z > textureLimit ||
           bytes > budgetBytes;
}

BrickLayout planBrickLayout(const glm::ivec3& dims, std::size_t bytesPerVoxel, int requestedBrickSize, int textureLimit,
                            std::size_t budgetBytes, int multipleOf) {
    constexpr int kAprons = kBrickApronLow + kBrickApronHigh;
    if (textureLimit <= kAprons)
        throw UsageError("a 3D-texture limit of " + std::to_string(textureLimit) + " texels leaves no room for a brick");
    BrickLayout l;
    l.volumeDims = dims;
    l.bytesPerVoxel = bytesPerVoxel;
    // The largest edge (a multiple of `multipleOf` where it can be) whose pool, one texture within the limit on every
    // axis, holds every brick the budget does: smaller bricks pack the limit's cube tighter around their aprons.
    int size = std::min(requestedBrickSize, textureLimit - kAprons);
    std::size_t wanted = 0;
    int perAxis = 0;
    for (bool first = true;; size -= (multipleOf > 0 && size > multipleOf) ? multipleOf : 1, first = false) {
        if (multipleOf > 0 && size > multipleOf) size -= size % multipleOf;
        l.brickSize = std::max(size, 1);
        l.brickCount = (dims + l.brickSize - 1) / l.brickSize;
        l.slotSize = l.brickSize + kAprons;
        const std::size_t budgetSlots = budgetBytes / l.slotBytes();
        if (budgetSlots == 0 && first)
            throw UsageError("--gpu-memory of " + mibText(double(budgetBytes)) + " cannot hold one brick of " +
                             std::to_string(l.slotSize) + "^3 voxels (" + mibText(double(l.slotBytes())) + ")");
        perAxis = textureLimit / l.slotSize;
        wanted = std::min(l.bricks(), budgetSlots);
        if (wanted > 0 && std::size_t(perAxis) * perAxis * perAxis >= wanted) break;
        if (size <= 1)
            throw Error("the " + dimsText(dims) + " volume's bricks do not fit one 3D texture of " +
                            std::to_string(textureLimit) + "^3 texels (the 3D-texture limit), at any brick size",
                        ExitCode::BadInput);
    }
    // The slot grid with the fewest slots that hold `wanted` (the pool is allocated whole).
    std::size_t best = std::numeric_limits<std::size_t>::max();
    for (int gx = 1; gx <= perAxis; ++gx)
        for (int gy = 1; gy <= perAxis && std::size_t(gx) * (gy - 1) < wanted; ++gy) {
            const std::size_t row = std::size_t(gx) * gy;
            const std::size_t gz = (wanted + row - 1) / row;
            if (gz > std::size_t(perAxis) || row * gz >= best) continue;
            best = row * gz;
            l.slotGrid = {gx, gy, int(gz)};
        }
    return l;
}

void BrickPool::create(const Volume& volume, const VolumeTextureFormat& format, const BrickLayout& layout) {
    volume_ = &volume;
    levels_ = {&volume};
    levelBase_ = {0, layout.bricks()};
    format_ = format;
    layout_ = layout;
    slotOfBrick_.assign(layout.bricks(), -1);
    brickOfSlot_.assign(std::size_t(layout.capacity()), -1);
    levelOfBrick_.assign(layout.bricks(), -1);
    resident_ = uploaded_ = 0;
    secondDerivatives_.reset();
    const glm::ivec3 dims = layout.poolDims();
    while (glGetError() != GL_NO_ERROR) {
    }
    pool_ = makeTexture();
    glBindTexture(GL_TEXTURE_3D, pool_.id());
    setTextureSampling(GL_TEXTURE_3D, false);
    glTexImage3D(GL_TEXTURE_3D, 0, GLint(format.internalFormat), dims.x, dims.y, dims.z, 0, format.format, format.type,
                 nullptr);
    const std::string what = "the " + dimsText(dims) + " brick pool (" + std::to_string(layout.capacity()) +
                             " slots of " + std::to_string(layout.slotSize) + "^3 " + format.name + " texels, " +
                             mibText(double(layout.slotBytes()) * layout.capacity()) + ")";
    checkGlError("allocating " + what);
    GLint width = 0;
    glGetTexLevelParameteriv(GL_TEXTURE_3D, 0, GL_TEXTURE_WIDTH, &width);
    if (width != dims.x) throw GlResourceError(what + " was not allocated; a CPU renderer still works");
    pageTable_ = makeTexture();
    uploadPageTable();
}

glm::ivec3 BrickPool::levelBrickCount(int level) const {
    // ceil(ceil(n / 2^L) / s) = ceil(n / (2^L s)): level L's bricks tile level 0's in 2^L-cubes.
    return (layout_.brickCount + (1 << level) - 1) >> level;
}

int BrickPool::levelOfKey(std::size_t key) const {
    int level = 0;
    while (key >= levelBase_[std::size_t(level) + 1]) ++level;
    return level;
}

void BrickPool::setLevels(std::vector<const Volume*> coarserLevels) {
    VS_CHECK(volume_ != nullptr);  // was create called?
    std::vector<const Volume*> levels = {volume_};
    levels.insert(levels.end(), coarserLevels.begin(), coarserLevels.end());
    if (levels == levels_) return;
    // The level-0 keys stay; every coarser brick is dropped, its slot freed.
    for (int& key : brickOfSlot_)
        if (key >= 0 && std::size_t(key) >= layout_.bricks()) {
            key = -1;
            --resident_;
        }
    levels_ = std::move(levels);
    levelBase_.assign(1, 0);
    for (std::size_t l = 0; l < levels_.size(); ++l) {
        const glm::ivec3 c = levelBrickCount(int(l));
        VS_CHECK(levels_[l]->dims() == (layout_.volumeDims + (1 << l) - 1) >> int(l));  // each the halving of the last?
        levelBase_.push_back(levelBase_.back() + std::size_t(c.x) * c.y * c.z);
    }
    slotOfBrick_.resize(layout_.bricks());
    slotOfBrick_.resize(levelBase_.back(), -1);
    for (int& level : levelOfBrick_)
        if (level > 0) level = -1;
}

std::size_t BrickPool::makeResident(const std::vector<std::uint8_t>& needed) {
    VS_CHECK_EQ(needed.size(), layout_.bricks());
    std::vector<int> levelOfBrick(needed.size());
    for (std::size_t b = 0; b < needed.size(); ++b) levelOfBrick[b] = needed[b] ? 0 : -1;
    return makeResident(levelOfBrick);
}

std::size_t BrickPool::makeResident(const std::vector<int>& levelOfBrick) {
    VS_CHECK_EQ(levelOfBrick.size(), layout_.bricks());
    const glm::ivec3 n = layout_.brickCount;
    std::vector<std::uint8_t> needed(slotOfBrick_.size(), std::uint8_t{0});
    for (std::size_t b = 0; b < levelOfBrick.size(); ++b) {
        const int level = levelOfBrick[b];
        if (level < 0) continue;
        VS_CHECK_LT(std::size_t(level), levels_.size());  // were the levels given (setLevels)?
        const glm::ivec3 brick = glm::ivec3(int(b % std::size_t(n.x)), int(b / std::size_t(n.x) % std::size_t(n.y)),
                                            int(b / (std::size_t(n.x) * n.y))) >> level;
        const glm::ivec3 c = levelBrickCount(level);
        needed[levelBase_[std::size_t(level)] + (std::size_t(brick.z) * c.y + brick.y) * c.x + brick.x] = 1;
    }
    const std::size_t count = std::size_t(std::count(needed.begin(), needed.end(), std::uint8_t{1}));
    if (count > std::size_t(layout_.capacity()))
        throw Error("the volume's " + std::to_string(count) + " visible bricks of " + std::to_string(layout_.brickSize) +
                        "^3 voxels need " + mibText(double(count) * layout_.slotBytes()) + " of GPU memory; the budget holds " +
                        std::to_string(layout_.capacity()) + " (" +
                        mibText(double(layout_.capacity()) * layout_.slotBytes()) + ", --gpu-memory)",
                    ExitCode::BadInput);
    std::size_t uploaded = 0;
    int nextSlot = 0;  // free slots first, then those of bricks no longer needed
    auto takeSlot = [&]() {
        for (; nextSlot < layout_.capacity(); ++nextSlot)
            if (brickOfSlot_[nextSlot] < 0) return nextSlot++;
        for (int s = 0; s < layout_.capacity(); ++s)
            if (!needed[std::size_t(brickOfSlot_[s])]) {
                slotOfBrick_[std::size_t(brickOfSlot_[s])] = -1;
                --resident_;
                return s;
            }
        VS_CHECK(false);  // the count above said there is a slot
        return -1;
    };
    for (std::size_t key = 0; key < needed.size(); ++key) {
        if (!needed[key] || slotOfBrick_[key] >= 0) continue;
        const int slot = takeSlot();
        brickOfSlot_[std::size_t(slot)] = int(key);
        slotOfBrick_[key] = slot;
        ++resident_;
        uploadBrick(key, slot);
        if (secondDerivatives_) uploadSecondDerivativeBrick(key, slot);
        ++uploaded;
    }
    const bool levelsChanged = levelOfBrick != levelOfBrick_;
    levelOfBrick_ = levelOfBrick;
    if (uploaded > 0 || levelsChanged) uploadPageTable();
    uploaded_ += uploaded;
    return uploaded;
}

std::vector<std::size_t> BrickPool::slotsPerLevel() const {
    std::vector<std::size_t> slots(levels_.size(), 0);
    for (std::size_t key = 0; key < slotOfBrick_.size(); ++key) {
        if (slotOfBrick_[key] < 0) continue;
        const int level = levelOfKey(key);
        // A level-0 brick no longer needed still counts while the page table points at it (uploadPageTable).
        if (level > 0 || levelOfBrick_[key] <= 0) ++slots[std::size_t(level)];
    }
    return slots;
}

void BrickPool::enableSecondDerivatives() {
    if (secondDerivatives_) return;
    const glm::ivec3 dims = layout_.poolDims();
    while (glGetError() != GL_NO_ERROR) {
    }
    secondDerivatives_ = makeTexture();
    glBindTexture(GL_TEXTURE_3D, secondDerivatives_.id());
    setTextureSampling(GL_TEXTURE_3D, false);
    glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, dims.x, dims.y, dims.z, 0, GL_RED, GL_FLOAT, nullptr);
    checkGlError("allocating the " + dimsText(dims) + " second-derivative brick pool (R32F)");
    for (std::size_t key = 0; key < slotOfBrick_.size(); ++key)
        if (slotOfBrick_[key] >= 0) uploadSecondDerivativeBrick(key, slotOfBrick_[key]);
}

namespace {

// Where a slot's voxels come from: level `level`'s brick `brick` (x fastest) of its `count` bricks, `dims` voxels.
struct SlotSource {
    glm::ivec3 dims, count;
    std::size_t brick;
};

// Calls f(texel, i, j, k) for the slot's texels in order (x fastest), with the voxel each holds: the brick's voxels
// and the apron, clamped to the level's volume.
template <class F>
void forSlotVoxels(const BrickLayout& l, const SlotSource& source, F&& f) {
    const glm::ivec3 b(int(source.brick % std::size_t(source.count.x)),
                       int(source.brick / std::size_t(source.count.x) % std::size_t(source.count.y)),
                       int(source.brick / (std::size_t(source.count.x) * source.count.y)));
    const glm::ivec3 first = b * l.brickSize - kBrickApronLow;
    const glm::ivec3 last = source.dims - 1;
    std::size_t o = 0;
    for (int z = 0; z < l.slotSize; ++z) {
        const int k = std::clamp(first.z + z, 0, last.z);
        for (int y = 0; y < l.slotSize; ++y) {
            const int j = std::clamp(first.y + y, 0, last.y);
            for (int x = 0; x < l.slotSize; ++x, ++o) f(o, std::clamp(first.x + x, 0, last.x), j, k);
        }
    }
}

void subImage(const Texture& texture, const BrickLayout& l, int slot, GLenum format, GLenum type, const void* data) {
    const glm::ivec3 origin = l.slotOrigin(slot);
    glBindTexture(GL_TEXTURE_3D, texture.id());
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexSubImage3D(GL_TEXTURE_3D, 0, origin.x, origin.y, origin.z, l.slotSize, l.slotSize, l.slotSize, format, type,
                    data);
}

}  // namespace

void BrickPool::uploadBrick(std::size_t key, int slot) {
    const int level = levelOfKey(key);
    const Volume& volume = *levels_[std::size_t(level)];
    const SlotSource source{volume.dims(), levelBrickCount(level), key - levelBase_[std::size_t(level)]};
    const std::size_t texels = std::size_t(layout_.slotSize) * layout_.slotSize * layout_.slotSize;
    // One slot of staging at a time, never a whole-volume copy.
    visitVoxelGrid(volume, [&](const auto& grid) {
        using T = std::remove_cvref_t<decltype(*grid.data)>;
        if (format_.convertToFloat) {
            std::vector<float> staging(texels);
            forSlotVoxels(layout_, source, [&](std::size_t o, int i, int j, int k) {
                staging[o] = float(double(grid.data[volume.index(i, j, k)]) / format_.normaliser);
            });
            subImage(pool_, layout_, slot, format_.format, format_.type, staging.data());
        } else {
            std::vector<T> staging(texels);
            forSlotVoxels(layout_, source, [&](std::size_t o, int i, int j, int k) {
                staging[o] = grid.data[volume.index(i, j, k)];
            });
            subImage(pool_, layout_, slot, format_.format, format_.type, staging.data());
        }
    });
    checkGlError("uploading brick " + std::to_string(source.brick) + " of level " + std::to_string(level) + " of the " +
                 dimsText(layout_.volumeDims) + " volume");
}

void BrickPool::uploadSecondDerivativeBrick(std::size_t key, int slot) {
    const int level = levelOfKey(key);
    const Volume& volume = *levels_[std::size_t(level)];
    const SlotSource source{volume.dims(), levelBrickCount(level), key - levelBase_[std::size_t(level)]};
    const std::size_t texels = std::size_t(layout_.slotSize) * layout_.slotSize * layout_.slotSize;
    std::vector<float> staging(texels);
    visitVoxelGrid(volume, [&](const auto& grid) {
        // As uploadSecondDerivatives: secondDerivativeVolume's float, then into shader units.
        forSlotVoxels(layout_, source, [&](std::size_t o, int i, int j, int k) {
            staging[o] = float(format_.toShaderDerivative(float(grid.gridSecondDerivative(i, j, k))));
        });
    });
    subImage(secondDerivatives_, layout_, slot, GL_RED, GL_FLOAT, staging.data());
    checkGlError("uploading the second derivatives of brick " + std::to_string(source.brick) + " of level " +
                 std::to_string(level));
}

void BrickPool::uploadPageTable() {
    // Per level-0 brick the offset from its level's voxel indices to their texels in the pool (slot origin - first
    // voxel with the apron, of the level-L brick covering it), and its level + 1 when resident: one fetch and an add
    // per sample in the shader. A level-0 brick no longer needed stays pointed at while resident.
    const glm::ivec3 n = layout_.brickCount;
    std::vector<glm::ivec4> entries(layout_.bricks(), glm::ivec4(0));
    for (std::size_t b = 0; b < entries.size(); ++b) {
        const int level = std::max(levelOfBrick_[b], 0);
        const glm::ivec3 brick = glm::ivec3(int(b % std::size_t(n.x)), int(b / std::size_t(n.x) % std::size_t(n.y)),
                                            int(b / (std::size_t(n.x) * n.y))) >> level;
        const glm::ivec3 c = levelBrickCount(level);
        const int slot = slotOfBrick_[levelBase_[std::size_t(level)] + (std::size_t(brick.z) * c.y + brick.y) * c.x +
                                      std::size_t(brick.x)];
        if (slot < 0) continue;
        entries[b] = glm::ivec4(layout_.slotOrigin(slot) - (brick * layout_.brickSize - kBrickApronLow), level + 1);
    }
    glBindTexture(GL_TEXTURE_3D, pageTable_.id());
    setTextureSampling(GL_TEXTURE_3D, false);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    glTexImage3D(GL_TEXTURE_3D, 0, GL_RGBA32I, n.x, n.y, n.z, 0, GL_RGBA_INTEGER, GL_INT, entries.data());
    checkGlError("uploading the brick page table (" + dimsText(n) + " bricks)");
}

std::vector<int> chooseBrickLevels(const glm::ivec3& brickCount, const std::vector<std::uint8_t>& needed,
                                   const std::vector<double>& priority, std::size_t capacity, int maxLevel) {
    const std::size_t n0 = std::size_t(brickCount.x) * brickCount.y * brickCount.z;
    VS_CHECK_EQ(needed.size(), n0);
    VS_CHECK_EQ(priority.size(), n0);
    VS_CHECK(maxLevel >= 0);
    auto countAt = [&](int level) { return (brickCount + (1 << level) - 1) >> level; };
    auto coords = [&](std::size_t b) {
        return glm::ivec3(int(b % std::size_t(brickCount.x)), int(b / std::size_t(brickCount.x) % std::size_t(brickCount.y)),
                          int(b / (std::size_t(brickCount.x) * brickCount.y)));
    };
    auto indexAt = [&](int level, const glm::ivec3& u) {
        const glm::ivec3 c = countAt(level);
        return (std::size_t(u.z) * c.y + u.y) * c.x + std::size_t(u.x);
    };
    // Per level, per brick: whether it covers a needed level-0 brick, and the least priority of those.
    std::vector<std::vector<double>> least(std::size_t(maxLevel) + 1);
    std::vector<std::size_t> neededAt(std::size_t(maxLevel) + 1, 0);
    for (int level = 0; level <= maxLevel; ++level) {
        const glm::ivec3 c = countAt(level);
        std::vector<double>& l = least[std::size_t(level)];
        l.assign(std::size_t(c.x) * c.y * c.z, std::numeric_limits<double>::infinity());
        for (std::size_t b = 0; b < n0; ++b)
            if (needed[b]) l[indexAt(level, coords(b) >> level)] = std::min(l[indexAt(level, coords(b) >> level)], priority[b]);
        neededAt[std::size_t(level)] = std::size_t(std::count_if(l.begin(), l.end(), [](double p) { return p < std::numeric_limits<double>::infinity(); }));
    }
    int start = 0;
    while (neededAt[std::size_t(start)] > capacity) {
        if (start == maxLevel)
            throw Error("the volume's bricks do not fit the GPU-memory budget even at its coarsest level: " +
                            std::to_string(neededAt[0]) + " bricks needed at full resolution, " +
                            std::to_string(neededAt[std::size_t(maxLevel)]) + " at level " + std::to_string(maxLevel) +
                            ", the budget holds " + std::to_string(capacity) + " (--gpu-memory)",
                        ExitCode::BadInput);
        ++start;
    }
    // Greedy fill, nearest first: a brick is split when its needed children fit in the slots left.
    struct Unit {
        double priority;
        int level;
        glm::ivec3 brick;
        bool operator<(const Unit& o) const { return priority > o.priority; }  // std::priority_queue: least on top
    };
    std::priority_queue<Unit> queue;
    std::vector<Unit> chosen;
    const glm::ivec3 startCount = countAt(start);
    for (int z = 0; z < startCount.z; ++z)
        for (int y = 0; y < startCount.y; ++y)
            for (int x = 0; x < startCount.x; ++x) {
                const double p = least[std::size_t(start)][indexAt(start, {x, y, z})];
                if (p < std::numeric_limits<double>::infinity()) queue.push({p, start, {x, y, z}});
            }
    std::size_t used = neededAt[std::size_t(start)];
    while (!queue.empty()) {
        const Unit u = queue.top();
        queue.pop();
        std::vector<Unit> children;
        if (u.level > 0) {
            const int level = u.level - 1;
            const glm::ivec3 c = countAt(level);
            for (int z = 0; z < 2; ++z)
                for (int y = 0; y < 2; ++y)
                    for (int x = 0; x < 2; ++x) {
                        const glm::ivec3 child = u.brick * 2 + glm::ivec3(x, y, z);
                        if (glm::any(glm::greaterThanEqual(child, c))) continue;
                        const double p = least[std::size_t(level)][indexAt(level, child)];
                        if (p < std::numeric_limits<double>::infinity()) children.push_back({p, level, child});
                    }
        }
        if (u.level == 0 || used + children.size() - 1 > capacity) {
            chosen.push_back(u);
            continue;
        }
        used += children.size() - 1;
        for (const Unit& child : children) queue.push(child);
    }
    std::vector<int> levelOfBrick(n0, -1);
    for (const Unit& u : chosen) {
        // Every level-0 brick the unit covers, needed or not, reads its level: no hole beside a coarse neighbour.
        const glm::ivec3 first = u.brick << u.level, last = glm::min((u.brick + 1) << u.level, brickCount);
        for (int z = first.z; z < last.z; ++z)
            for (int y = first.y; y < last.y; ++y)
                for (int x = first.x; x < last.x; ++x) {
                    const std::size_t b = indexAt(0, {x, y, z});
                    if (u.level > 0 || needed[b]) levelOfBrick[b] = u.level;
                }
    }
    return levelOfBrick;
}

}  // namespace volscope::gl
