// The classified volume of the shear-warp renderer and its run-length encodings (Lacroute & Levoy 1994, sec. 4).
//
// ClassifiedVolume: the volume cut into 8^3 bricks, each with the min/max of its voxel values (the min-max index of
// VolPack's vpCreateMinMaxOctree, one level deep). A transfer-function change reclassifies only bricks that can
// change: a brick whose value range maps to opacity <= the transparency threshold everywhere is marked transparent
// without touching a voxel; a brick whose table entries are the same in the old and the new table keeps its
// classified voxels; only the rest are looked up again. For integer voxels of up to 16 bits and a 1D table the lookup
// is done once per stored value (at most 65536 of them) and no classified copy is kept: the encodings hold each
// voxel's stored value (CompactVoxel), and the compositing kernels look its colour up in that table, as VolPack's
// run-length encoding keeps voxel fields that its lookup shader (vpSetLookupShader) turns into colours at render time.
// A TF edit then changes an encoding only where a voxel turns transparent or visible. Normals (grid central
// differences, quantized to a hemisphere octahedral map) are kept only for bricks that have been non-transparent,
// computed for a voxel when it first is.
//
// RleVolume: one run-length encoded copy per order of the axes (ShearWarpFactorization::axes: the cyclic one for each
// principal axis, and the one with i and j swapped), slice by slice along k, scanlines along i, with runs alternating
// transparent / non-transparent (starting with a transparent run, possibly empty). Only non-transparent voxels are
// stored, and the transparent ones of short gaps between them: a gap of at most maxFilledGap voxels inside a scanline
// is stored as zero voxels (opacity and colour 0) within one longer non-transparent run. A zero voxel's sample is what
// a transparent one gives, bit for bit, and a renderer pays less for a few of them than for the end of a run and the
// start of the next (shearwarp::Tuning::maxFilledGap). Each slice is padded by one voxel on every side in i and j
// (copies of the edge voxels), so that bilinear resampling clamps at the volume's edge as VoxelGrid::sample does.
// The copies of (a, b, c) and (a, c, b) hold the same scanlines, the voxel lines along a, only grouped into slices
// along c or along b; so, as Sweeney & Mueller (2002) reuse one run-length encoding for two principal axes, the
// renderer encodes one of each such pair and the other borrows its scanlines (RleVolume::borrow): three encodings at
// most, not six.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <type_traits>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

#include "core/transfer_function.h"
#include "core/volume.h"

namespace volscope {

// A classified voxel: colour premultiplied by opacity, and opacity, per unitDistance (uncorrected), in units of
// 1/65535; and its normal's index in a NormalTable.
struct ClassifiedVoxel {
    std::uint16_t premultiplied[4];
    std::uint16_t normal;
};
inline constexpr float kClassifiedScale = 1.0f / 65535.0f;
// A classified voxel of a compact encoding (ClassifiedVolume::compactEncoding): its colour's index in
// ClassifiedVolume::compactColours() (its stored value's, 0 for a zero voxel) and its normal's in a NormalTable.
struct CompactVoxel {
    std::uint16_t colour;
    std::uint16_t normal;
};

// Hemisphere octahedral normal quantization (two-sided lighting does not tell n from -n): 128 x 128 cells, about
// 0.7 degrees apart, and one extra index for "no usable normal".
struct NormalTable {
    static constexpr int kResolution = 128;
    static constexpr int kZeroNormal = kResolution * kResolution;
    static constexpr int kSize = kZeroNormal + 1;
    // The cell of n's direction (n / |n|_1, so n need not be unit length; float or double); kZeroNormal for n = 0.
    template <class T, glm::qualifier Q>
    static int encode(const glm::vec<3, T, Q>& n0) {
        const glm::vec<3, T, Q> n = n0.z < T(0) ? -n0 : n0;  // two-sided: fold onto z >= 0
        const T l1 = std::abs(n.x) + std::abs(n.y) + std::abs(n.z);
        if (!(l1 > T(0))) return kZeroNormal;
        const T px = n.x / l1, py = n.y / l1;  // the diamond |px| + |py| <= 1
        const T qx = px + py, qy = px - py;    // rotated onto the square [-1, 1]^2
        const int cx = std::clamp(static_cast<int>((qx + T(1)) * T(0.5) * T(kResolution)), 0, kResolution - 1);
        const int cy = std::clamp(static_cast<int>((qy + T(1)) * T(0.5) * T(kResolution)), 0, kResolution - 1);
        return cy * kResolution + cx;
    }
    static glm::dvec3 decode(int index);  // the cell centre's direction, unit length
};

class ClassifiedVolume {
public:
    static constexpr int kBrick = 8;
    static constexpr int kBrickVoxels = kBrick * kBrick * kBrick;
    using Rgba16 = std::array<std::uint16_t, 4>;

