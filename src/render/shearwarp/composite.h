// What the shear-warp composite works on (Lacroute & Levoy 1994, section 4), shared by the readable per-sample path
// (composite_per_sample.inl) and the fast kernels (kernels/): the pixel types, the compositing rule, the intermediate
// image and the frame's fixed inputs. Internal to the renderer; not part of its public API.
#pragma once

#include <algorithm>
#include <climits>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <vector>

#include <glm/glm.hpp>

#include "render/shearwarp/rle_volume.h"
#include "render/shearwarp/shear_warp_factorization.h"

namespace volscope::shearwarp {

// Four floats in one SIMD register (GCC/Clang vector extensions: SSE on x86-64, NEON on ARM).
typedef float V4 __attribute__((vector_size(16)));
typedef std::uint16_t V4u16 __attribute__((vector_size(8)));
// Two floats: a grey pixel, (L, alpha).
typedef float V2 __attribute__((vector_size(8)));

inline V4 splat(float x) { return V4{x, x, x, x}; }

// The intermediate image's pixels, and the shaded scanlines': premultiplied colour and opacity, V4 (r, g, b, alpha);
// or, for a grey scene (grey classification, grey lights or none, grey background: Tuning::greyIntermediate),
// luminance and opacity, V2 (L, alpha). Each channel of a grey pixel goes through the same float operations as a
// colour channel, so the grey path's image is the colour path's, bit for bit, in half the bytes and arithmetic.
template <class P>
inline P splatTo(float x) {
    if constexpr (std::is_same_v<P, V4>) return V4{x, x, x, x};
    else return V2{x, x};
}
template <class P>
inline float alphaOf(const P& p) {
    return p[sizeof(P) / sizeof(float) - 1];
}
inline V4 asColour(const V4& p) { return p; }
inline V4 asColour(const V2& p) { return V4{p[0], p[0], p[0], p[1]}; }
// Two grey pixels, p[0] and p[1], in one register (L0, alpha0, L1, alpha1), and back.
inline V4 loadGreyPair(const V2* p) {
    V4 r;
    std::memcpy(&r, p, sizeof r);
    return r;
}
inline void storeGreyPair(V2* p, const V4& r) { std::memcpy(p, &r, sizeof r); }

// The compositing rule, front to back "under" of premultiplied samples (Porter & Duff 1984; core/optics.h's
// FrontToBack): pixel += (1 - pixel.alpha) sample', where sample' is the sample premultiplied by its opacity
// corrected for the distance the ray travels per slice (core/optics.h's opacityCorrection): sample times
// `correctionRatio` = corrected / uncorrected opacity. Written once; the kernels' four-wide forms
// (kernels/composite_kernels.inl, RowCompositor) do these float operations lane by lane, and the tests hold them to it.
template <class P>
inline void compositeSample(P& pixel, const P& sample, float correctionRatio) {
    pixel += splatTo<P>((1.0f - alphaOf(pixel)) * correctionRatio) * sample;
}

// Entries of the opacity-correction table over alpha in [0, 1], interpolated linearly. Let d be the sample spacing
// over the unit distance. With d >= 1 (parallel views of a volume whose smallest spacing is at least the unit
// distance, 1 mm unless the TF says otherwise), the table is within 2e-8 of the exact ratio (relative) below alpha = 0.9, and within 4e-6 above it
// (d in (1, 1.5]; less beyond). Below d = 1 the ratio has a cusp at alpha = 1 that no table follows: off by 3.6e-2 at
// d = 0.3 and by 4.6e-1 at d = 0.1. So there, samples from kExactCorrectionFrom up are corrected exactly, and the
// table is within 3e-7 below it.
constexpr int kAlphaEntries = 4096;
constexpr float kExactCorrectionFrom = 0.9f;

// The table tableCorrectionRatio reads for sample spacing over unit distance `spacingRatio`: kAlphaEntries (value,
// slope) pairs of corrected / uncorrected opacity (core/optics.h's opacityCorrection) over alpha in [0, 1]. Where the
// corrected opacity saturates (alpha d >> 1, as at d >= 100) the ratio is near 1 / alpha, and its chord lies above it:
// an interval whose interpolated corrected opacity would pass 1 is scaled to reach 1 at most.
std::vector<float> opacityCorrectionTable(double spacingRatio);
// How far above 1 an interval's interpolated corrected opacity may reach before it is scaled: a few float roundings
// (2^-22), which the table's ends have anyway at every spacing (scaling those would change every frame's image).
constexpr double kCorrectionRounding = 0x1p-22;

// Corrected / uncorrected opacity for a sample of opacity alpha > 0 (parallel projections: one spacing a frame),
// interpolated in the frame's table of (value, slope) pairs (kAlphaEntries of them).
inline float tableCorrectionRatio(const float* table, float alpha) {
    const float x = alpha * kAlphaEntries;
    const int e = std::min(static_cast<int>(x), kAlphaEntries - 1);
    return table[2 * e] + (x - e) * table[2 * e + 1];
}

// floor for x > INT_MIN without a library call (SSE2 has no rounding instruction).
inline int floorToInt(double x) {
    const int i = static_cast<int>(x);
    return i - (i > x);
}

// Shading of a unit of premultiplied colour for one quantized normal: shaded = premultiplied * a + alpha * s
// (Blinn-Phong is linear in the colour: shadeBlinnPhong(rgb) = rgb * a + s, summed over the lights).
struct ShadeEntry {
    V4 a;  // a.w = 1, so the opacity passes through
    V4 s;  // s.w = 0
};
// The same under grey lights: shaded rgb = premultiplied rgb * a + alpha * s, alpha unchanged. Two floats a normal
// (131 KB, in L2) instead of eight.
struct GreyShade {
    float a, s;
};

// What the kernels shade a classified voxel with: the shading table per normal index (ShadeEntry or GreyShade), and
// the voxels' colours: held by a ClassifiedVoxel, looked up by a CompactVoxel's index (ClassifiedVolume::
// compactColours). The kernels are templates on it, so that one source serves both encodings.
template <class ShadeT, class VoxelT>
struct VoxelShading {
    using Shade = ShadeT;
    using Voxel = VoxelT;
    const Shade* shade = nullptr;
    const ClassifiedVolume::Rgba16* colours = nullptr;  // compact encodings only

