// The warp of the shear-warp renderer (Lacroute & Levoy 1994, section 3): the final image resampled from the
// intermediate one through M_warp, with a bilinear filter over the scene's background. warpRows visits the final
// rows; the pixel and span hooks its callers pass filter one pixel or a whole run of a row. Internal to the renderer.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>
#include <utility>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/image.h"
#include "render/renderer.h"
#include "render/shearwarp/composite.h"
#include "render/shearwarp/parallel.h"

namespace volscope::shearwarp {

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

// A filtered footprint p over the background into the target: FrontToBack::over (colour + (1 - alpha) background,
// clamped to [0, 1], p's alpha) in float, on the four channels at once (the intermediate image is float already, and
// this is the warp's per-pixel cost); the background pixel where p is empty. Its callers hold it by value, and warpRows
// copies them into each row: the target's 32-bit stores could otherwise alias what it reads through a reference, and
// the compiler reloaded that at every pixel.
struct PixelWriter {
    glm::dvec4 backgroundPixel;
    V4 background4;
    std::uint32_t background8;

    explicit PixelWriter(const glm::dvec3& background)
        : backgroundPixel(background, 0.0),
          background4{float(background.r), float(background.g), float(background.b), 0.0f},
          background8(packRgba8(backgroundPixel)) {}

    template <class Out>
    void operator()(const V4& p, Out* out) const {
        constexpr bool kDouble = std::is_same_v<Out, glm::dvec4>;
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
    }
};

#if defined(__SSE2__)
// PixelWriter for four grey pixels (grey lights and background, so r = g = b), from their luminance and opacity, lane
// by lane the same operations; a pixel of opacity 0 gets the background as PixelWriter's early return gives it.
struct GreyFourPixelWriter {
    glm::dvec4 backgroundPixel;
    std::uint32_t background8;
    float backgroundGrey;

    explicit GreyFourPixelWriter(const PixelWriter& one)
        : backgroundPixel(one.backgroundPixel),
          background8(one.background8),
          backgroundGrey(float(one.backgroundPixel.r)) {}

    template <class Out>
    void operator()(Out* out, const V4& l, const V4& alpha) const {
        const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
        const __m128 g = _mm_min_ps(_mm_max_ps(__m128(l + (splat(1.0f) - alpha) * splat(backgroundGrey)), zero), one);
        const __m128 emptyLanes = _mm_cmpeq_ps(__m128(alpha), zero);
        if constexpr (std::is_same_v<Out, glm::dvec4>) {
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
    }
};
#endif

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
// double position costs a multiply, two floors and four conversions (docs/BENCHMARKS.md, "Shear-warp tuning
// decisions": FixedPointRow).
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
// stride prefetchers do not follow; 8 pixels ahead hid most of that latency, 4 and 16 a little less
// (docs/BENCHMARKS.md, "Shear-warp tuning decisions": kWarpPrefetchDistance).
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
// bit what the per-pixel path of warpIntermediate gives, one pixel at a time (which also takes the last n mod 4). The
// four footprints' luminances and opacities are transposed into one register each, so that the filter works on four
// pixels an instruction, where the per-pixel path spends a register on one pixel's two channels. emit(out, l, alpha)
// writes the four pixels from their filtered luminance and opacity.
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

}  // namespace volscope::shearwarp