    struct Stats {
        int bricks = 0;
        int transparentBricks = 0;
        int reclassifiedBricks = 0;  // bricks whose voxels were looked up again (compact: some voxel's visibility
                                     // may have changed)
        int keptBricks = 0;          // non-transparent bricks whose classification did not change
        double prepareMs = 0.0;      // brick ranges (and gradient magnitudes), once per volume
        double classifyMs = 0.0;
        bool unchanged = false;      // the table was the one of the last classification: nothing was done
    };

    // Classifies `volume` with `table` (rgba per unitDistance). Voxels with opacity <= transparentAlpha are
    // transparent. A voxel whose gradient magnitude is at most kMinGradientFraction of the scene's largest has no
    // normal: spanMaxGradient, the scene's when it spans another volume (Scene::spanMaxGradientMagnitude), else the
    // volume's own. Reuses what it can of the previous call when the volume (and span) is the same. allowCompact
    // false: wide encodings even where compact ones would do (Tuning::compactVoxels; changing it starts afresh).
    Stats classify(const Volume& volume, const TfTable& table, double transparentAlpha, int threads,
                   bool allowCompact = true, std::optional<double> spanMaxGradient = std::nullopt);
    // Forgets the volume (call when it may have been replaced by another at the same address).
    void reset() { volume_ = nullptr; }

    const glm::ivec3& dims() const { return dims_; }
    const glm::ivec3& brickDims() const { return brickDims_; }
    int brickIndex(const glm::ivec3& voxel) const {
        const glm::ivec3 b = voxel / kBrick;
        return (b.z * brickDims_.y + b.y) * brickDims_.x + b.x;
    }
    bool brickTransparent(int brick) const { return slot_[brick] < 0; }
    // The classified voxel at `v` (inside the volume), or nothing when it is transparent. For tests: RleVolume reads
    // the bricks directly.
    std::optional<ClassifiedVoxel> voxel(const glm::ivec3& v) const;
    std::uint64_t nonTransparentVoxels() const { return nonTransparent_; }
    // Whether every voxel's colour is grey (premultiplied r = g = b): the table's colours are.
    bool greyColours() const { return greyColours_; }
    // Whether the encodings are compact (CompactVoxel: integer voxels of at most 16 bits, a 1D table, fewer than
    // 65536 stored values): their colours are compactColours()[voxel.colour], entry 0 a zero voxel's.
    bool compactEncoding() const { return compact_; }
    const Rgba16* compactColours() const { return compact_ ? byStored_.data() : nullptr; }
    // Bumped whenever some voxel's classification may have changed.
    std::uint64_t revision() const { return revision_; }
    // The revision of the classification that last changed what an encoding holds of brick b: reclassified, or made
    // transparent; for compact encodings only where a voxel's visibility may have changed (its colour is looked up).
    std::uint64_t brickRevision(int b) const { return brickRevision_[b]; }
    // Encodings older than this are of another volume (or another size) and must be redone whole.
    std::uint64_t layoutRevision() const { return layoutRevision_; }

private:
    friend class RleVolume;  // reads the bricks' colours and normals while encoding
    static constexpr std::uint16_t kNormalUnset = 0xffff;  // not a NormalTable index (kSize is 16385)

    // Per-brick storage of kBrickVoxels values for the bricks that have a slot, in chunks: growing it never moves
    // (or transiently doubles) what is there.
    template <class T>
    class BrickPool {
    public:
        static constexpr int kChunkBricks = 1024;
        T* brick(int slot) { return chunks_[slot / kChunkBricks].get() + std::size_t(slot % kChunkBricks) * kBrickVoxels; }
        const T* brick(int slot) const {
            return chunks_[slot / kChunkBricks].get() + std::size_t(slot % kChunkBricks) * kBrickVoxels;
        }
        void reserve(int slots) {
            while (int(chunks_.size()) * kChunkBricks < slots)
                chunks_.emplace_back(new T[std::size_t(kChunkBricks) * kBrickVoxels]);
        }
        void clear() { chunks_.clear(); }

    private:
        std::vector<std::unique_ptr<T[]>> chunks_;
    };

    void prepare(const Volume& volume, bool needGradientMagnitude, std::optional<double> spanMaxGradient, int threads);