    // The voxel's premultiplied colour and opacity, four uint16 in units of kClassifiedScale.
    const std::uint16_t* colour(const Voxel* v) const {
        if constexpr (std::is_same_v<Voxel, CompactVoxel>) return colours[v->colour].data();
        else return v->premultiplied;
    }
    const Shade& shadeOf(const Voxel* v) const { return shade[v->normal]; }
};

// Pixels [u0, u1) x [w0, w1) of the intermediate image, outside which every pixel is empty (zero: transparent and
// black, as it was cleared).
struct PixelBox {
    int u0 = INT_MAX, u1 = INT_MIN, w0 = INT_MAX, w1 = INT_MIN;
    bool empty() const { return u0 >= u1 || w0 >= w1; }
    // Whether the bilinear footprint of intermediate position (u, w) meets the box: u0 - 1 < u < u1, w alike.
    bool seenFrom(double u, double w) const { return u > u0 - 1.0 && w > w0 - 1.0 && u < u1 && w < w1; }
    // Grown to take pixels [begin, end) of rows [rowBegin, rowEnd), unless that is empty.
    void add(int rowBegin, int rowEnd, int begin, int end) {
        if (rowBegin >= rowEnd || begin >= end) return;
        u0 = std::min(u0, begin);
        u1 = std::max(u1, end);
        w0 = std::min(w0, rowBegin);
        w1 = std::max(w1, rowEnd);
    }
    void add(const PixelBox& b) { add(b.w0, b.w1, b.u0, b.u1); }
};

// The whole intermediate image of the factorization, as a PixelBox.
inline PixelBox wholeIntermediate(const ShearWarpFactorization& f) {
    return {0, f.intermediateSize.x, 0, f.intermediateSize.y};
}

struct alignas(64) Counters {  // one cache line per worker
    std::uint64_t taken = 0, transparent = 0, occluded = 0;
    PixelBox occupied;  // holds every pixel a non-transparent voxel reached (those the composite may have changed)
    // A row of `pixels` in the box, of which `reached` are reached by a non-transparent voxel and `taken` sampled.
    void addRow(std::uint64_t rowTaken, int reached, int pixels) {
        taken += rowTaken;
        occluded += std::uint64_t(reached) - rowTaken;
        transparent += pixels - reached;
    }
};

// The intermediate image, with a border of one transparent pixel all round so that the warp's bilinear filter needs
// no bounds checks: pixel (u, w) is at row<P>(0)[w * stride + u], stride = width + 2, P the frame's pixel (V4, or V2
// for a grey scene: the same storage, of which it uses half).
struct Intermediate {
    int stride = 0;
    std::vector<V4> storage;
    std::vector<std::int32_t> links;  // opaquePixelLinks, (width + 1) per row: 0 = not opaque; the last is a sentinel
    template <class P>
    P* row(int w) {
        return reinterpret_cast<P*>(storage.data()) + std::size_t(w + 1) * stride + 1;
    }
    // Rows [w0, w1), borders included, to transparent.
    template <class P>
    void clearRows(int w0, int w1) {
        std::fill(row<P>(w0) - 1, row<P>(w1) - 1, splatTo<P>(0.0f));
    }
};

// Finds the first pixel at or after u that is not opaque, compressing the path of opaquePixelLinks on the way.
inline int skipOpaque(std::int32_t* links, int u) {
    if (links[u] == 0) return u;
    int v = u + links[u];
    if (links[v] == 0) return v;  // one link: the path is as short as it gets
    while (links[v] != 0) v += links[v];
    while (links[u] != 0) {
        const int next = u + links[u];
        links[u] = v - u;
        u = next;
    }
    return v;
}

// Everything the compositing loop reads, fixed for one frame.
struct FrameContext {
    const ShearWarpFactorization* f = nullptr;
    const RleVolume* rle = nullptr;
    const void* shade = nullptr;  // ShadeEntry[NormalTable::kSize], or GreyShade[] under grey lights
    const ClassifiedVolume::Rgba16* colours = nullptr;  // the compact encoding's (rle->compact()); else null
    const float* alphaCorrection = nullptr;
    double spacingRatio = 1.0;     // d: the sample spacing over the unit distance
    bool exactNearOpaque = false;  // d < 1: samples from kExactCorrectionFrom up are corrected exactly
    glm::dvec3 boxMin{0.0}, boxMax{0.0};  // in (i, j, k)
    std::vector<glm::dvec4> halfSpaces;  // the clip planes in (i, j, k) (permutedHalfSpaces)
    float opaqueAlpha = 1.0f;
    double unitDistance = 1.0;
    int width = 0, height = 0;
    bool fourPixels = true;  // Tuning::compositeFourPixels
};

// Which path a band of rows takes: parallel projections that shade each voxel scanline once (`scanlines`), in grey
// pixels (`greyIntermediate`) or colour ones; the others sample per pixel. `greyLights`: the GreyShade table.
struct CompositePath {
    bool scanlines = false;
    bool greyIntermediate = false;
    bool greyLights = false;
};

}  // namespace volscope::shearwarp
