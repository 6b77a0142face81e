#include "render/shearwarp/rle_volume.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <climits>
#include <cmath>
#include <limits>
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

int NormalTable::encode(const glm::dvec3& n0) {
    const glm::dvec3 n = n0.z < 0.0 ? -n0 : n0;  // two-sided: fold onto z >= 0
    const double l1 = std::abs(n.x) + std::abs(n.y) + std::abs(n.z);
    if (!(l1 > 0.0)) return kZeroNormal;
    const double px = n.x / l1, py = n.y / l1;  // the diamond |px| + |py| <= 1
    const double qx = px + py, qy = px - py;    // rotated onto the square [-1, 1]^2
    const int cx = std::clamp(static_cast<int>((qx + 1.0) * 0.5 * kResolution), 0, kResolution - 1);
    const int cy = std::clamp(static_cast<int>((qy + 1.0) * 0.5 * kResolution), 0, kResolution - 1);
    return cy * kResolution + cx;
}

glm::dvec3 NormalTable::decode(int index) {
    if (index == kZeroNormal) return glm::dvec3(0.0);
    const double qx = (index % kResolution + 0.5) / kResolution * 2.0 - 1.0;
    const double qy = (index / kResolution + 0.5) / kResolution * 2.0 - 1.0;
    const double px = 0.5 * (qx + qy), py = 0.5 * (qx - qy);
    return glm::normalize(glm::dvec3(px, py, 1.0 - std::abs(px) - std::abs(py)));
}

// --- ClassifiedVolume --------------------------------------------------------------------------------------------

void ClassifiedVolume::prepare(const Volume& volume, bool needGradientMagnitude, int threads) {
    const bool sameVolume = volume_ == &volume && dims_ == volume.dims();
    if (sameVolume && (!needGradientMagnitude || !gradientMagnitude_.empty())) return;
    const glm::ivec3 dims = volume.dims();
    if (!sameVolume) {
        volume_ = &volume;
        dims_ = dims;
        brickDims_ = (dims + (kBrick - 1)) / kBrick;
        const int bricks = brickDims_.x * brickDims_.y * brickDims_.z;
        brickMin_.assign(bricks, 0.0);
        brickMax_.assign(bricks, 0.0);
        slot_.assign(bricks, -1);
        slotOf_.assign(bricks, -1);
        brickRevision_.assign(bricks, 0);
        layoutRevision_ = revision_ + 1;  // encodings of an earlier volume are void as a whole
        pool_.clear();
        table_ = TfTable{};
        greyColours_ = false;
        transparentAlpha_ = -1.0;
        normals_.assign(std::size_t(volume.voxelCount()), std::uint16_t(NormalTable::kZeroNormal));
        gradientMagnitude_.clear();
        secondDerivative_.clear();
    }
    const double maxGradient = volume.stats().maxGradientMagnitude;
    const double minGradient = maxGradient > 0.0 ? kMinGradientFraction * maxGradient : 0.0;
    if (needGradientMagnitude) gradientMagnitude_.assign(std::size_t(volume.voxelCount()), 0.0f);
    visitVoxelGrid(volume, [&](const auto& grid) {
        // Normals and magnitudes by z-planes.
        parallelFor(threads, dims.z, 1, [&](int k, int) {
            for (int j = 0; j < dims.y; ++j)
                for (int i = 0; i < dims.x; ++i) {
                    const std::size_t n = volume.index(i, j, k);
                    const glm::dvec3 g = grid.gridGradient(i, j, k);
                    const double length = gradientMagnitude(g);
                    if (!sameVolume) normals_[n] = std::uint16_t(length > minGradient ? NormalTable::encode(g / length)
                                                                                      : NormalTable::kZeroNormal);
                    if (needGradientMagnitude) gradientMagnitude_[n] = static_cast<float>(length);
                }
        });
        if (sameVolume) return;
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (std::int64_t n = 0; n < volume.voxelCount(); ++n) {
            lo = std::min(lo, static_cast<double>(grid.data[n]));
            hi = std::max(hi, static_cast<double>(grid.data[n]));
        }
        storedMin_ = lo;
        storedMax_ = hi;
        const int bricks = brickDims_.x * brickDims_.y * brickDims_.z;
        parallelFor(threads, bricks, 16, [&](int b, int) {
            const glm::ivec3 bc(b % brickDims_.x, (b / brickDims_.x) % brickDims_.y, b / (brickDims_.x * brickDims_.y));
            const glm::ivec3 lo = bc * kBrick, hi = glm::min(lo + kBrick, dims);
            double mn = std::numeric_limits<double>::infinity(), mx = -mn;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    for (int i = lo.x; i < hi.x; ++i) {
                        const double v = grid.stored(i, j, k);
                        mn = std::min(mn, v);
                        mx = std::max(mx, v);
                    }
            // The mapping may have a negative slope: order after applying it.
            const double a = grid.mapping.apply(mn), c = grid.mapping.apply(mx);
            brickMin_[b] = std::min(a, c);
            brickMax_[b] = std::max(a, c);
        });
    });
}