    const Volume* volume_ = nullptr;
    glm::ivec3 dims_{0};
    glm::ivec3 brickDims_{0};
    const double* brickMin_ = nullptr;  // per brick, the volume's min-max index (Volume::brickRanges)
    const double* brickMax_ = nullptr;
    double storedMin_ = 0.0, storedMax_ = 0.0;   // the stored (unmapped) voxel values' range
    double minGradient_ = 0.0;                    // no usable normal at or below this gradient magnitude
    std::optional<double> spanMaxGradient_;       // what minGradient_ was taken from (classify)
    std::vector<float> gradientMagnitude_;        // per voxel, only for gradient-dependent tables
    std::vector<float> secondDerivative_;         // per voxel f'', only for tables with boundary emphasis
    std::vector<int> slot_;                       // per brick: its slot, or -1 when transparent
    std::vector<int> slotOf_;                     // per brick: its slot when it has ever had one, else -1
    int slots_ = 0;                               // slots handed out
    std::vector<std::uint16_t> visible_;          // per brick with a slot: its non-transparent voxels
    std::vector<std::uint64_t> brickRevision_;    // per brick: see brickRevision()
    std::uint64_t layoutRevision_ = 0;
    // The normals of the bricks with a slot (x fastest), computed for a voxel when it is first non-transparent
    // (kNormalUnset until then): normals do not depend on the table, and most voxels never need one.
    BrickPool<std::uint16_t> normals_;
    // Integer voxels of at most 16 bits with a 1D table: each stored value s classifies as
    // byStored_[s - storedMin_ + 1] (classified once per value that occurs; entry 0 is zero, a zero voxel's colour),
    // and the encodings look voxels up there: no classified copy of the bricks. Otherwise colours_ holds every voxel of
    // the bricks with a slot.
    bool byStoredValue_ = false;
    bool compact_ = false;                        // byStoredValue_ and the indices fit CompactVoxel::colour
    bool allowCompact_ = true;
    std::vector<Rgba16> byStored_;
    BrickPool<Rgba16> colours_;
    TfTable table_;                               // the table of the last classification
    double transparentAlpha_ = -1.0;
    std::uint64_t nonTransparent_ = 0;
    bool greyColours_ = false;
    std::uint64_t revision_ = 0;
};

// One padded scanline of an RleSlice, as the compositing kernels walk it: runs[0 .. runCount) alternate transparent /
// non-transparent from a transparent one and add up to ni + 2 (runCount 1: the scanline is transparent); `voxels`
// holds its non-transparent runs' voxels, ClassifiedVoxel or CompactVoxel (RleVolume::compact). An encoded slice's
// scanlines point into its own runs and voxels; a borrowed one's into the slices of the copy it shares (RleVolume::
// borrow).
struct RleScanline {
    const std::uint32_t* runs = nullptr;
    std::uint32_t runCount = 0;
    const void* voxels = nullptr;
    template <class Voxel>
    const Voxel* voxelsOf() const {
        return static_cast<const Voxel*>(voxels);
    }
};

// One slice of an RleVolume: (nj + 2) padded scanlines of ni + 2 voxels. The kernels read `scanlines` alone; runs,
// runStart, voxelStart and the voxel spans are the encoding's own storage, empty in a borrowed slice.
struct RleSlice {
    std::vector<RleScanline> scanlines;     // nj + 2 entries
    std::vector<std::uint32_t> runs;        // run lengths, per scanline alternating transparent / non-transparent
    std::vector<std::uint32_t> runStart;    // per scanline, its first run (nj + 3 entries)
    std::vector<std::uint32_t> voxelStart;  // per scanline, its first voxel (nj + 3 entries)
    // In the RleVolume's storage: the voxels of a compact encoding (ClassifiedVolume::compactEncoding) or of a wide
    // one; the other span is empty.
    std::span<const ClassifiedVoxel> voxels;
    std::span<const CompactVoxel> compactVoxels;
    template <class Voxel>
    std::span<const Voxel> voxelsOf() const {
        if constexpr (std::is_same_v<Voxel, CompactVoxel>) return compactVoxels;
        else return voxels;
    }
    template <class Voxel>
    void setVoxels(std::span<const Voxel> v) {
        if constexpr (std::is_same_v<Voxel, CompactVoxel>) compactVoxels = v;
        else voxels = v;
    }
    // The padded scanlines [occupiedBegin, occupiedEnd) hold every non-transparent voxel (equal: the slice has none),
    // at padded positions along i in [occupiedIBegin, occupiedIEnd).
    int occupiedBegin = 0, occupiedEnd = 0;
    int occupiedIBegin = 0, occupiedIEnd = 0;
};

// Storage for one encoding's voxels: one anonymous mapping that asks for transparent huge pages (2 MiB), so that the
// hundreds of MiB of a clinical volume's encoding cost hundreds of page faults, not a hundred thousand.
class VoxelStorageArena {
public:
    VoxelStorageArena() = default;
    explicit VoxelStorageArena(std::size_t bytes);
    VoxelStorageArena(VoxelStorageArena&& other) noexcept { swap(other); }
    VoxelStorageArena& operator=(VoxelStorageArena&& other) noexcept {
        VoxelStorageArena moved(std::move(other));
        swap(moved);
        return *this;
    }
    ~VoxelStorageArena();
    template <class Voxel>
    Voxel* data() const {
        return reinterpret_cast<Voxel*>(data_);
    }

private:
    void swap(VoxelStorageArena& other) noexcept {
        std::swap(mapping_, other.mapping_);
        std::swap(bytes_, other.bytes_);
        std::swap(data_, other.data_);
    }
    void* mapping_ = nullptr;
    std::size_t bytes_ = 0;
    unsigned char* data_ = nullptr;
};

class RleVolume {
public:
    // Encodes `classified` with i, j, k along index axes `axes` (ShearWarpFactorization::axes: scanlines along i),
    // gaps of at most maxFilledGap transparent voxels between non-transparent ones filled with zero voxels (0: none).
    // When this copy holds an earlier classification of the same volume for the same axes and gap, only the slices
    // through bricks that changed since are encoded again.
    void build(const ClassifiedVolume& classified, const glm::ivec3& axes, int maxFilledGap, int threads);
    // Serves axes (a, c, b) from `owner`, an encoded copy of (a, b, c) (Sweeney & Mueller 2002): both run-length encode
    // the same voxel lines along a, so slice k's padded scanline pj is the owner's slice pj - 1 (clamped to the
    // volume: the pads repeat the edge slices), scanline k + 1. Only the scanline table is made, no run or voxel
    // copied. Valid while the owner keeps that encoding (a build of the owner makes this copy invalid). The owner is
    // referred to by address: both live in ShearWarpRenderer's array of copies, which never moves.
    void borrow(const RleVolume& owner, int threads);
    // The copy that can share its encoding with this order of the axes (borrow): i kept, j and k swapped.
    static glm::ivec3 sharingAxes(const glm::ivec3& axes) { return {axes.x, axes.z, axes.y}; }

