#include "render/shearwarp/rle_volume.h"

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <climits>
#include <cmath>
#include <limits>
#include <new>
#include <type_traits>

#include "core/error.h"
#include "core/optics.h"
#include "core/second_derivative.h"
#include "core/voxel_grid.h"
#include "render/shearwarp/parallel.h"

namespace volscope {

using shearwarp::parallelFor;

namespace {

double millisecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

std::uint16_t quantize(double x) {
    return static_cast<std::uint16_t>(std::lround(std::clamp(x, 0.0, 1.0) * 65535.0));
}

// Range maximum over table entries in O(1) per query (a sparse table: level l holds maxima of 2^l entries).
class RangeMax {
public:
    explicit RangeMax(std::vector<float> values) {
        levels_.push_back(std::move(values));
        const int n = static_cast<int>(levels_[0].size());
        for (int width = 2; width <= n; width *= 2) {
            const std::vector<float>& prev = levels_.back();
            std::vector<float> next(n - width + 1);
            for (int i = 0; i + width <= n; ++i) next[i] = std::max(prev[i], prev[i + width / 2]);
            levels_.push_back(std::move(next));
        }
    }
    float max(int lo, int hi) const {  // inclusive
        int level = 0;
        while ((2 << level) <= hi - lo + 1) ++level;
        return std::max(levels_[level][lo], levels_[level][hi - (1 << level) + 1]);
    }

private:
    std::vector<std::vector<float>> levels_;
};

bool sameLayout(const TfTable& a, const TfTable& b) {
    return a.valueCount == b.valueCount && a.gradientCount == b.gradientCount && a.valueMin == b.valueMin &&
           a.valueMax == b.valueMax && a.gradientMax == b.gradientMax && a.rgba.size() == b.rgba.size();
}

}  // namespace

// --- NormalTable -------------------------------------------------------------------------------------------------

glm::dvec3 NormalTable::decode(int index) {
    if (index == kZeroNormal) return glm::dvec3(0.0);
    const double qx = (index % kResolution + 0.5) / kResolution * 2.0 - 1.0;
    const double qy = (index / kResolution + 0.5) / kResolution * 2.0 - 1.0;
    const double px = 0.5 * (qx + qy), py = 0.5 * (qx - qy);
    return glm::normalize(glm::dvec3(px, py, 1.0 - std::abs(px) - std::abs(py)));
}

// --- ClassifiedVolume --------------------------------------------------------------------------------------------

namespace {

// The gradient magnitude at or below which a voxel has no usable normal: kMinGradientFraction of the volume's largest
// (as every renderer takes it), or of the span's (Scene::setSpan) when the scene spans another volume. For integer
// voxels the volume's largest is bounded by the stored range: |g| <= |slope| R |(1 / 2 s_x, 1 / 2 s_y, 1 / 2 s_z)| for
// differences of at most R, while a non-zero difference of integers gives |g| >= |slope| / (2 max s). Where that
// fraction of the bound is below the smallest non-zero magnitude, "above the threshold" is "non-zero" whatever the
// largest gradient is, and the volume's statistics (a pass over every voxel's gradient) are not needed. The margins
// cover rounding in both magnitudes.
template <class Grid>
double minGradientMagnitude(const Volume& volume, const Grid& grid, double storedMin, double storedMax,
                            std::optional<double> spanMaxGradient) {
    if (spanMaxGradient) return *spanMaxGradient > 0.0 ? kMinGradientFraction * *spanMaxGradient : 0.0;
    using T = std::remove_const_t<std::remove_pointer_t<decltype(grid.data)>>;
    if constexpr (std::is_integral_v<T>) {
        const glm::dvec3 s = grid.spacing;
        const double slope = std::abs(grid.mapping.slope);
        const double upper = slope * (storedMax - storedMin) * glm::length(0.5 / s);
        const double lowest = slope / (2.0 * std::max({s.x, s.y, s.z}));
        if (kMinGradientFraction * upper * (1.0 + 1e-6) < lowest * (1.0 - 1e-6)) return 0.0;
    }
    const double maxGradient = volume.maxGradientMagnitude();
    return maxGradient > 0.0 ? kMinGradientFraction * maxGradient : 0.0;
}

// The quantized normal of voxel (i, j, k): VoxelGrid::gridGradient's central differences, read without clamping
// where the voxel's neighbours are all inside (the same operations, so the same bits).
template <class Grid>
std::uint16_t normalAt(const Grid& grid, int i, int j, int k, double minGradient) {
    const glm::ivec3 d = grid.dims;
    glm::dvec3 g;
    if (i > 0 && j > 0 && k > 0 && i + 1 < d.x && j + 1 < d.y && k + 1 < d.z) {
        const std::size_t sx = 1, sy = std::size_t(d.x), sz = std::size_t(d.x) * d.y;
        const auto* v = grid.data + (std::size_t(k) * d.y + j) * d.x + i;
        const glm::dvec3 c{(double(v[sx]) - double(v[-std::ptrdiff_t(sx)])) / (2.0 * grid.spacing.x),
                           (double(v[sy]) - double(v[-std::ptrdiff_t(sy)])) / (2.0 * grid.spacing.y),
                           (double(v[sz]) - double(v[-std::ptrdiff_t(sz)])) / (2.0 * grid.spacing.z)};
        g = grid.direction * (grid.mapping.slope * c);
    } else {
        g = grid.gridGradient(i, j, k);
    }
    const double length = gradientMagnitude(g);
    return std::uint16_t(length > minGradient ? NormalTable::encode(g / length) : NormalTable::kZeroNormal);
}

}  // namespace

void ClassifiedVolume::prepare(const Volume& volume, bool needGradientMagnitude, std::optional<double> spanMaxGradient,
                               int threads) {
    // Another span gives other normals (some become zero or non-zero): start afresh.
    const bool sameVolume = volume_ == &volume && dims_ == volume.dims() && spanMaxGradient_ == spanMaxGradient;
    if (sameVolume && (!needGradientMagnitude || !gradientMagnitude_.empty())) return;
    const glm::ivec3 dims = volume.dims();
    if (!sameVolume) {
        volume_ = &volume;
        dims_ = dims;
        brickDims_ = (dims + (kBrick - 1)) / kBrick;
        const int bricks = brickDims_.x * brickDims_.y * brickDims_.z;
        slot_.assign(bricks, -1);
        slotOf_.assign(bricks, -1);
        slots_ = 0;
        visible_.assign(bricks, 0);
        brickRevision_.assign(bricks, 0);
        layoutRevision_ = revision_ + 1;  // encodings of an earlier volume are void as a whole
        normals_.clear();
        colours_.clear();
        byStored_.clear();
        byStoredValue_ = compact_ = false;
        table_ = TfTable{};
        greyColours_ = false;
        transparentAlpha_ = -1.0;
        gradientMagnitude_.clear();
        secondDerivative_.clear();
    }
    visitVoxelGrid(volume, [&](const auto& grid) {
        if (needGradientMagnitude) {
            gradientMagnitude_.assign(std::size_t(volume.voxelCount()), 0.0f);
            parallelFor(threads, dims.z, 1, [&](int k, int) {
                for (int j = 0; j < dims.y; ++j)
                    for (int i = 0; i < dims.x; ++i)
                        gradientMagnitude_[volume.index(i, j, k)] =
                            static_cast<float>(gradientMagnitude(grid.gridGradient(i, j, k)));
            });
        }
        if (sameVolume) return;
        // The bricks' ranges come from the volume's min-max index (core/brick_ranges.h), shared with the other
        // renderers and computed once per volume.
        const BrickRanges& ranges = volume.brickRanges();
        VS_CHECK(ranges.brickSize == kBrick);
        brickMin_ = ranges.minValue.data();
        brickMax_ = ranges.maxValue.data();
        storedMin_ = ranges.storedMin;
        storedMax_ = ranges.storedMax;
        minGradient_ = minGradientMagnitude(volume, grid, storedMin_, storedMax_, spanMaxGradient);
        spanMaxGradient_ = spanMaxGradient;
    });
}

ClassifiedVolume::Stats ClassifiedVolume::classify(const Volume& volume, const TfTable& table, double transparentAlpha,
                                                   int threads, bool allowCompact,
                                                   std::optional<double> spanMaxGradient) {
    if (allowCompact != allowCompact_) reset();
    allowCompact_ = allowCompact;
    Stats stats;
    auto start = std::chrono::steady_clock::now();
    VS_CHECK_GT(table.valueCount, 1);
    const bool gradientTable = table.gradientCount > 1;
    const bool firstTime = volume_ != &volume || dims_ != volume.dims() || table_.rgba.empty() ||
                           spanMaxGradient_ != spanMaxGradient;
    prepare(volume, gradientTable, spanMaxGradient, threads);
    if (firstTime || gradientTable) stats.prepareMs = millisecondsSince(start);
    start = std::chrono::steady_clock::now();

    // Boundary emphasis (the TF's f'' axis): classify with the per-voxel f'' that the GL renderers sample too
    // (core/second_derivative.h), computed once per volume.
    const bool emphasis = table.usesSecondDerivative();
    if (emphasis && secondDerivative_.empty()) secondDerivative_ = secondDerivativeVolume(volume);

    // Per value entry: its largest alpha over every gradient row (and f'', with emphasis), and whether it changed
    // since the last table.
    const int n = table.valueCount;
    const RangeMax rangeMax(table.maxAlphaPerValue());
    const bool comparable = !firstTime && sameLayout(table, table_) && transparentAlpha == transparentAlpha_ &&
                            table.emphasis.rgba == table_.emphasis.rgba;
    std::vector<int> changedBefore(n + 1, 0);  // changedBefore[i]: entries < i that differ
    for (int i = 0; i < n; ++i) {
        bool changed = !comparable;
        for (int j = 0; j < table.gradientCount && !changed; ++j) {
            const std::size_t e = std::size_t(j) * n + i;
            changed = table.rgba[e] != table_.rgba[e];
        }
        changedBefore[i + 1] = changedBefore[i] + (changed ? 1 : 0);
    }
    if (comparable && changedBefore[n] == 0) {  // the same table: nothing to do
        stats.bricks = brickDims_.x * brickDims_.y * brickDims_.z;
        stats.unchanged = true;
        return stats;
    }

    // The classified colour of one value: premultiplied and quantized, zero at or below the threshold.
    auto classifyValue = [&](double value, double gradientMagnitude, double secondDerivative, Rgba16& out) {
        // TfTable::lookup classifies with f'' only when the table has the third axis (splatting calls it so too).
        const glm::dvec4 rgba = table.lookup(value, gradientMagnitude, secondDerivative);
        if (!(rgba.a > transparentAlpha)) {
            out = Rgba16{0, 0, 0, 0};
            return;
        }
        const glm::dvec4 p = premultiply(glm::dvec3(rgba), rgba.a);
        for (int ch = 0; ch < 4; ++ch) out[ch] = quantize(p[ch]);
    };
    // Integer voxels of at most 16 bits with a 1D table: classify each stored value that occurs once, into a table
    // indexed by it (the same numbers as a lookup per voxel, without the doubles), which the encodings read.
    bool byStoredValue = false;
    const int storedMin = static_cast<int>(storedMin_);
    std::vector<Rgba16> byStored;
    visitVoxelGrid(volume, [&](const auto& grid) {
        using T = std::remove_const_t<std::remove_pointer_t<decltype(grid.data)>>;
        if constexpr (std::is_integral_v<T> && sizeof(T) <= 2) byStoredValue = !gradientTable;
        if (!byStoredValue) return;
        byStored.assign(std::size_t(static_cast<int>(storedMax_) - storedMin + 2), Rgba16{0, 0, 0, 0});
        parallelFor(threads, static_cast<int>(byStored.size()) - 1, 1024, [&](int s, int) {
            classifyValue(grid.mapping.apply(double(storedMin + s)), 0.0, 0.0, byStored[std::size_t(s) + 1]);
        });
    });
    // Compact encodings hold stored values, not colours: a brick's encoding changes only where a voxel's visibility
    // does, which the stored values' table tells exactly (per value: was it transparent, is it now).
    const bool compact = allowCompact && byStoredValue && byStored.size() <= 65536;
    const bool compactComparable = compact && compact_ && !firstTime && byStored_.size() == byStored.size();
    std::vector<int> visibilityChangedBefore;  // [s]: stored values below storedMin + s whose visibility changed
    if (compactComparable) {
        visibilityChangedBefore.assign(byStored.size(), 0);
        for (std::size_t s = 1; s < byStored.size(); ++s)
            visibilityChangedBefore[s] =
                visibilityChangedBefore[s - 1] + ((byStored[s][3] != 0) != (byStored_[s][3] != 0) ? 1 : 0);
    }
    const ValueMapping mapping = volume.valueMapping();
    auto visibilityChanged = [&](int b) {  // whether some stored value in brick b's range changed visibility
        const int last = static_cast<int>(byStored.size()) - 2;
        int lo = 0, hi = last;
        const double a = (brickMin_[b] - mapping.intercept) / mapping.slope;
        const double c = (brickMax_[b] - mapping.intercept) / mapping.slope;
        if (std::isfinite(a) && std::isfinite(c)) {  // integers mapped and back: off by far less than 0.5
            lo = std::clamp(static_cast<int>(std::lround(std::min(a, c))) - storedMin, 0, last);
            hi = std::clamp(static_cast<int>(std::lround(std::max(a, c))) - storedMin, 0, last);
        }
        return visibilityChangedBefore[std::size_t(hi) + 1] != visibilityChangedBefore[std::size_t(lo)];
    };

    // Decide per brick, serially (slot allocation), then classify the bricks that need it in parallel.
    const int bricks = brickDims_.x * brickDims_.y * brickDims_.z;
    stats.bricks = bricks;
    const double step = table.valueStep();
    const std::uint64_t next = revision_ + 1;  // the revision this classification will have
    std::vector<int> todo;
    std::vector<char> fresh(bricks, 0);  // the brick's slot is new: its normals are all unset
    for (int b = 0; b < bricks; ++b) {
        const int i0 = std::clamp(static_cast<int>(std::floor((brickMin_[b] - table.valueMin) / step)), 0, n - 1);
        const int i1 = std::clamp(static_cast<int>(std::ceil((brickMax_[b] - table.valueMin) / step)), 0, n - 1);
        if (!(rangeMax.max(i0, i1) > transparentAlpha)) {
            if (slot_[b] >= 0) brickRevision_[b] = next;
            slot_[b] = -1;
            ++stats.transparentBricks;
            continue;
        }
        const bool unchanged = slot_[b] >= 0 && (compactComparable ? !visibilityChanged(b)
                                                                   : changedBefore[i1 + 1] == changedBefore[i0]);
        if (unchanged) {
            ++stats.keptBricks;
            continue;
        }
        if (slotOf_[b] < 0) {
            slotOf_[b] = slots_++;
            fresh[b] = 1;
        }
        slot_[b] = slotOf_[b];
        brickRevision_[b] = next;
        todo.push_back(b);
    }
    stats.reclassifiedBricks = static_cast<int>(todo.size());
    normals_.reserve(slots_);
    byStoredValue_ = byStoredValue;
    compact_ = compact;
    byStored_ = std::move(byStored);
    if (byStoredValue_) colours_.clear();
    else colours_.reserve(slots_);

    visitVoxelGrid(volume, [&](const auto& grid) {
        parallelFor(threads, static_cast<int>(todo.size()), 4, [&](int t, int) {
            const int b = todo[t];
            const glm::ivec3 bc(b % brickDims_.x, (b / brickDims_.x) % brickDims_.y, b / (brickDims_.x * brickDims_.y));
            const glm::ivec3 lo = bc * kBrick, hi = glm::min(lo + kBrick, dims_);
            std::uint16_t* normals = normals_.brick(slot_[b]);
            if (fresh[b]) std::fill(normals, normals + kBrickVoxels, kNormalUnset);
            Rgba16* colours = byStoredValue_ ? nullptr : colours_.brick(slot_[b]);
            int visible = 0;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    const std::size_t row = volume.index(0, j, k);
                    const int local = ((k - lo.z) * kBrick + (j - lo.y)) * kBrick - lo.x;
                    for (int i = lo.x; i < hi.x; ++i) {
                        const Rgba16* c;
                        if (byStoredValue_) {
                            c = &byStored_[std::size_t(int(grid.data[row + i]) - storedMin + 1)];
                        } else {
                            const double value = grid.mapping.apply(static_cast<double>(grid.data[row + i]));
                            classifyValue(value, gradientTable ? gradientMagnitude_[row + i] : 0.0,
                                          emphasis ? secondDerivative_[row + i] : 0.0, colours[local + i]);
                            c = &colours[local + i];
                        }
                        if ((*c)[3] == 0) continue;
                        ++visible;
                        if (normals[local + i] == kNormalUnset)
                            normals[local + i] = normalAt(grid, i, j, k, minGradient_);
                    }
                }
            visible_[b] = static_cast<std::uint16_t>(visible);
        });
    });