ClassifiedVolume::Stats ClassifiedVolume::classify(const Volume& volume, const TfTable& table, double transparentAlpha,
                                                   int threads) {
    Stats stats;
    auto start = std::chrono::steady_clock::now();
    VS_CHECK_GT(table.valueCount, 1);
    const bool gradientTable = table.gradientCount > 1;
    const bool firstTime = volume_ != &volume || dims_ != volume.dims() || table_.rgba.empty();
    prepare(volume, gradientTable, threads);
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

    // Decide per brick, serially (slot allocation), then classify the bricks that need it in parallel.
    const int bricks = brickDims_.x * brickDims_.y * brickDims_.z;
    stats.bricks = bricks;
    const double step = table.valueStep();
    const std::uint64_t next = revision_ + 1;  // the revision this classification will have
    std::vector<int> todo;
    for (int b = 0; b < bricks; ++b) {
        const int i0 = std::clamp(static_cast<int>(std::floor((brickMin_[b] - table.valueMin) / step)), 0, n - 1);
        const int i1 = std::clamp(static_cast<int>(std::ceil((brickMax_[b] - table.valueMin) / step)), 0, n - 1);
        if (!(rangeMax.max(i0, i1) > transparentAlpha)) {
            if (slot_[b] >= 0) brickRevision_[b] = next;
            slot_[b] = -1;
            ++stats.transparentBricks;
            continue;
        }
        const bool unchanged = slot_[b] >= 0 && changedBefore[i1 + 1] == changedBefore[i0];
        if (unchanged) {
            ++stats.keptBricks;
            continue;
        }
        if (slotOf_[b] < 0) {
            slotOf_[b] = static_cast<int>(pool_.size() / (kBrick * kBrick * kBrick));
            pool_.resize(pool_.size() + kBrick * kBrick * kBrick);
        }
        slot_[b] = slotOf_[b];
        brickRevision_[b] = next;
        todo.push_back(b);
    }
    stats.reclassifiedBricks = static_cast<int>(todo.size());

    // The classified colour of one value: premultiplied and quantized, zero at or below the threshold.
    auto classifyValue = [&](double value, double gradientMagnitude, double secondDerivative, std::uint16_t (&out)[4]) {
        // TfTable::lookup classifies with f'' only when the table has the third axis (splatting calls it so too).
        const glm::dvec4 rgba = table.lookup(value, gradientMagnitude, secondDerivative);
        if (!(rgba.a > transparentAlpha)) {
            out[0] = out[1] = out[2] = out[3] = 0;
            return;
        }
        const glm::dvec4 p = premultiply(glm::dvec3(rgba), rgba.a);
        for (int ch = 0; ch < 4; ++ch) out[ch] = quantize(p[ch]);
    };
    visitVoxelGrid(volume, [&](const auto& grid) {
        using T = std::remove_const_t<std::remove_pointer_t<decltype(grid.data)>>;
        // Integer voxels of at most 16 bits with a 1D table: classify each stored value that occurs once, into a
        // table indexed by it, and copy per voxel (the same numbers as a lookup per voxel, without the doubles).
        std::vector<std::array<std::uint16_t, 4>> byStored;
        int storedMin = 0;
        if constexpr (std::is_integral_v<T> && sizeof(T) <= 2) {
            if (!gradientTable && !todo.empty()) {
                storedMin = static_cast<int>(storedMin_);
                byStored.resize(std::size_t(static_cast<int>(storedMax_) - storedMin + 1));
                parallelFor(threads, static_cast<int>(byStored.size()), 1024, [&](int s, int) {
                    std::uint16_t q[4];
                    classifyValue(grid.mapping.apply(double(storedMin + s)), 0.0, 0.0, q);
                    std::copy(q, q + 4, byStored[s].begin());
                });
            }
        }
        parallelFor(threads, static_cast<int>(todo.size()), 4, [&](int t, int) {
            const int b = todo[t];
            const glm::ivec3 bc(b % brickDims_.x, (b / brickDims_.x) % brickDims_.y, b / (brickDims_.x * brickDims_.y));
            const glm::ivec3 lo = bc * kBrick, hi = glm::min(lo + kBrick, dims_);
            ClassifiedVoxel* out = pool_.data() + std::size_t(slot_[b]) * kBrick * kBrick * kBrick;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    const std::size_t row = volume.index(0, j, k);
                    ClassifiedVoxel* c = out + ((k - lo.z) * kBrick + (j - lo.y)) * kBrick - lo.x;
                    if (!byStored.empty()) {
                        for (int i = lo.x; i < hi.x; ++i) {
                            const auto& q = byStored[std::size_t(int(grid.data[row + i]) - storedMin)];
                            std::copy(q.begin(), q.end(), c[i].premultiplied);
                            c[i].normal = normals_[row + i];
                        }
                        continue;
                    }
                    for (int i = lo.x; i < hi.x; ++i) {
                        const double value = grid.mapping.apply(static_cast<double>(grid.data[row + i]));
                        classifyValue(value, gradientTable ? gradientMagnitude_[row + i] : 0.0,
                                      emphasis ? secondDerivative_[row + i] : 0.0, c[i].premultiplied);
                        c[i].normal = normals_[row + i];
                    }
                }
        });
    });

    // Count what is visible (cheap next to the lookups).
    std::uint64_t count = 0;
    for (int b = 0; b < bricks; ++b) {
        if (slot_[b] < 0) continue;
        const ClassifiedVoxel* v = brickVoxels(b);
        for (int i = 0; i < kBrick * kBrick * kBrick; ++i) count += v[i].premultiplied[3] != 0;
    }
    nonTransparent_ = count;
    table_ = table;
    greyColours_ = table.greyColours();
    transparentAlpha_ = transparentAlpha;
    revision_ = next;
    stats.classifyMs = millisecondsSince(start);
    return stats;
}

