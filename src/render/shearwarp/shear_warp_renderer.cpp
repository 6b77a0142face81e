#include "render/shearwarp/shear_warp_renderer.h"

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstring>
#include <string>
#include <type_traits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/error.h"
#include "core/optics.h"
#include "render/shearwarp/parallel.h"

// GCC on x86-64 compiles the compositing kernels a second time for AVX2 (composite_kernels.inl).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define VOLSCOPE_SHEARWARP_AVX2 1
#else
#define VOLSCOPE_SHEARWARP_AVX2 0
#endif

namespace volscope {

using shearwarp::parallelFor;

namespace {

// Four floats in one SIMD register (GCC/Clang vector extensions: SSE on x86-64, NEON on ARM).
typedef float V4 __attribute__((vector_size(16)));
typedef std::uint16_t V4u16 __attribute__((vector_size(8)));
// Two floats: a grey pixel, (L, alpha).
typedef float V2 __attribute__((vector_size(8)));

// Entries of the opacity-correction table over alpha in [0, 1], interpolated linearly. Let d be the sample spacing
// over the unit distance. With d >= 1 (which the default unit distance, the smallest voxel spacing, gives every
// parallel view), the table is within 2e-8 of the exact ratio (relative) below alpha = 0.9, and within 4e-6 above it
// (d in (1, 1.5]; less beyond). Below d = 1 the ratio has a cusp at alpha = 1 that no table follows: off by 3.6e-2 at
// d = 0.3 and by 4.6e-1 at d = 0.1. So there, samples from kExactCorrectionFrom up are corrected exactly, and the
// table is within 3e-7 below it.
constexpr int kAlphaEntries = 4096;
constexpr float kExactCorrectionFrom = 0.9f;
// Tasks per thread: the intermediate image is cut into this many bands of rows per thread, which threads take in
// turn. A band runs through all slices with its rows inner, so it reads each slice's RLE scanlines for its rows as one
// contiguous stretch; bands of a few rows would jump between slices and wait on memory at every row. One thread takes
// the whole image as one band: it has no load to balance, and each band's edge costs a scanline shaded twice and a
// setup of every slice (the CT head on one thread, one band against four: head-on 1.06x the frame rate, azimuth 60
// 1.03x, azimuth 30 elevation 20 1.01x).
constexpr int kBandsPerThread = 4;

// The RLE (and value) copy for the factorization's order of the axes: two per principal axis, i and j cyclic or
// swapped.
int copyFor(const ShearWarpFactorization& f) {
    return 2 * f.principalAxis + (f.axes.x == (f.principalAxis + 1) % 3 ? 0 : 1);
}

// Whether this CPU runs the AVX2 kernels.
bool cpuHasAvx2() {
#if VOLSCOPE_SHEARWARP_AVX2
    static const bool has = __builtin_cpu_supports("avx2");
    return has;
#else
    return false;
#endif
}

ScanlineRule scanlineRule(const ShearWarpOptions& options) {
    return {options.scanlinesAlongShear, options.scanlinesAlongLongerAxis};
}

double millisecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

V4 splat(float x) { return V4{x, x, x, x}; }

// The intermediate image's pixels, and the shaded scanlines': premultiplied colour and opacity, V4 (r, g, b, alpha);
// or, for a grey scene (grey classification, grey lights or none, grey background: ShearWarpOptions::greyIntermediate),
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

// Walks one RLE scanline forward: at(p) is the voxel at padded position p, or nullptr when it is transparent.
// Positions asked for never decrease; pair(p) asks for p and p + 1 and stays at p's run, so that the next pair may
// start at p again (a perspective slice magnified into the intermediate image has several pixels per voxel).
struct RunCursor {
    const std::uint32_t* run = nullptr;
    const std::uint32_t* runLast = nullptr;
    const ClassifiedVoxel* data = nullptr;  // the current run's first voxel, when it is non-transparent
    int start = 0, end = 0;
    bool nonTransparent = false;