    std::uint64_t count = 0;
    for (int b = 0; b < bricks; ++b)
        if (slot_[b] >= 0) count += visible_[b];
    nonTransparent_ = count;
    table_ = table;
    greyColours_ = table.greyColours();
    transparentAlpha_ = transparentAlpha;
    revision_ = next;
    stats.classifyMs = millisecondsSince(start);
    return stats;
}

std::optional<ClassifiedVoxel> ClassifiedVolume::voxel(const glm::ivec3& v) const {
    const int b = brickIndex(v);
    if (brickTransparent(b)) return std::nullopt;
    const glm::ivec3 l = v % kBrick;
    const int local = (l.z * kBrick + l.y) * kBrick + l.x;
    const Rgba16 c =
        byStoredValue_
            ? byStored_[std::size_t(visitVoxelGrid(*volume_, [&](const auto& g) { return g.stored(v.x, v.y, v.z); }) -
                                    storedMin_ + 1)]
            : colours_.brick(slot_[b])[local];
    if (c[3] == 0) return std::nullopt;
    return ClassifiedVoxel{{c[0], c[1], c[2], c[3]}, normals_.brick(slot_[b])[local]};
}

// --- RleVolume ---------------------------------------------------------------------------------------------------

namespace {

// Writes one scanline's runs, and its voxels with the zero voxels that fill its short gaps (RleVolume::build), into
// `voxels`, which has room for `room` of them; with voxels null, or once they would not fit, it only counts them.
template <class Voxel>
struct RunWriter {
    std::vector<std::uint32_t>& runs;
    Voxel* voxels;
    std::size_t room;
    std::uint32_t maxFilledGap;
    std::size_t first = runs.size();  // the scanline's first run
    std::size_t written = 0;          // voxels
    bool inNonTransparent = false;
    std::uint32_t length = 0;