// --- RleVolume ---------------------------------------------------------------------------------------------------

namespace {

// Writes one scanline's runs, and the zero voxels that fill its short gaps (RleVolume::build).
struct RunWriter {
    std::vector<std::uint32_t>& runs;
    std::vector<ClassifiedVoxel>& voxels;
    std::uint32_t maxFilledGap;
    std::size_t first = runs.size();  // the scanline's first run
    bool inNonTransparent = false;
    std::uint32_t length = 0;

    void add(bool nonTransparent, std::uint32_t count) {
        if (count == 0) return;
        if (nonTransparent != inNonTransparent) {
            // A gap after a non-transparent run (runs holds the leading transparent run and that one) continues it
            if (nonTransparent && length <= maxFilledGap && runs.size() >= first + 2) {
                voxels.insert(voxels.end(), length, ClassifiedVoxel{{0, 0, 0, 0}, NormalTable::kZeroNormal});
                length += runs.back();
                runs.pop_back();
            } else {
                runs.push_back(length);
                length = 0;
            }
            inNonTransparent = nonTransparent;
        }
        length += count;
    }
    void finish() {
        runs.push_back(length);
        inNonTransparent = false;
        length = 0;
    }
};

}  // namespace

void RleVolume::build(const ClassifiedVolume& classified, const glm::ivec3& axes, int maxFilledGap, int threads) {
    const auto start = std::chrono::steady_clock::now();
    const glm::ivec3 full = classified.dims();
    const glm::ivec3 dims(full[axes.x], full[axes.y], full[axes.z]);
    const int ni = dims.x, nj = dims.y, nk = dims.z;
    constexpr int kB = ClassifiedVolume::kBrick;
    // Only the slices through a brick that changed since this copy was encoded (for the same volume and axis).
    const bool incremental = built_ && axes_ == axes && dims_ == dims && maxFilledGap_ == maxFilledGap &&
                             revision_ >= classified.layoutRevision() && int(slices_.size()) == nk;
    std::vector<char> layerChanged((nk + kB - 1) / kB, incremental ? 0 : 1);
    if (incremental) {
        const glm::ivec3 bd = classified.brickDims();
        for (int b = 0; b < bd.x * bd.y * bd.z; ++b)
            if (classified.brickRevision(b) > revision_) {
                const glm::ivec3 bc(b % bd.x, (b / bd.x) % bd.y, b / (bd.x * bd.y));
                layerChanged[bc[axes.z]] = 1;
            }
    } else {
        slices_.resize(nk);  // every slice is cleared below; their storage is kept (no reallocation while growing)
    }
    axes_ = axes;
    dims_ = dims;
    maxFilledGap_ = maxFilledGap;
    // A voxel's neighbour along i inside a brick (x fastest, then y, then z).
    const int strideI = axes.x == 0 ? 1 : axes.x == 1 ? kB : kB * kB;
    std::vector<char> encoded(nk, 0);

    parallelFor(threads, nk, 1, [&](int k, int) {
        if (!layerChanged[k / kB]) return;
        encoded[k] = 1;
        RleSlice& s = slices_[k];
        s.runs.clear();
        s.voxels.clear();
        s.runStart.assign(nj + 3, 0);
        s.voxelStart.assign(nj + 3, 0);
        glm::ivec3 p(0);
        p[axes.z] = k;
        for (int pj = 0; pj < nj + 2; ++pj) {
            s.runStart[pj] = static_cast<std::uint32_t>(s.runs.size());
            s.voxelStart[pj] = static_cast<std::uint32_t>(s.voxels.size());
            p[axes.y] = std::clamp(pj - 1, 0, nj - 1);
            RunWriter writer{s.runs, s.voxels, static_cast<std::uint32_t>(maxFilledGap)};
            auto single = [&](int i) {
                p[axes.x] = i;
                const ClassifiedVoxel* v = classified.voxel(p);
                writer.add(v != nullptr, 1);
                if (v) s.voxels.push_back(*v);
            };
            single(0);  // the pad before voxel 0 repeats it
            for (int i0 = 0; i0 < ni; i0 += kB) {
                const int i1 = std::min(ni, i0 + kB);
                p[axes.x] = i0;
                const int brick = classified.brickIndex(p);
                if (classified.brickTransparent(brick)) {
                    writer.add(false, static_cast<std::uint32_t>(i1 - i0));
                    continue;
                }
                const glm::ivec3 local = p % kB;  // local[axes.x] = 0
                const ClassifiedVoxel* v = classified.brickVoxels(brick) + (local.z * kB + local.y) * kB + local.x;
                for (int i = i0; i < i1; ++i, v += strideI) {
                    const bool visible = v->premultiplied[3] != 0;
                    writer.add(visible, 1);
                    if (visible) s.voxels.push_back(*v);
                }
            }
            single(ni - 1);  // the pad after the last voxel
            writer.finish();
        }
        s.runStart[nj + 2] = static_cast<std::uint32_t>(s.runs.size());
        s.voxelStart[nj + 2] = static_cast<std::uint32_t>(s.voxels.size());
        s.occupiedBegin = s.occupiedEnd = 0;
        s.occupiedIBegin = INT_MAX;
        s.occupiedIEnd = INT_MIN;
        for (int pj = 0; pj < nj + 2; ++pj) {
            if (s.voxelStart[pj + 1] == s.voxelStart[pj]) continue;
            if (s.occupiedBegin == s.occupiedEnd) s.occupiedBegin = pj;
            s.occupiedEnd = pj + 1;
            std::uint32_t position = 0;  // runs alternate transparent, non-transparent, from a transparent one
            for (std::uint32_t r = s.runStart[pj]; r < s.runStart[pj + 1]; position += s.runs[r++])
                if ((r - s.runStart[pj]) % 2 == 1) {
                    s.occupiedIBegin = std::min(s.occupiedIBegin, int(position));
                    s.occupiedIEnd = std::max(s.occupiedIEnd, int(position + s.runs[r]));
                }
        }
        if (s.occupiedBegin == s.occupiedEnd) s.occupiedIBegin = s.occupiedIEnd = 0;
    });
    stored_ = runs_ = 0;
    for (const RleSlice& s : slices_) {
        stored_ += s.voxels.size();
        runs_ += s.runs.size();
    }
    encodedSlices_ = static_cast<int>(std::count(encoded.begin(), encoded.end(), 1));
    built_ = true;
    revision_ = classified.revision();
    buildMs_ = millisecondsSince(start);
}

}  // namespace volscope