    void init(const RleSlice& s, int scanline) {
        run = s.runs.data() + s.runStart[scanline];
        runLast = s.runs.data() + s.runStart[scanline + 1];
        data = s.voxels.data() + s.voxelStart[scanline];
        start = 0;
        end = static_cast<int>(*run++);
        nonTransparent = false;
    }
    void advance() {
        if (nonTransparent) data += end - start;
        start = end;
        if (run == runLast) {  // past the scanline: transparent for ever
            end = INT_MAX;
            nonTransparent = false;
            return;
        }
        end += static_cast<int>(*run++);
        nonTransparent = !nonTransparent;
    }
    const ClassifiedVoxel* at(int p) {
        while (p >= end) advance();
        return nonTransparent ? data + (p - start) : nullptr;
    }
    void pair(int p, const ClassifiedVoxel*& v0, const ClassifiedVoxel*& v1) {
        v0 = at(p);
        if (p + 1 < end) {
            v1 = nonTransparent ? v0 + 1 : nullptr;
        } else {
            RunCursor next = *this;  // p + 1 is in a later run
            v1 = next.at(p + 1);
        }
    }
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

}  // namespace

// Shading of a unit of premultiplied colour for one quantized normal: shaded = premultiplied * a + alpha * s
// (Blinn-Phong is linear in the colour: shadeBlinnPhong(rgb) = rgb * a + s, summed over the lights).
struct ShearWarpRenderer::ShadeEntry {
    V4 a;  // a.w = 1, so the opacity passes through
    V4 s;  // s.w = 0
};

ShearWarpRenderer::ShearWarpRenderer() : ShearWarpRenderer(ShearWarpOptions{}) {}
ShearWarpRenderer::ShearWarpRenderer(ShearWarpOptions options)
    : options_(options), intermediate_(std::make_unique<Intermediate>()), reduced_(std::make_unique<ReducedImage>()) {
    if (!(options_.transparentAlpha >= 0.0 && options_.transparentAlpha < 1.0))
        throw UsageError("shearwarp: the opacity threshold must be in [0, 1), not " +
                         std::to_string(options_.transparentAlpha));
    if (options_.maxFilledGap < 0)
        throw UsageError("shearwarp: the longest gap to fill must be 0 or more voxels, not " +
                         std::to_string(options_.maxFilledGap));
}
ShearWarpRenderer::~ShearWarpRenderer() = default;

namespace {

// Everything the compositing loop reads, fixed for one frame.
struct FrameContext {
    const ShearWarpFactorization* f = nullptr;
    const RleVolume* rle = nullptr;
    const void* shade = nullptr;  // ShadeEntry[NormalTable::kSize]
    const float* alphaCorrection = nullptr;
    double spacingRatio = 1.0;     // d: the sample spacing over the unit distance
    bool exactNearOpaque = false;  // d < 1: samples from kExactCorrectionFrom up are corrected exactly
    glm::dvec3 boxMin{0.0}, boxMax{0.0};  // in (i, j, k)
    float opaqueAlpha = 1.0f;
    double unitDistance = 1.0;
    int width = 0, height = 0;
    bool fourPixels = true;  // ShearWarpOptions::compositeFourPixels
};

}  // namespace

// The intermediate image, with a border of one transparent pixel all round so that the warp's bilinear filter needs
// no bounds checks: pixel (u, w) is at row<P>(0)[w * stride + u], stride = width + 2, P the frame's pixel (V4, or V2
// for a grey scene: the same storage, of which it uses half).
struct ShearWarpRenderer::Intermediate {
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

namespace {

using Intermediate = ShearWarpRenderer::Intermediate;

// floor for x > INT_MIN without a library call (SSE2 has no rounding instruction).
inline int floorToInt(double x) {
    const int i = static_cast<int>(x);
    return i - (i > x);
}

// The kernels twice: for x86-64's baseline (SSE2), and for AVX2 where GCC can target it. The same source and the
// same float operations, VEX-encoded (three operands, fewer register copies); not FMA, which would fuse products into
// sums and round them once instead of twice. renderTarget picks one (ShearWarpOptions::avx2Kernels, cpuHasAvx2).
namespace baseline {
#include "render/shearwarp/composite_kernels.inl"
}  // namespace baseline
#if VOLSCOPE_SHEARWARP_AVX2
#pragma GCC push_options
#pragma GCC target("avx2")
namespace avx2 {
#include "render/shearwarp/composite_kernels.inl"
}  // namespace avx2
#pragma GCC pop_options
#endif

// The final image is written with streaming stores: 32 bytes a pixel, 8 MB at 512^2, written and not read again
// during the frame; a normal store would first read each cache line it fills (and evict the intermediate image).
inline void streamStore(glm::dvec4* p, const glm::dvec4& v) {
#if defined(__SSE2__)
    _mm_stream_pd(&p->x, _mm_set_pd(v.y, v.x));
    _mm_stream_pd(&p->z, _mm_set_pd(v.w, v.z));
#else
    *p = v;
#endif
}
inline void streamFill(glm::dvec4* begin, glm::dvec4* end, const glm::dvec4& v) {
    for (; begin < end; ++begin) streamStore(begin, v);
}
// The 8-bit target: 4 bytes a pixel, written with plain stores (a 512^2 frame is 1 MB, which stays in the caches).
inline void streamStore(std::uint32_t* p, std::uint32_t v) { *p = v; }
inline void streamFill(std::uint32_t* begin, std::uint32_t* end, std::uint32_t v) { std::fill(begin, end, v); }

// RGBA8 of a colour in [0, 1] (and alpha): round(255 x), as io's 8-bit writers quantize.
inline std::uint32_t packRgba8(const V4& o) {
#if defined(__SSE2__)
    const __m128i i = _mm_cvtps_epi32(_mm_mul_ps(__m128(o), _mm_set1_ps(255.0f)));
    const __m128i w = _mm_packs_epi32(i, i);
    return static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_packus_epi16(w, w)));
#else
    std::uint32_t r = 0;
    for (int ch = 0; ch < 4; ++ch)
        r |= std::uint32_t(std::lrint(std::clamp(o[ch], 0.0f, 1.0f) * 255.0f)) << (8 * ch);
    return r;
#endif
}
inline std::uint32_t packRgba8(const glm::dvec4& v) {
    return packRgba8(V4{float(v.r), float(v.g), float(v.b), float(v.a)});
}

// Asks for the cache line holding address p, which need not be inside any object (a prefetch never faults). GCC 12's
// dead-code elimination drops __builtin_prefetch (and so _mm_prefetch) from the warp's pixel loop, so on x86 the
// instruction is written out.
inline void prefetchLine(std::uintptr_t p) {
#if defined(__SSE2__) && defined(__GNUC__)
    asm volatile("prefetcht0 (%0)" : : "r"(p));
#else
    __builtin_prefetch(reinterpret_cast<const void*>(p), 0, 3);
#endif
}

// The whole intermediate image of the factorization, as a PixelBox.
PixelBox wholeIntermediate(const ShearWarpFactorization& f) {
    return {0, f.intermediateSize.x, 0, f.intermediateSize.y};
}

// Parallel projections: the pixels x in [0, imageWidth) of a final row whose (u, w) = h0 + x dx see the box's pixels
// (PixelBox::seenFrom). h0 + x dx is monotone in x in floating point too (a product and a sum, each rounded
// monotonically), so they form one run [begin, end): found from the exact bounds, widened by a pixel each side, and its
// ends trimmed by the per-pixel test itself, so that every pixel inside passes it and none outside does.
inline std::pair<int, int> visibleRun(const glm::dvec3& h0, const glm::dvec3& dx, const PixelBox& box, int imageWidth) {
    if (box.empty()) return {0, 0};
    double lo = -1e300, hi = 1e300;
    auto inside = [&](double a, double b, double low, double high) {  // low < a + b x < high
        if (b == 0.0) {
            if (!(a > low && a < high)) hi = -1e300;
            return;
        }
        const double x0 = (low - a) / b, x1 = (high - a) / b;
        lo = std::max(lo, std::min(x0, x1));
        hi = std::min(hi, std::max(x0, x1));
    };
    inside(h0.x, dx.x, box.u0 - 1.0, box.u1);
    inside(h0.y, dx.y, box.w0 - 1.0, box.w1);
    int begin = static_cast<int>(std::clamp(std::floor(lo) - 1.0, 0.0, double(imageWidth)));
    int end = hi < lo ? begin : static_cast<int>(std::clamp(std::ceil(hi) + 1.0, double(begin), double(imageWidth)));
    auto sees = [&](int x) {
        const glm::dvec3 h = h0 + double(x) * dx;
        return box.seenFrom(h.x, h.y);
    };
    while (begin < end && !sees(begin)) ++begin;
    while (end > begin && !sees(end - 1)) --end;
    return {begin, end};
}

// A row hook for warpRows that handles no row.
struct NoRowSpan {
    template <class Row, class Out>
    bool operator()(int, int, int, const glm::dvec3&, const Row&, Out*) const {
        return false;
    }
};

// A parallel projection's final row, stepped in 32.32 fixed point: (u + 1, w + 1) times 2^32, so that the positions
// the footprint admits (-1 < u < width, -1 < w < height) are positive, and a pixel costs two integer adds where the
// double position costs a multiply, two floors and four conversions (the warp of the CT head at azimuth 30, elevation
// 20 took 0.67x (double target) to 0.76x (8-bit) the time).
// The result differs from the double position's by float rounding (2e-7 at most in the CT head's views).
struct FixedPointRow {
    static constexpr double kOne = 4294967296.0;  // 2^32
    std::int64_t u = 0, w = 0, du = 0, dw = 0;