    void transparent(std::uint32_t count) {
        if (inNonTransparent) {
            runs.push_back(length);
            length = 0;
            inNonTransparent = false;
        }
        length += count;
    }
    void nonTransparent(const Voxel& v) {
        nonTransparentRun(1, [&](std::uint32_t) { return v; });
    }
    // n non-transparent voxels, voxelAt(0) .. voxelAt(n - 1): what n calls of nonTransparent write, with the run's
    // bookkeeping and the room test once.
    template <class F>
    void nonTransparentRun(std::uint32_t n, F&& voxelAt) {
        if (!inNonTransparent) {
            // A gap after a non-transparent run (runs holds the leading transparent run and that one) continues it
            if (length <= maxFilledGap && runs.size() >= first + 2) {
                if (voxels && written + length > room) voxels = nullptr;
                if (voxels) std::fill_n(voxels + written, length, zeroVoxel());
                written += length;
                length += runs.back();
                runs.pop_back();
            } else {
                runs.push_back(length);
                length = 0;
            }
            inNonTransparent = true;
        }
        if (voxels && written + n > room) voxels = nullptr;
        if (voxels)
            for (std::uint32_t m = 0; m < n; ++m) voxels[written + m] = voxelAt(m);
        written += n;
        length += n;
    }
    void finish() { runs.push_back(length); }
    // Opacity and colour 0 (a compact voxel's colour 0 is ClassifiedVolume::compactColours' zero entry).
    static Voxel zeroVoxel() {
        if constexpr (std::is_same_v<Voxel, CompactVoxel>) return CompactVoxel{0, NormalTable::kZeroNormal};
        else return ClassifiedVoxel{{0, 0, 0, 0}, NormalTable::kZeroNormal};
    }
};

// The extent of a slice's non-transparent voxels (RleSlice::occupied*), from its scanline table. A scanline's runs add
// up to the padded width, so its voxels lie between the end of its first (transparent) run and the start of its last
// run when that one is transparent (an odd count).
void findExtents(RleSlice& s, int paddedWidth) {
    s.occupiedBegin = s.occupiedEnd = 0;
    s.occupiedIBegin = INT_MAX;
    s.occupiedIEnd = INT_MIN;
    for (int pj = 0; pj < int(s.scanlines.size()); ++pj) {
        const RleScanline& line = s.scanlines[pj];
        if (line.runCount < 2) continue;
        if (s.occupiedBegin == s.occupiedEnd) s.occupiedBegin = pj;
        s.occupiedEnd = pj + 1;
        const int last = line.runCount % 2 == 1 ? int(line.runs[line.runCount - 1]) : 0;
        s.occupiedIBegin = std::min(s.occupiedIBegin, int(line.runs[0]));
        s.occupiedIEnd = std::max(s.occupiedIEnd, paddedWidth - last);
    }
    if (s.occupiedBegin == s.occupiedEnd) s.occupiedIBegin = s.occupiedIEnd = 0;
}

// An encoded slice's scanline table, into its own runs and voxels.
void pointScanlines(RleSlice& s, bool compact) {
    const int lines = int(s.runStart.size()) - 1;
    s.scanlines.resize(std::max(0, lines));
    const unsigned char* voxels = compact ? reinterpret_cast<const unsigned char*>(s.compactVoxels.data())
                                          : reinterpret_cast<const unsigned char*>(s.voxels.data());
    const std::size_t voxelBytes = compact ? sizeof(CompactVoxel) : sizeof(ClassifiedVoxel);
    for (int pj = 0; pj < lines; ++pj) {
        RleScanline& line = s.scanlines[pj];
        line.runs = s.runs.data() + s.runStart[pj];
        line.runCount = s.runStart[pj + 1] - s.runStart[pj];
        line.voxels = voxels ? voxels + s.voxelStart[pj] * voxelBytes : nullptr;
    }
}

std::atomic<std::uint64_t> nextGeneration{1};

}  // namespace

