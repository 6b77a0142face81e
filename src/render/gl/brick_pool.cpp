#include "render/gl/brick_pool.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <limits>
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
    format_ = format;
    layout_ = layout;
    slotOfBrick_.assign(layout.bricks(), -1);
    brickOfSlot_.assign(std::size_t(layout.capacity()), -1);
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

std::size_t BrickPool::makeResident(const std::vector<std::uint8_t>& needed) {
    VS_CHECK_EQ(needed.size(), layout_.bricks());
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
    for (std::size_t b = 0; b < needed.size(); ++b) {
        if (!needed[b] || slotOfBrick_[b] >= 0) continue;
        const int slot = takeSlot();
        brickOfSlot_[std::size_t(slot)] = int(b);
        slotOfBrick_[b] = slot;
        ++resident_;
        uploadBrick(b, slot);
        if (secondDerivatives_) uploadSecondDerivativeBrick(b, slot);
        ++uploaded;
    }
    if (uploaded > 0) uploadPageTable();
    uploaded_ += uploaded;
    return uploaded;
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
    for (std::size_t b = 0; b < slotOfBrick_.size(); ++b)
        if (slotOfBrick_[b] >= 0) uploadSecondDerivativeBrick(b, slotOfBrick_[b]);
}

namespace {

// Calls f(texel, i, j, k) for the slot's texels in order (x fastest), with the voxel each holds: the brick's voxels
// and the apron, clamped to the volume.
template <class F>
void forSlotVoxels(const BrickLayout& l, std::size_t brick, F&& f) {
    const glm::ivec3 b(int(brick % std::size_t(l.brickCount.x)),
                       int(brick / std::size_t(l.brickCount.x) % std::size_t(l.brickCount.y)),
                       int(brick / (std::size_t(l.brickCount.x) * l.brickCount.y)));
    const glm::ivec3 first = b * l.brickSize - kBrickApronLow;
    const glm::ivec3 last = l.volumeDims - 1;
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

void BrickPool::uploadBrick(std::size_t brick, int slot) {
    const std::size_t texels = std::size_t(layout_.slotSize) * layout_.slotSize * layout_.slotSize;
    // One slot of staging at a time, never a whole-volume copy.
    visitVoxelGrid(*volume_, [&](const auto& grid) {
        using T = std::remove_cvref_t<decltype(*grid.data)>;
        if (format_.convertToFloat) {
            std::vector<float> staging(texels);
            forSlotVoxels(layout_, brick, [&](std::size_t o, int i, int j, int k) {
                staging[o] = float(double(grid.data[volume_->index(i, j, k)]) / format_.normaliser);
            });
            subImage(pool_, layout_, slot, format_.format, format_.type, staging.data());
        } else {
            std::vector<T> staging(texels);
            forSlotVoxels(layout_, brick, [&](std::size_t o, int i, int j, int k) {
                staging[o] = grid.data[volume_->index(i, j, k)];
            });
            subImage(pool_, layout_, slot, format_.format, format_.type, staging.data());
        }
    });
    checkGlError("uploading brick " + std::to_string(brick) + " of the " + dimsText(layout_.volumeDims) + " volume");
}

void BrickPool::uploadSecondDerivativeBrick(std::size_t brick, int slot) {
    const std::size_t texels = std::size_t(layout_.slotSize) * layout_.slotSize * layout_.slotSize;
    std::vector<float> staging(texels);
    visitVoxelGrid(*volume_, [&](const auto& grid) {
        // As uploadSecondDerivatives: secondDerivativeVolume's float, then into shader units.
        forSlotVoxels(layout_, brick, [&](std::size_t o, int i, int j, int k) {
            staging[o] = float(format_.toShaderDerivative(float(grid.gridSecondDerivative(i, j, k))));
        });
    });
    subImage(secondDerivatives_, layout_, slot, GL_RED, GL_FLOAT, staging.data());
    checkGlError("uploading the second derivatives of brick " + std::to_string(brick));
}

void BrickPool::uploadPageTable() {
    // Per brick the offset from its voxels' indices to their texels in the pool (slot origin - first voxel with the
    // apron), and 1 when resident: one fetch and an add per sample in the shader.
    const glm::ivec3 n = layout_.brickCount;
    std::vector<glm::ivec4> entries(layout_.bricks(), glm::ivec4(0));
    for (std::size_t b = 0; b < entries.size(); ++b) {
        if (slotOfBrick_[b] < 0) continue;
        const glm::ivec3 brick(int(b % std::size_t(n.x)), int(b / std::size_t(n.x) % std::size_t(n.y)),
                               int(b / (std::size_t(n.x) * n.y)));
        entries[b] = glm::ivec4(layout_.slotOrigin(slotOfBrick_[b]) - (brick * layout_.brickSize - kBrickApronLow), 1);
    }
    glBindTexture(GL_TEXTURE_3D, pageTable_.id());
    setTextureSampling(GL_TEXTURE_3D, false);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    glTexImage3D(GL_TEXTURE_3D, 0, GL_RGBA32I, n.x, n.y, n.z, 0, GL_RGBA_INTEGER, GL_INT, entries.data());
    checkGlError("uploading the brick page table (" + dimsText(n) + " bricks)");
}

}  // namespace volscope::gl