    bool valid(std::uint64_t classifiedRevision) const {
        return built_ && revision_ == classifiedRevision && (!owner_ || owner_->generation_ == ownerGeneration_);
    }
    bool encoded() const { return built_ && !owner_; }  // holds an encoding of its own (built, not borrowed)
    bool borrowed() const { return owner_ != nullptr; }
    // What this copy holds in memory: its voxels, runs and scanline tables; a borrowed one, its scanline table only.
    std::size_t bytes() const;
    const glm::ivec3& axes() const { return axes_; }
    bool compact() const { return compact_; }  // CompactVoxel (RleSlice::compactVoxels), else ClassifiedVoxel
    const glm::ivec3& dims() const { return dims_; }  // ni, nj, nk (unpadded)
    const RleSlice& slice(int k) const { return slices_[k]; }
    // Zero voxels of filled gaps included; a borrowed copy's are its owner's, whose store it reads.
    std::uint64_t storedVoxels() const { return stored_; }
    std::uint64_t runCount() const { return runs_; }
    double buildMs() const { return buildMs_; }
    int encodedSlices() const { return encodedSlices_; }  // by the last build

private:
    template <class Voxel>
    void encode(const ClassifiedVolume& classified, const std::vector<char>& layerChanged, int threads);

    bool built_ = false;
    std::uint64_t generation_ = 0;          // unique per build of an encoding, so that a borrower knows when its
                                            // owner changed
    const RleVolume* owner_ = nullptr;      // the copy this one borrows from (borrow), else null
    std::uint64_t ownerGeneration_ = 0;
    bool compact_ = false;
    std::uint64_t revision_ = 0;
    glm::ivec3 axes_{0, 1, 2};
    glm::ivec3 dims_{0};
    int maxFilledGap_ = 0;
    std::vector<RleSlice> slices_;
    VoxelStorageArena storage_;        // every slice's voxels
    std::vector<std::size_t> room_;    // per slice: the voxels its place in storage_ holds
    std::uint64_t stored_ = 0, runs_ = 0;
    double buildMs_ = 0.0;
    int encodedSlices_ = 0;
};

}  // namespace volscope