    static int whole(std::int64_t v) { return static_cast<int>(v >> 32) - 1; }  // floor(u), from -1
    static float fraction(std::int64_t v) {
        return static_cast<float>(v & 0xFFFFFFFF) * static_cast<float>(1.0 / kOne);
    }
    // The run of n pixels from position `first` with step d. The run's ends are inside the footprint; rounding
    // the step to 2^-32 moves the last position by up to n 2^-33 pixel (1e-7 for 1000 pixels), so the start (and, for
    // a run as long as the image, the step) is nudged by as much to keep both ends, and so every position between
    // (the steps are exact), at floor(u) in [-1, width - 1] and floor(w) in [-1, height - 1].
    FixedPointRow(const glm::dvec3& first, const glm::dvec3& d, int n, int width, int height) {
        auto fixed = [](double v) { return static_cast<std::int64_t>(std::llround(v * kOne)); };
        u = fixed(first.x + 1.0);
        w = fixed(first.y + 1.0);
        du = fixed(d.x);
        dw = fixed(d.y);
        keepInside(u, du, n, width);
        keepInside(w, dw, n, height);
    }
    // Keeps v and v + (n - 1) dv in [0, (size + 1) 2^32).
    static void keepInside(std::int64_t& v, std::int64_t& dv, int n, int size) {
        const std::int64_t limit = (std::int64_t(size + 1) << 32) - 1;
        std::int64_t last = v + std::int64_t(n - 1) * dv;
        if (std::abs(last - v) > limit) {  // n >= 2: shorten the step
            const std::int64_t shorter = (std::abs(last - v) - limit + n - 2) / (n - 1);
            dv += dv > 0 ? -shorter : shorter;
            last = v + std::int64_t(n - 1) * dv;
        }
        const std::int64_t lo = std::min(v, last), hi = std::max(v, last);
        if (lo < 0) v -= lo;
        else if (hi > limit) v -= hi - limit;
    }
};
// How many pixels ahead along a final row the warp asks for its footprint (parallel projections). A final row crosses
// the intermediate image obliquely in general, a new cache line every pixel or two, in a pattern the hardware's
// stride prefetchers do not follow. 8 pixels ahead hid most of that latency on the 2-core VM: the warp of the CT head
// at azimuth 30, elevation 20 took 0.71x (double target) and 0.74x (8-bit) the time without it, at azimuth 10,
// elevation 40 0.85x; 4 and 16 pixels a little less.
constexpr int kWarpPrefetchDistance = 8;

// Asks for the footprint kWarpPrefetchDistance pixels on: its two rows, from this footprint's upper left pixel r0
// (`aheadBytes` on from it, rows `rowBytes` apart).
template <class P>
inline void prefetchFootprintAhead(const P* r0, std::ptrdiff_t aheadBytes, std::ptrdiff_t rowBytes) {
    const std::uintptr_t ahead = reinterpret_cast<std::uintptr_t>(r0) + aheadBytes;
    prefetchLine(ahead);
    prefetchLine(ahead + rowBytes);
}

#if defined(__SSE2__)
// A run of n final pixels from grey intermediate pixels, four pixels at a time, stepped as warpRows steps r: bit for
// bit what the per-pixel path of renderTarget gives, one pixel at a time (which also takes the last n mod 4). The four
// footprints' luminances and opacities are transposed into one register each, so that the filter works on four pixels
// an instruction, where the per-pixel path spends a register on one pixel's two channels. emit(out, l, alpha) writes
// the four pixels from their filtered luminance and opacity.
template <class Out, class Emit, class Pixel>
void warpGreyRun(FixedPointRow r, int n, const V2* origin, std::ptrdiff_t rowStride, std::ptrdiff_t aheadBytes,
                 Out* out, const Emit& emit, const Pixel& pixel) {
    const V4 toFraction = splat(static_cast<float>(1.0 / FixedPointRow::kOne));
    // The positions' low 32 bits (their fractions times 2^32), four pixels a register: stepped in 32-bit lanes, which
    // wrap as the 64-bit positions' low halves do.
    auto lowBits = [](std::int64_t v, std::int64_t d) {
        const auto lo = [](std::int64_t x) { return static_cast<int>(static_cast<std::uint32_t>(x)); };
        return _mm_setr_epi32(lo(v), lo(v + d), lo(v + 2 * d), lo(v + 3 * d));
    };
    const __m128i stepU = _mm_set1_epi32(static_cast<int>(static_cast<std::uint32_t>(4 * r.du)));
    const __m128i stepW = _mm_set1_epi32(static_cast<int>(static_cast<std::uint32_t>(4 * r.dw)));
    __m128i loU = lowBits(r.u, r.du), loW = lowBits(r.w, r.dw);
    // FixedPointRow::fraction of each lane: an unsigned 32-bit value to float, rounded once (its 16-bit halves are
    // exact floats, and their sum rounds as the conversion does), then scaled by 2^-32 (exact).
    auto fractions = [&](__m128i lo) {
        const __m128 high = _mm_cvtepi32_ps(_mm_srli_epi32(lo, 16));
        const __m128 low = _mm_cvtepi32_ps(_mm_and_si128(lo, _mm_set1_epi32(0xFFFF)));
        return V4(_mm_add_ps(_mm_mul_ps(high, _mm_set1_ps(65536.0f)), low)) * toFraction;
    };
    // Four 4-float rows (one per pixel: a, b, c, d of its footprint row) into the four columns.
    auto transpose = [](const __m128 (&x)[4], V4& a, V4& b, V4& c, V4& d) {
        const __m128 t0 = _mm_unpacklo_ps(x[0], x[1]), t1 = _mm_unpacklo_ps(x[2], x[3]);
        const __m128 t2 = _mm_unpackhi_ps(x[0], x[1]), t3 = _mm_unpackhi_ps(x[2], x[3]);
        a = V4(_mm_movelh_ps(t0, t1));
        b = V4(_mm_movehl_ps(t1, t0));
        c = V4(_mm_movelh_ps(t2, t3));
        d = V4(_mm_movehl_ps(t3, t2));
    };
    // Pixel (-1, -1), so that a footprint's upper left pixel is at the positions' whole parts (FixedPointRow::whole
    // plus 1) without the subtractions.
    const V2* const corner = origin - rowStride - 1;
    int x = 0;
    for (; x + 4 <= n; x += 4, out += 4) {
        __m128 top[4], bottom[4];  // per pixel: (L, alpha) left and right, in its upper and lower row
#pragma GCC unroll 4
        for (int k = 0; k < 4; ++k, r.u += r.du, r.w += r.dw) {
            const V2* r0 = corner + (r.w >> 32) * rowStride + (r.u >> 32);
            prefetchFootprintAhead(r0, aheadBytes, rowStride * std::ptrdiff_t(sizeof(V2)));
            top[k] = __m128(loadGreyPair(r0));
            bottom[k] = __m128(loadGreyPair(r0 + rowStride));
        }
        const V4 fu = fractions(loU), fw = fractions(loW);
        loU = _mm_add_epi32(loU, stepU);
        loW = _mm_add_epi32(loW, stepW);
        V4 topL, topA, topRightL, topRightA, bottomL, bottomA, bottomRightL, bottomRightA;
        transpose(top, topL, topA, topRightL, topRightA);
        transpose(bottom, bottomL, bottomA, bottomRightL, bottomRightA);
        // The per-pixel path's lerps along u, then w, per channel.
        const V4 upperL = topL + fu * (topRightL - topL), upperA = topA + fu * (topRightA - topA);
        const V4 lowerL = bottomL + fu * (bottomRightL - bottomL), lowerA = bottomA + fu * (bottomRightA - bottomA);
        emit(out, upperL + fw * (lowerL - upperL), upperA + fw * (lowerA - upperA));
    }
    for (; x < n; ++x, ++out, r.u += r.du, r.w += r.dw)
        pixel(FixedPointRow::whole(r.u), FixedPointRow::whole(r.w), FixedPointRow::fraction(r.u),
              FixedPointRow::fraction(r.w), out);
}
#endif

// Warps the intermediate image (width x height pixels) to `image` through M_warp: each final pixel (x, y) maps to
// intermediate (u, w) = intermediateFromImage (x, y, 1) (divided by its third coordinate in perspective); where
// -1 < u < width and -1 < w < height, pixel(u0, w0, fu, fw, out) writes it from the bilinear footprint u0 = floor(u),
// fu = u - u0 (and w's), the intermediate image's border of one empty pixel covering u0 = -1 and u0 + 1 = width
// (with streamStore: `image`'s pixels are 16-byte aligned, as std::vector<glm::dvec4>'s storage is);
// elsewhere it gets `missed`. Every pixel of `image` is written, so a reused image needs no clearing. Parallel
// projections: span(worker, begin, end, h0, r, out) may write a row's whole visible run [begin, end) itself (pixel x
// at h0 + x intermediateFromImage[0], or stepped from r, the FixedPointRow at `begin`; `worker`, the thread running
// the row, for scratch of its own) and return true. `occupied` (parallel projections): intermediate pixels outside it
// are empty, and a final pixel whose footprint lies outside it gets `missed` without being filtered, which must then
// be what the filter gives an empty footprint. The box is widened by a pixel (within the image) first, as the rows
// step in fixed point, a pixel's position a little off the double one that the run is found from; and a row is
// stepped from the start of its run through the whole intermediate image, so that each pixel's position is the one
// the whole warp gives it. Returns how many final pixels were filtered.
template <class Out, class Pixel, class Span = NoRowSpan>
std::uint64_t warpRows(const ShearWarpFactorization& f, int threads, const RenderSettings& settings, Out* pixels,
                       const Out& missed, const PixelBox& occupied, Pixel&& pixel, Span&& span = Span{}) {
    const int width = f.intermediateSize.x, height = f.intermediateSize.y;
    const PixelBox whole = wholeIntermediate(f);
    PixelBox box;
    if (!occupied.empty()) {
        box.u0 = std::max(0, occupied.u0 - 1);
        box.u1 = std::min(width, occupied.u1 + 1);
        box.w0 = std::max(0, occupied.w0 - 1);
        box.w1 = std::min(height, occupied.w1 + 1);
    }
    std::vector<std::uint64_t> filtered(std::size_t(std::max(threads, 1)), 0);
    const glm::dmat3& fromImage = f.intermediateFromImage;
    const bool perspective = f.perspective;
    parallelFor(threads, settings.height, 8, [&](int y, int worker) {
        // A copy in the row's own frame, which no store of the row can reach: the compiler keeps what it holds in
        // registers (the original is reached through a reference that the pixel stores might alias).
        auto pixelHere = pixel;
        Out* out = pixels + std::size_t(y) * settings.width;
        const glm::dvec3 h0 = fromImage * glm::dvec3(0.0, y, 1.0), dx = fromImage[0];
        if (!perspective) {
            const auto [first, last] = visibleRun(h0, dx, whole, settings.width);
            const auto [begin, end] = visibleRun(h0, dx, box, settings.width);  // within [first, last)
            filtered[worker] += end - begin;
            streamFill(out, out + begin, missed);
            streamFill(out + end, out + settings.width, missed);
            FixedPointRow r(h0 + double(first) * dx, dx, last - first, width, height);
            r.u += std::int64_t(begin - first) * r.du;  // exactly as many steps from `first`
            r.w += std::int64_t(begin - first) * r.dw;
            if (!span(worker, begin, end, h0, r, out)) {
                for (int x = begin; x < end; ++x, r.u += r.du, r.w += r.dw) {
                    const int u0 = FixedPointRow::whole(r.u), w0 = FixedPointRow::whole(r.w);
                    pixelHere(u0, w0, FixedPointRow::fraction(r.u), FixedPointRow::fraction(r.w), out + x);
                }
            }
        } else {
            for (int x = 0; x < settings.width; ++x) {
                const glm::dvec3 h = h0 + double(x) * dx;
                if (!(h.z > 0.0)) {
                    streamStore(out + x, missed);
                    continue;
                }
                const double u = h.x / h.z, w = h.y / h.z;
                if (!whole.seenFrom(u, w)) {
                    streamStore(out + x, missed);
                    continue;
                }
                const int u0 = floorToInt(u), w0 = floorToInt(w);
                pixelHere(u0, w0, static_cast<float>(u - u0), static_cast<float>(w - w0), out + x);
                ++filtered[worker];
            }
        }
#if defined(__SSE2__)
        _mm_sfence();  // the row's streaming stores are done before the parallel loop's join publishes them
#endif
    });
    std::uint64_t total = 0;
    for (std::uint64_t n : filtered) total += n;
    return total;
}

template <class Pixel, class Span = NoRowSpan>
std::uint64_t warpToImage(const ShearWarpFactorization& f, int threads, const RenderSettings& settings, Image& image,
                          const glm::dvec4& missed, const PixelBox& occupied, Pixel&& pixel, Span&& span = Span{}) {
    if (image.width != settings.width || image.height != settings.height ||
        image.pixels.size() != std::size_t(settings.width) * settings.height)
        image = Image(settings.width, settings.height);
    return warpRows(f, threads, settings, image.pixels.data(), missed, occupied, pixel, span);
}

}  // namespace

Image ShearWarpRenderer::render(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                RenderStats& stats) {
    Image image;
    renderInto(scene, camera, settings, stats, image);
    return image;
}

void ShearWarpRenderer::renderInto(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                   RenderStats& stats, Image& image) {
    renderTarget(scene, camera, settings, stats, image);
}

void ShearWarpRenderer::renderInto(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                   RenderStats& stats, Rgba8Image& image) {
    if (image.width != settings.width || image.height != settings.height ||
        image.pixels.size() != std::size_t(settings.width) * settings.height) {
        image.width = settings.width;
        image.height = settings.height;
        image.pixels.assign(std::size_t(settings.width) * settings.height, 0u);
    }
    renderTarget(scene, camera, settings, stats, image);
}

template <class Target>
void ShearWarpRenderer::renderTarget(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                     RenderStats& stats, Target& image) {
    VS_CHECK_GT(settings.width, 0);
    VS_CHECK_GT(settings.height, 0);
    const int threads = shearwarp::resolveThreadCount(settings.threads);
    const Volume& volume = scene.volume();
    if (volume_.expired() || volume_.lock() != scene.sharedVolume()) {
        classified_.reset();
        for (ValueSlices& v : values_) v.reset();
        volume_ = scene.sharedVolume();
    }
    if (settings.mode != CompositeMode::Composite) {
        if constexpr (std::is_same_v<Target, Image>) {
            renderReduction(scene, camera, settings, threads, stats, image);
        } else {
            Image full;
            renderReduction(scene, camera, settings, threads, stats, full);
            for (std::size_t n = 0; n < full.pixels.size(); ++n) image.pixels[n] = packRgba8(full.pixels[n]);
        }
        return;
    }

    // --- Classification and encoding, only when something changed ---------------------------------------------
    auto start = std::chrono::steady_clock::now();
    const ClassifiedVolume::Stats cs =
        classified_.classify(volume, scene.tfTable(), options_.transparentAlpha, threads);
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    factorization_ = factorizeView(camera, volume.geometry(), settings.width, settings.height, boxMin, boxMax,
                                   scanlineRule(options_));
    const ShearWarpFactorization& f = factorization_;
    RleVolume& rle = rle_[copyFor(f)];
    bool encoded = false;
    if (!rle.valid(classified_.revision())) {
        rle.build(classified_, f.axes, options_.maxFilledGap, threads);
        encoded = true;
    }
    if (!cs.unchanged || encoded) {
        const double ms = millisecondsSince(start);
        stats.addStage("classify", ms);
        if (!cs.unchanged) stats.extra["tf_change_ms"] = ms;
        stats.extra["classify_ms"] = cs.prepareMs + cs.classifyMs;
        stats.extra["encode_ms"] = encoded ? rle.buildMs() : 0.0;
        stats.extra["encoded_slices"] = encoded ? rle.encodedSlices() : 0;
        stats.extra["reclassified_bricks"] = cs.reclassifiedBricks;
        stats.extra["kept_bricks"] = cs.keptBricks;
        stats.extra["transparent_bricks"] = cs.transparentBricks;
    }

    // --- Shading table and opacity correction, only when the lighting or the spacing changed --------------------
    start = std::chrono::steady_clock::now();
    const glm::dmat3 worldFromView(camera.worldFromView());
    // Perspective: toward the eye from the volume's centre, or the view's backward axis when the eye is at the centre
    // (where that direction is undefined).
    const glm::dvec3 centreToEye = camera.eye() - volume.geometry().centerWorld();
    const glm::dvec3 toEye = f.perspective && glm::length(centreToEye) > 1e-9 * volume.geometry().diagonalLength()
                                 ? glm::normalize(centreToEye)
                                 : worldFromView[2];
    std::vector<double> key{double(scene.material.shade), scene.material.ambient, scene.material.diffuse,
                            scene.material.specular, scene.material.specularPower, toEye.x, toEye.y, toEye.z};
    struct WorldLight {
        glm::dvec3 toLight, color;
    };
    std::vector<WorldLight> lights;
    for (const Light& light : scene.lights) {
        const glm::dvec3 d = glm::normalize(light.headlight ? worldFromView * light.direction : light.direction);
        lights.push_back({d, light.color});
        key.insert(key.end(), {d.x, d.y, d.z, light.color.r, light.color.g, light.color.b});
    }
    if (key != shadeKey_) {
        greyLights_ = true;
        for (const WorldLight& l : lights) greyLights_ = greyLights_ && l.color.r == l.color.g && l.color.g == l.color.b;
        shadeTable_.resize(NormalTable::kSize);
        greyShadeTable_.resize(2 * NormalTable::kSize);
        const Material& m = scene.material;
        parallelFor(threads, NormalTable::kSize, 512, [&](int n, int) {
            ShadeEntry& e = shadeTable_[n];
            if (!m.shade) {
                e.a = V4{1.0f, 1.0f, 1.0f, 1.0f};
                e.s = V4{0.0f, 0.0f, 0.0f, 0.0f};
                greyShadeTable_[2 * n] = 1.0f;
                greyShadeTable_[2 * n + 1] = 0.0f;
                return;
            }
            const glm::dvec3 normal = NormalTable::decode(n);  // zero for kZeroNormal: lit as facing the light
            glm::dvec3 a(0.0), s(0.0);
            for (const WorldLight& l : lights) {
                const glm::dvec3 lit = shadeBlinnPhong(glm::dvec3(1.0), normal, 0.0, l.toLight, toEye, l.color, m);
                const glm::dvec3 highlight =
                    shadeBlinnPhong(glm::dvec3(0.0), normal, 0.0, l.toLight, toEye, l.color, m);
                a += lit - highlight;
                s += highlight;
            }
            e.a = V4{float(a.r), float(a.g), float(a.b), 1.0f};
            e.s = V4{float(s.r), float(s.g), float(s.b), 0.0f};
            greyShadeTable_[2 * n] = float(a.r);
            greyShadeTable_[2 * n + 1] = float(s.r);
        });
        shadeKey_ = std::move(key);
    }
    const double unitDistance = scene.unitDistance();
    const double ratio = f.sampleSpacingMm / unitDistance;
    if (!f.perspective && ratio != alphaCorrectionRatio_) {
        // corrected(alpha) / alpha at alpha = e / kAlphaEntries (its limit, the ratio itself, at 0), with slopes.
        std::vector<double> value(kAlphaEntries + 1);
        value[0] = ratio;
        for (int e = 1; e <= kAlphaEntries; ++e) {
            const double alpha = double(e) / kAlphaEntries;
            value[e] = opacityCorrection(alpha, f.sampleSpacingMm, unitDistance) / alpha;
        }
        alphaCorrection_.resize(2 * kAlphaEntries);
        for (int e = 0; e < kAlphaEntries; ++e) {
            alphaCorrection_[2 * e] = static_cast<float>(value[e]);
            alphaCorrection_[2 * e + 1] = static_cast<float>(value[e + 1] - value[e]);
        }
        alphaCorrectionRatio_ = ratio;
    }
    stats.addStage("shade", millisecondsSince(start));

    // --- Composite ---------------------------------------------------------------------------------------------
    start = std::chrono::steady_clock::now();
    FrameContext c;
    c.f = &f;
    c.rle = &rle;
    const bool grey = greyLights_ || !scene.material.shade;
    c.shade = grey ? static_cast<const void*>(greyShadeTable_.data()) : static_cast<const void*>(shadeTable_.data());
    c.alphaCorrection = alphaCorrection_.data();
    c.spacingRatio = ratio;
    c.exactNearOpaque = ratio < 1.0;
    auto permute = [&](const glm::dvec3& v) { return glm::dvec3(v[f.axes.x], v[f.axes.y], v[f.axes.z]); };
    c.boxMin = permute(boxMin);
    c.boxMax = permute(boxMax);
    c.opaqueAlpha = static_cast<float>(settings.earlyTermination ? settings.terminationAlpha : options_.opaqueAlpha);
    c.unitDistance = unitDistance;
    c.width = f.intermediateSize.x;
    c.height = f.intermediateSize.y;
    c.fourPixels = options_.compositeFourPixels;
    const bool scanlines = !f.perspective && options_.shadeScanlinesOnce;
    const glm::dvec3 background = scene.background;
    // Luminance and opacity only, where every colour in the frame is grey (see splatTo): the paths that shade scanlines
    // once (the per-sample path of perspective views keeps colour pixels).
    const bool greyIntermediate = options_.greyIntermediate && scanlines && grey && classified_.greyColours() &&
                                  background.r == background.g && background.g == background.b;
    // Cleared to transparent and not opaque; the storage is kept from frame to frame (a fresh allocation of this
    // size is a fresh mapping, and its page faults cost more than the clearing).
    Intermediate& intermediate = *intermediate_;
    intermediate.stride = c.width + 2;
    // Each band clears its own rows just before compositing them (in parallel, and into the cache it is about to
    // work in); the border rows above and below are cleared here.
    intermediate.storage.resize(std::size_t(intermediate.stride) * (c.height + 2));
    intermediate.links.resize(std::size_t(c.width + 1) * c.height);
    auto clearRows = [&](int w0, int w1) {
        greyIntermediate ? intermediate.clearRows<V2>(w0, w1) : intermediate.clearRows<V4>(w0, w1);
    };
    clearRows(-1, 0);
    clearRows(c.height, c.height + 1);
    const bool useAvx2 = options_.avx2Kernels && cpuHasAvx2();
    const int bands = std::clamp(threads == 1 ? 1 : kBandsPerThread * threads, 1, std::max(1, c.height));
    const int bandRows = (c.height + bands - 1) / bands;
    std::vector<Counters> counters(threads);
    parallelFor(threads, bands, 1, [&](int band, int worker) {
        const int w0 = std::min(c.height, band * bandRows), w1 = std::min(c.height, w0 + bandRows);
        clearRows(w0, w1);
        std::fill(intermediate.links.begin() + std::ptrdiff_t(w0) * (c.width + 1),
                  intermediate.links.begin() + std::ptrdiff_t(w1) * (c.width + 1), 0);
#if VOLSCOPE_SHEARWARP_AVX2
        if (useAvx2) {
            avx2::compositeBand(c, intermediate, w0, w1, scanlines, greyIntermediate, grey, counters[worker]);
            return;
        }
#endif
        baseline::compositeBand(c, intermediate, w0, w1, scanlines, greyIntermediate, grey, counters[worker]);
    });
    Counters total;
    for (const Counters& n : counters) {
        total.taken += n.taken;
        total.transparent += n.transparent;
        total.occluded += n.occluded;
        total.occupied.add(n.occupied);
    }
    // The rows that shade scanlines once record what they reach; the per-sample path does not.
    const PixelBox occupied = scanlines && options_.warpOccupiedBox ? total.occupied : wholeIntermediate(f);
    stats.addStage("composite", millisecondsSince(start));

    // --- Warp --------------------------------------------------------------------------------------------------
    start = std::chrono::steady_clock::now();
    const glm::dvec4 backgroundPixel(background, 0.0);
    // FrontToBack::over (colour + (1 - alpha) background, clamped to [0, 1]) in float, on the filtered pixel's
    // four channels at once: the intermediate image is float already, and this is the warp's per-pixel cost.
    const V4 background4{float(background.r), float(background.g), float(background.b), 0.0f};
    // A filtered footprint p over the background (clamped colour, p's alpha) into the target; the background pixel
    // where p is empty.
    const std::uint32_t background8 = packRgba8(backgroundPixel);
    // The per-pixel lambdas capture by value, and warpRows copies them into each row: the target's 32-bit stores
    // could otherwise alias the ints they read through references (the stride, the image's size), and the compiler
    // reloaded those at every pixel.
    auto write = [backgroundPixel, background4, background8](const V4& p, auto* out) {
        constexpr bool kDouble = std::is_same_v<std::remove_pointer_t<decltype(out)>, glm::dvec4>;
        if (p[3] == 0.0f) {
            if constexpr (kDouble) streamStore(out, backgroundPixel);
            else *out = background8;
            return;
        }
        V4 o = p + splat(1.0f - p[3]) * background4;
#if defined(__SSE2__)
        o = V4(_mm_min_ps(_mm_max_ps(__m128(o), _mm_setzero_ps()), _mm_set1_ps(1.0f)));
#else
        for (int ch = 0; ch < 3; ++ch) o[ch] = std::clamp(o[ch], 0.0f, 1.0f);
#endif
        o[3] = p[3];
        if constexpr (kDouble) {
#if defined(__SSE2__)
            _mm_stream_pd(&out->x, _mm_cvtps_pd(__m128(o)));
            _mm_stream_pd(&out->z, _mm_cvtps_pd(_mm_movehl_ps(__m128(o), __m128(o))));
#else
            *out = glm::dvec4(o[0], o[1], o[2], o[3]);
#endif
        } else {
            *out = packRgba8(o);
        }
    };
#if defined(__SSE2__)
    // `write` for four grey pixels (grey lights and background, so r = g = b), from their luminance and opacity, lane
    // by lane the same operations; a pixel of opacity 0 gets the background as `write`'s early return gives it.
    auto writeFour = [backgroundPixel, background8, backgroundGrey = float(background.r)](auto* out, const V4& l,
                                                                                         const V4& alpha) {
        const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
        const __m128 g = _mm_min_ps(_mm_max_ps(__m128(l + (splat(1.0f) - alpha) * splat(backgroundGrey)), zero), one);
        const __m128 emptyLanes = _mm_cmpeq_ps(__m128(alpha), zero);
        if constexpr (std::is_same_v<std::remove_pointer_t<decltype(out)>, glm::dvec4>) {
            const int empty = _mm_movemask_ps(emptyLanes);
            const __m128 ga01 = _mm_unpacklo_ps(g, __m128(alpha)), ga23 = _mm_unpackhi_ps(g, __m128(alpha));
            auto store = [&](int k, __m128 ga) {  // ga: (grey, alpha) of pixel k in its low half
                if (empty >> k & 1) return streamStore(out + k, backgroundPixel);
                _mm_stream_pd(&out[k].x, _mm_cvtps_pd(_mm_shuffle_ps(ga, ga, _MM_SHUFFLE(0, 0, 0, 0))));
                _mm_stream_pd(&out[k].z, _mm_cvtps_pd(ga));
            };
            store(0, ga01);
            store(1, _mm_movehl_ps(ga01, ga01));
            store(2, ga23);
            store(3, _mm_movehl_ps(ga23, ga23));
        } else {
            // Times 255 and rounded, then saturated to 16 and 8 bits, as packRgba8: the bytes r0..r3 g0..g3 b0..b3
            // a0..a3, interleaved into four pixels r g b a.
            const __m128 scale = _mm_set1_ps(255.0f);
            const __m128i gi = _mm_cvtps_epi32(_mm_mul_ps(g, scale));
            const __m128i ai = _mm_cvtps_epi32(_mm_mul_ps(__m128(alpha), scale));
            const __m128i planes = _mm_packus_epi16(_mm_packs_epi32(gi, gi), _mm_packs_epi32(gi, ai));
            const __m128i rb = _mm_unpacklo_epi8(planes, _mm_srli_si128(planes, 8));  // r0 b0 r1 b1 .. g0 a0 ..
            const __m128i pixels = _mm_unpacklo_epi8(rb, _mm_srli_si128(rb, 8));
            const __m128i empty = _mm_castps_si128(emptyLanes);
            _mm_storeu_si128(reinterpret_cast<__m128i*>(out),
                             _mm_or_si128(_mm_and_si128(empty, _mm_set1_epi32(static_cast<int>(background8))),
                                          _mm_andnot_si128(empty, pixels)));
        }
    };
#endif
    // Separable warps. Where a row of the final image runs along an intermediate row (w constant along x: dx.y = 0)
    // or column (u constant: dx.x = 0, the head-on view of a volume stored head to foot), all its pixels read the same
    // pair of intermediate rows (or columns) at the same weight. The pair is lerped once per intermediate pixel the
    // row reaches, into the worker's `line`, and each final pixel does one lerp along it instead of three, and finds
    // its footprint from one coordinate. The result differs from the general footprint's by float rounding only.
    const glm::dvec3 dx = f.intermediateFromImage[0];
    const bool alongRows = !f.perspective && dx.y == 0.0;
    const bool alongColumns = !f.perspective && !alongRows && dx.x == 0.0;
    const bool separable = alongRows || alongColumns;
    const std::ptrdiff_t rowStride = intermediate.stride;
    // The warp from intermediate pixels P (a P{} picks them); each filtered pixel is written as colour.
    auto warpFrom = [&](auto pixelType) {
        using P = decltype(pixelType);
        // The bilinear footprint of intermediate pixel (u0, w0) at (fu, fw).
        const P* const origin = intermediate.row<P>(0);  // intermediate pixel (0, 0)
        // Parallel projections: the footprint kWarpPrefetchDistance pixels on is asked for, as an offset from this
        // one's: the rounded step along the row, in whole rows and pixels. It may miss the true footprint by a pixel or
        // a row (the pair of rows still covers it in the latter case), which costs a hint, not a result; and it may
        // fall outside the image, which a prefetch allows.
        const glm::dvec3 step = f.intermediateFromImage[0] * double(kWarpPrefetchDistance);
        const std::ptrdiff_t aheadBytes =
            (std::ptrdiff_t(std::lround(step.y)) * rowStride + std::ptrdiff_t(std::lround(step.x))) *
            std::ptrdiff_t(sizeof(P));
        const bool prefetch = !f.perspective;
        auto pixel = [origin, rowStride, write, aheadBytes, prefetch](int u0, int w0, float fu, float fw, auto* out) {
            const P* r0 = origin + w0 * rowStride + u0;
            const P* r1 = r0 + rowStride;
            if (prefetch) prefetchFootprintAhead(r0, aheadBytes, rowStride * std::ptrdiff_t(sizeof(P)));
#if defined(__SSE2__)
            if constexpr (std::is_same_v<P, V2>) {
                // Both rows' lerps along u in one register: (r0[0], r1[0]) to (r0[1], r1[1]) gives (top, bottom).
                const __m128 x0 = __m128(loadGreyPair(r0)), x1 = __m128(loadGreyPair(r1));
                const V4 left(_mm_movelh_ps(x0, x1)), right(_mm_movehl_ps(x1, x0));
                const V4 rows = left + splat(fu) * (right - left);  // (top, bottom)
                const V4 bottom(_mm_movehl_ps(__m128(rows), __m128(rows)));
                const __m128 p = __m128(rows + splat(fw) * (bottom - rows));  // (L, alpha) in the low half
                write(V4(_mm_shuffle_ps(p, p, _MM_SHUFFLE(1, 0, 0, 0))), out);
                return;
            }
#endif
            const P top = r0[0] + splatTo<P>(fu) * (r0[1] - r0[0]);
            const P bottom = r1[0] + splatTo<P>(fu) * (r1[1] - r1[0]);
            write(asColour(top + splatTo<P>(fw) * (bottom - top)), out);
        };
        std::vector<std::vector<P>> lines(separable ? threads : 0);
        // A row's visible run written whole: separably, or, for grey pixels elsewhere, four pixels at a time
        // (warpGreyRun); false leaves it to the per-pixel path.
        auto span = [&](int worker, int begin, int end, const glm::dvec3& h0, const FixedPointRow& r, auto* out) {
            if (!separable) {
#if defined(__SSE2__)
                if constexpr (std::is_same_v<P, V2>) {
                    if (!options_.warpFourPixels) return false;
                    warpGreyRun(r, end - begin, origin, rowStride, aheadBytes, out + begin, writeFour, pixel);
                    return true;
                }
#endif
                return false;
            }
            if (begin >= end) return true;
            // n: the coordinate along the line (u along rows, w along columns); m: the constant one.
            const double n0 = alongRows ? h0.x : h0.y, dn = alongRows ? dx.x : dx.y, m = alongRows ? h0.y : h0.x;
            const int m0 = floorToInt(m);
            const P fm = splatTo<P>(static_cast<float>(m - m0));
            const int first = floorToInt(n0 + double(begin) * dn), last = floorToInt(n0 + double(end - 1) * dn);
            const int lo = std::min(first, last), hi = std::max(first, last) + 1;  // the line's reach, in [-1, size]
            std::vector<P>& line = lines[worker];
            line.resize(std::size_t(alongRows ? c.width : c.height) + 2);
            P* t = line.data() + 1;  // t[n], n in [-1, size]
            if (alongRows) {
                const P* r0 = intermediate.row<P>(m0);
                const P* r1 = intermediate.row<P>(m0 + 1);
                for (int n = lo; n <= hi; ++n) t[n] = r0[n] + fm * (r1[n] - r0[n]);
            } else {
                const P* p = intermediate.row<P>(lo) + m0;
                for (int n = lo; n <= hi; ++n, p += rowStride) t[n] = p[0] + fm * (p[1] - p[0]);
            }
            for (int x = begin; x < end; ++x) {
                const double n = n0 + double(x) * dn;
                const int i = floorToInt(n);
                write(asColour(t[i] + splatTo<P>(static_cast<float>(n - i)) * (t[i + 1] - t[i])), out + x);
            }
            return true;
        };
        if constexpr (std::is_same_v<Target, Image>)
            return warpToImage(f, threads, settings, image, backgroundPixel, occupied, pixel, span);
        else
            return warpRows(f, threads, settings, image.pixels.data(), background8, occupied, pixel, span);
    };
    const std::uint64_t warped = greyIntermediate ? warpFrom(V2{}) : warpFrom(V4{});
    stats.addStage("warp", millisecondsSince(start));
    stats.extra["warped_pixels"] = double(warped);

    stats.raysCast += std::uint64_t(c.width) * c.height;
    stats.samplesTaken += total.taken;
    stats.samplesSkipped += total.transparent + total.occluded;
    stats.extra["skipped_transparent"] = double(total.transparent);
    stats.extra["skipped_occluded"] = double(total.occluded);
    stats.extra["principal_axis"] = f.principalAxis;
    stats.extra["shear_i"] = f.shearCoefficients.x;
    stats.extra["shear_j"] = f.shearCoefficients.y;
    stats.extra["intermediate_width"] = c.width;
    stats.extra["intermediate_height"] = c.height;
    stats.extra["rle_voxels"] = double(rle.storedVoxels());
    stats.extra["rle_runs"] = double(rle.runCount());
    stats.extra["nontransparent_voxels"] = double(classified_.nonTransparentVoxels());
    stats.extra["grey_intermediate"] = greyIntermediate ? 1.0 : 0.0;
    stats.extra["threads"] = threads;
    stats.extra["avx2_kernels"] = useAvx2 ? 1.0 : 0.0;
}

// Mip, MinIp and Average (value_projection.h): the slices' values reduced per intermediate pixel, warped, and the
// reduced value classified per final pixel at zero gradient, premultiplied and over the background, as the reference
// does. At the box's edge the warp's footprint is partly uncovered: the value is the mean over the covered corners
// and the classified opacity is scaled by the covered fraction (the same edge the composite warp draws).
void ShearWarpRenderer::renderReduction(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                        int threads, RenderStats& stats, Image& image) {
    const Volume& volume = scene.volume();
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    factorization_ = factorizeView(camera, volume.geometry(), settings.width, settings.height, boxMin, boxMax,
                                   scanlineRule(options_));
    const ShearWarpFactorization& f = factorization_;
    auto start = std::chrono::steady_clock::now();
    ValueSlices& values = values_[copyFor(f)];
    if (!values.valid(&volume)) {
        values.build(volume, f.axes, threads);
        stats.addStage("resample", millisecondsSince(start));  // the permuted copy, once per volume and axis
    }

    start = std::chrono::steady_clock::now();
    auto permute = [&](const glm::dvec3& v) { return glm::dvec3(v[f.axes.x], v[f.axes.y], v[f.axes.z]); };
    ReducedImage& reduced = *reduced_;
    const std::uint64_t samples =
        reduceSlices(f, values, settings.mode, permute(boxMin), permute(boxMax), threads, reduced);
    stats.addStage("reduce", millisecondsSince(start));

    start = std::chrono::steady_clock::now();
    const glm::dvec3 background = scene.background;
    const glm::dvec4 missed(background, 0.0);
    const TfTable& table = scene.tfTable();
    const std::size_t stride = std::size_t(reduced.stride);
    warpToImage(f, threads, settings, image, missed, wholeIntermediate(f),
                [&](int u0, int w0, float fu, float fw, glm::dvec4* out) {
        const std::size_t e = std::size_t(w0 + 1) * stride + std::size_t(u0 + 1);
        const std::size_t corner[4] = {e, e + 1, e + stride, e + stride + 1};
        const double weight[4] = {(1.0 - fu) * (1.0 - fw), double(fu) * (1.0 - fw), (1.0 - fu) * double(fw),
                                  double(fu) * fw};
        double covered = 0.0, value = 0.0;
        int corners = 0;
        for (int n = 0; n < 4; ++n)
            if (reduced.coverage[corner[n]] > 0.0f) {
                covered += weight[n];
                value += weight[n] * reduced.value[corner[n]];
                ++corners;
            }
        if (!(covered > 0.0)) {
            streamStore(out, missed);
            return;
        }
        if (corners == 4) {  // inside: full coverage, and the lerp form (equal corners give exactly their value)
            const float* v = reduced.value.data();
            const double top = v[e] + fu * (double(v[e + 1]) - v[e]);
            const double bottom = v[e + stride] + fu * (double(v[e + stride + 1]) - v[e + stride]);
            value = top + fw * (bottom - top);
            covered = 1.0;
        } else {
            value /= covered;
        }
        const glm::dvec4 classified = table.lookup(value, 0.0);
        FrontToBack accumulated;
        accumulated.add(premultiply(glm::dvec3(classified), classified.a * covered));
        streamStore(out, glm::dvec4(accumulated.over(background), accumulated.alpha));
    });
    stats.addStage("warp", millisecondsSince(start));

    stats.raysCast += std::uint64_t(reduced.width) * reduced.height;
    stats.samplesTaken += samples;
    stats.extra["principal_axis"] = f.principalAxis;
    stats.extra["shear_i"] = f.shearCoefficients.x;
    stats.extra["shear_j"] = f.shearCoefficients.y;
    stats.extra["intermediate_width"] = reduced.width;
    stats.extra["intermediate_height"] = reduced.height;
    stats.extra["threads"] = threads;
}

}  // namespace volscope