VoxelStorageArena::VoxelStorageArena(std::size_t bytes) {
    if (bytes == 0) return;
    constexpr std::size_t kHugePage = std::size_t(2) << 20;
    // Room to start at a huge page's boundary, where the kernel can back it with huge pages.
    bytes_ = bytes + kHugePage;
    mapping_ = mmap(nullptr, bytes_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (mapping_ == MAP_FAILED) {
        mapping_ = nullptr;
        throw std::bad_alloc();
    }
    const std::uintptr_t start = (reinterpret_cast<std::uintptr_t>(mapping_) + kHugePage - 1) & ~(kHugePage - 1);
    madvise(reinterpret_cast<void*>(start), bytes_ - (start - reinterpret_cast<std::uintptr_t>(mapping_)),
            MADV_HUGEPAGE);  // a hint: without it (or without THP) the pages are ordinary ones
    data_ = reinterpret_cast<unsigned char*>(start);
}

VoxelStorageArena::~VoxelStorageArena() {
    if (mapping_) munmap(mapping_, bytes_);
}

// Encodes the slices of the layers of bricks marked in layerChanged, in voxels of type Voxel.
template <class Voxel>
void RleVolume::encode(const ClassifiedVolume& classified, const std::vector<char>& layerChanged, int threads) {
    const glm::ivec3 full = classified.dims();
    const glm::ivec3 axes = axes_;
    const int ni = dims_.x, nj = dims_.y, nk = dims_.z;
    constexpr int kB = ClassifiedVolume::kBrick;
    constexpr bool kCompact = std::is_same_v<Voxel, CompactVoxel>;
    const int maxFilledGap = maxFilledGap_;
    // A voxel's neighbour along i inside a brick (x fastest, then y, then z), and in the volume.
    const int strideI = axes.x == 0 ? 1 : axes.x == 1 ? kB : kB * kB;
    std::vector<char> encoded(nk, 0);
    for (int k = 0; k < nk; ++k) encoded[k] = layerChanged[k / kB];
    const Volume& volume = *classified.volume_;

    visitVoxelGrid(volume, [&](const auto& grid) {
        using T = std::remove_const_t<std::remove_pointer_t<decltype(grid.data)>>;
        const int storedMin = static_cast<int>(classified.storedMin_);
        const bool byStoredValue = classified.byStoredValue_;
        if constexpr (kCompact) VS_CHECK(byStoredValue);
        // Classified by stored value: each worker first copies the stored values of a layer of kB slices (a layer of
        // bricks) into `values`, i fastest, reading the volume along its smallest stride: scanlines along y or z, or
        // slices across x, would otherwise read a cache line (or a page) per voxel.
        std::vector<std::vector<T>> values(std::max(1, threads));
        const std::ptrdiff_t volumeStride[3] = {1, std::ptrdiff_t(full.x), std::ptrdiff_t(full.x) * full.y};
        auto gather = [&](int layer, std::vector<T>& v) {
            const int k0 = layer * kB, layerSlices = std::min(kB, nk - k0);
            v.resize(std::size_t(kB) * ni * nj);
            const std::ptrdiff_t si = volumeStride[axes.x], sj = volumeStride[axes.y], sk = volumeStride[axes.z];
            const T* base = grid.data + std::ptrdiff_t(k0) * sk;
            auto at = [&](int kk, int j, int i) -> T& { return v[(std::size_t(kk) * nj + j) * ni + i]; };
            if (sk < si && sk < sj) {
                for (int j = 0; j < nj; ++j)
                    for (int i = 0; i < ni; ++i)
                        for (int kk = 0; kk < layerSlices; ++kk) at(kk, j, i) = base[kk * sk + i * si + j * sj];
            } else if (si <= sj) {
                for (int kk = 0; kk < layerSlices; ++kk)
                    for (int j = 0; j < nj; ++j)
                        for (int i = 0; i < ni; ++i) at(kk, j, i) = base[kk * sk + i * si + j * sj];
            } else {
                for (int kk = 0; kk < layerSlices; ++kk)
                    for (int i = 0; i < ni; ++i)
                        for (int j = 0; j < nj; ++j) at(kk, j, i) = base[kk * sk + i * si + j * sj];
            }
        };
        // One padded scanline pj of slice k: its runs, and its voxels into `out` while they fit in `room` (out null:
        // only counted, so that the storage is allocated at its exact size once); `written` counts them, all written
        // while it is at most `room`.
        auto encodeScanline = [&](int k, int pj, Voxel* out, std::size_t room, std::size_t& written, int worker) {
            RleSlice& s = slices_[k];
            const T* sliceValues =  // gathered by layer
                byStoredValue ? values[worker].data() + std::size_t(k % kB) * ni * nj : nullptr;
            glm::ivec3 p(0);
            p[axes.z] = k;
            s.runStart[pj] = static_cast<std::uint32_t>(s.runs.size());
            s.voxelStart[pj] = static_cast<std::uint32_t>(written);
            const int j = std::clamp(pj - 1, 0, nj - 1);
            p[axes.y] = j;
            const bool writing = out && written <= room;
            RunWriter<Voxel> writer{s.runs, writing ? out + written : nullptr, writing ? room - written : 0,
                                    static_cast<std::uint32_t>(maxFilledGap)};
            // Voxels i0 .. i1 - 1 of this scanline, inside one brick.
            auto inBrick = [&](int i0, int i1) {
                p[axes.x] = i0;
                const int brick = classified.brickIndex(p);
                const int slot = classified.slot_[brick];
                if (slot < 0) {
                    writer.transparent(static_cast<std::uint32_t>(i1 - i0));
                    return;
                }
                const glm::ivec3 l = p % kB;
                int local = (l.z * kB + l.y) * kB + l.x;
                const std::uint16_t* normals = classified.normals_.brick(slot);
                const ClassifiedVolume::Rgba16* colours = byStoredValue ? nullptr : classified.colours_.brick(slot);
                const T* values = byStoredValue ? sliceValues + std::size_t(j) * ni : nullptr;  // at i
                // Voxel i's colour (stored-value index, else 0), and the voxel it is encoded as.
                auto indexAt = [&](int i) {
                    return byStoredValue ? std::size_t(int(values[i]) - storedMin + 1) : std::size_t(0);
                };
                auto colourAt = [&](int i) -> const ClassifiedVolume::Rgba16& {
                    return byStoredValue ? classified.byStored_[indexAt(i)] : colours[local + (i - i0) * strideI];
                };
                auto voxelAt = [&](int i) {
                    const std::uint16_t normal = normals[local + (i - i0) * strideI];
                    if constexpr (kCompact) {
                        return CompactVoxel{static_cast<std::uint16_t>(indexAt(i)), normal};
                    } else {
                        const ClassifiedVolume::Rgba16& c = colourAt(i);
                        return ClassifiedVoxel{{c[0], c[1], c[2], c[3]}, normal};
                    }
                };
                // Alternating spans of transparent and non-transparent voxels, each handed to the writer at once.
                for (int i = i0; i < i1;) {
                    int e = i;
                    while (e < i1 && colourAt(e)[3] == 0) ++e;
                    if (e > i) writer.transparent(static_cast<std::uint32_t>(e - i));
                    i = e;
                    while (e < i1 && colourAt(e)[3] != 0) ++e;
                    if (e > i)
                        writer.nonTransparentRun(static_cast<std::uint32_t>(e - i),
                                                 [&, i](std::uint32_t m) { return voxelAt(i + int(m)); });
                    i = e;
                }
            };
            inBrick(0, 1);  // the pad before voxel 0 repeats it
            for (int i0 = 0; i0 < ni; i0 += kB) inBrick(i0, std::min(ni, i0 + kB));
            inBrick(ni - 1, ni);  // the pad after the last voxel
            writer.finish();
            written += writer.written;
        };
        // The slices of one layer of bricks that `which` marks (which[k - k0], k0 its first slice), each into out[k -
        // k0] with room for room[k - k0] voxels (encodeScanline); returns their voxel counts in written[k - k0]. The
        // scanlines are taken a row of bricks at a time across the layer's slices, so that the normals of the bricks a
        // row crosses (kB^3 each) stay in cache for all its slices: slice by slice, the layer's bricks are read again
        // from memory for each slice.
        auto encodeLayer = [&](int layer, const std::array<Voxel*, kB>& out, const std::array<std::size_t, kB>& room,
                               const std::array<char, kB>& which, std::array<std::size_t, kB>& written, int worker) {
            const int k0 = layer * kB, k1 = std::min(nk, k0 + kB);
            for (int k = k0; k < k1; ++k) {
                if (!which[k - k0]) continue;
                RleSlice& s = slices_[k];
                s.runs.clear();
                s.runStart.assign(nj + 3, 0);
                s.voxelStart.assign(nj + 3, 0);
                written[k - k0] = 0;
            }
            // Padded scanline pj holds voxel row pj - 1: blocks of kB from 1 follow the bricks' rows.
            for (int pj0 = 0; pj0 < nj + 2; pj0 = pj0 == 0 ? 1 : pj0 + kB)
                for (int k = k0; k < k1; ++k) {
                    if (!which[k - k0]) continue;
                    const int pj1 = pj0 == 0 ? 1 : std::min(nj + 2, pj0 + kB);
                    for (int pj = pj0; pj < pj1; ++pj)
                        encodeScanline(k, pj, out[k - k0], room[k - k0], written[k - k0], worker);
                }
            for (int k = k0; k < k1; ++k) {
                if (!which[k - k0]) continue;
                RleSlice& s = slices_[k];
                s.runStart[nj + 2] = static_cast<std::uint32_t>(s.runs.size());
                s.voxelStart[nj + 2] = static_cast<std::uint32_t>(written[k - k0]);
            }
        };

        // First pass: a slice to encode is written in its place in the storage where it still fits (a TF edit of an
        // existing copy), and otherwise counted. Then, if some did not fit (always, for a new copy), the storage is
        // mapped again at the exact total, the slices that are complete are copied there, and the rest are written.
        std::vector<std::size_t> count(nk);
        std::vector<char> pending(nk, 0);  // to be written in the second pass
        const int layers = int(layerChanged.size());
        parallelFor(threads, layers, 1, [&](int layer, int worker) {
            if (!layerChanged[layer]) return;
            if (byStoredValue) gather(layer, values[worker]);
            const int k0 = layer * kB, k1 = std::min(nk, k0 + kB);
            std::array<Voxel*, kB> place{};  // each slice's place in this copy's own storage
            std::array<std::size_t, kB> room{}, written{};
            std::array<char, kB> all{};
            for (int k = k0; k < k1; ++k) {
                place[k - k0] = const_cast<Voxel*>(slices_[k].template voxelsOf<Voxel>().data());
                room[k - k0] = room_[k];
                all[k - k0] = 1;
            }
            encodeLayer(layer, place, room, all, written, worker);
            for (int k = k0; k < k1; ++k) {
                RleSlice& s = slices_[k];
                count[k] = written[k - k0];
                pending[k] = count[k] > room_[k];  // room_ is 0 where there is no place yet
                if (pending[k]) continue;
                s.setVoxels(std::span<const Voxel>(place[k - k0], count[k]));
            }
        });
        for (int k = 0; k < nk; ++k)
            if (!encoded[k]) count[k] = slices_[k].template voxelsOf<Voxel>().size();
        if (std::find(pending.begin(), pending.end(), 1) != pending.end()) {
            std::size_t total = 0;
            for (int k = 0; k < nk; ++k) total += count[k];
            VoxelStorageArena storage(total * sizeof(Voxel));
            Voxel* const data = storage.data<Voxel>();
            std::vector<std::size_t> offset(nk, 0);
            for (int k = 1; k < nk; ++k) offset[k] = offset[k - 1] + count[k - 1];
            parallelFor(threads, nk, 4, [&](int k, int) {
                RleSlice& s = slices_[k];
                const std::span<const Voxel> old = s.template voxelsOf<Voxel>();
                if (!pending[k] && !old.empty()) std::copy(old.begin(), old.end(), data + offset[k]);
                s.setVoxels(std::span<const Voxel>(data + offset[k], count[k]));
                room_[k] = count[k];
            });
            storage_ = std::move(storage);
            parallelFor(threads, layers, 1, [&](int layer, int worker) {
                const int k0 = layer * kB, k1 = std::min(nk, (layer + 1) * kB);
                if (std::find(pending.begin() + k0, pending.begin() + k1, 1) == pending.begin() + k1) return;
                if (byStoredValue) gather(layer, values[worker]);
                std::array<Voxel*, kB> place{};
                std::array<std::size_t, kB> room{}, written{};
                std::array<char, kB> which{};
                for (int k = k0; k < k1; ++k) {
                    place[k - k0] = const_cast<Voxel*>(slices_[k].template voxelsOf<Voxel>().data());
                    room[k - k0] = count[k];
                    which[k - k0] = pending[k];
                }
                encodeLayer(layer, place, room, which, written, worker);
            });
        }
    });
}

void RleVolume::build(const ClassifiedVolume& classified, const glm::ivec3& axes, int maxFilledGap, int threads) {
    const auto start = std::chrono::steady_clock::now();
    const glm::ivec3 full = classified.dims();
    const glm::ivec3 dims(full[axes.x], full[axes.y], full[axes.z]);
    const int nk = dims.z;
    constexpr int kB = ClassifiedVolume::kBrick;
    // Only the slices through a brick that changed since this copy was encoded (for the same volume and axis).
    const bool incremental = built_ && !owner_ && axes_ == axes && dims_ == dims && maxFilledGap_ == maxFilledGap &&
                             compact_ == classified.compactEncoding() && revision_ >= classified.layoutRevision() &&
                             int(slices_.size()) == nk;
    std::vector<char> layerChanged((nk + kB - 1) / kB, incremental ? 0 : 1);
    if (incremental) {
        const glm::ivec3 bd = classified.brickDims();
        for (int b = 0; b < bd.x * bd.y * bd.z; ++b)
            if (classified.brickRevision(b) > revision_) {
                const glm::ivec3 bc(b % bd.x, (b / bd.x) % bd.y, b / (bd.x * bd.y));
                layerChanged[bc[axes.z]] = 1;
            }
    } else {
        slices_.assign(nk, RleSlice{});
        room_.assign(nk, 0);
    }
    axes_ = axes;
    dims_ = dims;
    maxFilledGap_ = maxFilledGap;
    owner_ = nullptr;
    compact_ = classified.compactEncoding();
    if (compact_) encode<CompactVoxel>(classified, layerChanged, threads);
    else encode<ClassifiedVoxel>(classified, layerChanged, threads);
    // The voxels may have moved (a copy that outgrew its storage): every slice's table is pointed again, and the
    // extents found where the slice was encoded.
    const int paddedWidth = dims.x + 2;
    parallelFor(threads, nk, 8, [&](int k, int) {
        pointScanlines(slices_[k], compact_);
        if (layerChanged[k / kB]) findExtents(slices_[k], paddedWidth);
    });
    stored_ = runs_ = 0;
    for (const RleSlice& s : slices_) {
        stored_ += s.voxels.size() + s.compactVoxels.size();
        runs_ += s.runs.size();
    }
    encodedSlices_ = 0;
    for (int k = 0; k < nk; ++k) encodedSlices_ += layerChanged[k / kB];
    built_ = true;
    generation_ = nextGeneration++;
    revision_ = classified.revision();
    buildMs_ = millisecondsSince(start);
}

void RleVolume::borrow(const RleVolume& owner, int threads) {
    VS_CHECK(owner.encoded() && &owner != this);
    const auto start = std::chrono::steady_clock::now();
    const glm::ivec3 od = owner.dims_;
    axes_ = sharingAxes(owner.axes_);
    dims_ = glm::ivec3(od.x, od.z, od.y);
    const int nk = dims_.z, lines = dims_.y + 2;
    slices_.assign(nk, RleSlice{});
    storage_ = VoxelStorageArena{};
    room_.clear();
    // Slice k is the owner's padded scanline k + 1 of each of its slices; padded scanline pj the owner's slice pj - 1,
    // the pads (pj = 0 and nj + 1) its edge slices again, as the owner's pads repeat its edge scanlines.
    const int paddedWidth = dims_.x + 2;
    parallelFor(threads, nk, 8, [&](int k, int) {
        RleSlice& s = slices_[k];
        s.scanlines.resize(lines);
        for (int pj = 0; pj < lines; ++pj)
            s.scanlines[pj] = owner.slices_[std::clamp(pj - 1, 0, od.z - 1)].scanlines[k + 1];
        findExtents(s, paddedWidth);
    });
    compact_ = owner.compact_;
    maxFilledGap_ = owner.maxFilledGap_;
    stored_ = owner.stored_;
    runs_ = owner.runs_;
    encodedSlices_ = 0;
    revision_ = owner.revision_;
    owner_ = &owner;
    ownerGeneration_ = owner.generation_;
    built_ = true;
    buildMs_ = millisecondsSince(start);
}

std::size_t RleVolume::bytes() const {
    std::size_t total = 0;
    for (const RleSlice& s : slices_)
        total += s.scanlines.capacity() * sizeof(RleScanline) +
                 (s.runs.capacity() + s.runStart.capacity() + s.voxelStart.capacity()) * sizeof(std::uint32_t) +
                 s.voxels.size_bytes() + s.compactVoxels.size_bytes();
    return total + slices_.capacity() * sizeof(RleSlice);
}

}  // namespace volscope
