// The fast compositing kernels of the shear-warp renderer (Lacroute & Levoy 1994, section 4), for parallel
// projections: each voxel scanline shaded and interpolated along i once per slice and reused by the two intermediate
// rows that read it, rows on voxel scanlines shaded and composited in one pass, four pixels at a time, and grey scenes
// in luminance and opacity only. Each gives the image of the readable path's operations (compositeSample, and
// ../composite_per_sample.inl), bit for bit where the tests say so.
//
// Included by each kernel set (composite_sse2.cpp, composite_avx2.cpp) inside its namespace, after
// ../composite_per_sample.inl, whose shading and slice setup it uses. The entry is compositeBand. No include guard,
// on purpose.

// A grey voxel (r = g = b) shaded as a grey pixel: shadeVoxel's r and alpha under grey lights, by the same operations.
template <class Table>
inline V2 shadeLuminance(const typename Table::Voxel* v, const Table& table) {
    const V4 c = premultipliedColor(v, table);
    const GreyShade e = table.shadeOf(v);
    return V2{c[0] * e.a + c[3] * e.s, c[3]};
}

// The shaded voxel as a pixel of type P (a grey pixel only under grey lights).
template <class P, class Table>
inline P shaded(const typename Table::Voxel* v, const Table& table) {
    if constexpr (std::is_same_v<P, V4>) return shadeVoxel(v, table);
    else return shadeLuminance(v, table);
}

// shadeLuminance of voxels v[0] and v[1], bit for bit, as two grey pixels in one register: both luminances and
// opacities as (r0, r1, alpha0, alpha1) times (a0, a1, s0, s1), so that one multiply and one add shade both.
template <class Table>
inline V4 shadeGreyPair(const typename Table::Voxel* v, const Table& table) {
#if defined(__SSE2__)
    const __m128i q0 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(table.colour(v)));
    const __m128i q1 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(table.colour(v + 1)));
    const __m128i q = _mm_unpacklo_epi16(q0, q1);                   // r0 r1 g0 g1 b0 b1 a0 a1, 16 bits each
    const __m128i ra = _mm_shuffle_epi32(q, _MM_SHUFFLE(3, 3, 3, 0));  // r0 r1 a0 a1 in the low 64 bits
    const __m128 c = _mm_mul_ps(_mm_cvtepi32_ps(_mm_unpacklo_epi16(ra, _mm_setzero_si128())),
                                _mm_set1_ps(kClassifiedScale));
    const __m128 e = _mm_loadh_pi(
        _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&table.shadeOf(v)))),
        reinterpret_cast<const __m64*>(&table.shadeOf(v + 1)));                // a0 s0 a1 s1
    const __m128 p = _mm_mul_ps(c, _mm_shuffle_ps(e, e, _MM_SHUFFLE(3, 1, 2, 0)));  // r0 a0, r1 a1, alpha0 s0, alpha1 s1
    const __m128 l = _mm_add_ps(p, _mm_movehl_ps(p, p));                            // L0 L1
    return V4(_mm_unpacklo_ps(l, _mm_movehl_ps(c, c)));                             // L0 alpha0 L1 alpha1
#else
    const V2 first = shadeLuminance(v, table), second = shadeLuminance(v + 1, table);
    return V4{first[0], first[1], second[0], second[1]};
#endif
}

// exactCorrectionRatio for the lanes of `ratio` that `lanes` marks (bit n: lane n), from their opacities.
__attribute__((noinline)) V4 exactCorrectionRatios(V4 ratio, V4 alpha, int lanes, double spacingRatio) {
    for (int n = 0; n < 4; ++n)
        if (lanes >> n & 1) ratio[n] = exactCorrectionRatio(alpha[n], spacingRatio);
    return ratio;
}

// --- Parallel projections: each voxel scanline shaded once per slice ------------------------------------------
//
// With a parallel projection the slice's weights are constant, so the i-interpolation of a voxel scanline does not
// depend on the intermediate row that reads it: h[u] = (1 - fi) S[p0(u)] + fi S[p0(u) + 1], S the shaded voxels
// (zero where transparent). Every voxel scanline feeds two intermediate rows (as the lower scanline of one and the
// upper of the next), so a band shades and i-interpolates each scanline once into h, and a row's sample is then
// (1 - fj) hA[u] + fj hB[u]: one shading per voxel instead of four per sample, and no run cursors in the pixel loop.
// h is zero outside its spans (the pixels a non-transparent run reaches), so the pixel loop runs over the union of
// the two scanlines' reach without asking which of them covers a pixel.

// Spans of pixels [begin, end), increasing and disjoint, touching ones merged; storage for `capacity` of them is
// allocated once (a row of width n has at most (n + 1) / 2 spans), so appending is two stores.
struct Spans {
    std::vector<std::pair<int, int>> items;
    int count = 0;
    void reserve(int capacity) { items.resize(std::size_t(std::max(capacity, 1))); }
    void clear() { count = 0; }
    bool empty() const { return count == 0; }
    void append(int b, int e) {
        if (count > 0 && items[count - 1].second == b) items[count - 1].second = e;
        else items[count++] = {b, e};
    }
    const std::pair<int, int>* begin() const { return items.data(); }
    const std::pair<int, int>* end() const { return items.data() + count; }
    const std::pair<int, int>& operator[](int n) const { return items[n]; }
};

// A voxel scanline of one slice, shaded and interpolated along i, per intermediate pixel (of type P).
template <class P>
struct ShadedScanline {
    int scanline = -1;  // padded scanline index in the slice; -1: none
    std::vector<P> h;   // per pixel u of the intermediate row, and its right border pixel; zero outside `spans`
    Spans spans;        // where h was written: `reach` less the pixels opaque in every row that reads it
    Spans reach;        // the pixels a non-transparent voxel of the scanline reaches

    void reset(int width) {
        scanline = -1;
        h.assign(std::size_t(width) + 1, splatTo<P>(0.0f));  // and the border pixel u = width, always zero
        spans.reserve((width + 1) / 2 + 1);
        reach.reserve((width + 1) / 2 + 1);
        spans.clear();
        reach.clear();
    }
};

// Calls f(begin, end) for each span of the union of a and b (b may be null), in order.
template <class F>
__attribute__((always_inline)) inline void forEachUnionSpan(const Spans& a, const Spans* b, F&& f) {
    if (!b || b->empty()) {
        for (const auto& [begin, end] : a) f(begin, end);
        return;
    }
    int ia = 0, ib = 0;
    const int na = a.count, nb = b->count;
    while (ia < na || ib < nb) {
        // Start with the earlier span and absorb whatever overlaps or touches it.
        int begin, end;
        if (ib >= nb || (ia < na && a[ia].first <= (*b)[ib].first)) {
            begin = a[ia].first;
            end = a[ia++].second;
        } else {
            begin = (*b)[ib].first;
            end = (*b)[ib++].second;
        }
        for (;;) {
            if (ia < na && a[ia].first <= end) end = std::max(end, a[ia++].second);
            else if (ib < nb && (*b)[ib].first <= end) end = std::max(end, (*b)[ib++].second);
            else break;
        }
        f(begin, end);
    }
}

struct ParallelSlice {
    const RleSlice* rle = nullptr;
    int c = 0;            // p0(u) = u + c, the padded position of the voxel left of pixel u
    float fi = 0.0f;      // constant i weight
    int uBegin = 0, uEnd = 0;  // pixels of the slice that the box covers, [uBegin, uEnd)
    bool clipped = false;      // a row's: [uBegin, uEnd) narrowed by the clip planes (clipRowToHalfSpaces)
};

// Calls f(start, end, v, ua, ue) for each non-transparent run [start, end) of padded scanline `scanline` of the slice
// that reaches a pixel of the box: [ua, ue) are the pixels with p0 or p0 + 1 in the run (with fi = 0 the pixel left
// of a run sees only its zero weight, and is left out), and v[p] is the voxel at padded position p.
template <class Voxel, class F>
inline void forEachReachingRun(const ParallelSlice& s, int scanline, F&& f) {
    const RleSlice& slice = *s.rle;
    const RleScanline& line = slice.scanlines[scanline];
    const std::uint32_t* run = line.runs;
    const std::uint32_t* runEnd = line.runs + line.runCount;
    const Voxel* voxels = line.voxelsOf<Voxel>();
    const int lead = s.fi == 0.0f ? 0 : 1;
    int p = static_cast<int>(*run++);  // the first (transparent) run
    for (; run < runEnd; run += 2) {
        const int start = p, end = p + static_cast<int>(*run);
        p = end + (run + 1 < runEnd ? static_cast<int>(run[1]) : 0);
        const Voxel* v = voxels - start;
        voxels += end - start;
        const int ua = std::max(start - s.c - lead, s.uBegin), ue = std::min(end - s.c, s.uEnd);
        if (ua < ue) f(start, end, v, ua, ue);
    }
}

// Shades voxel scanline `scanline` of the slice into `out`, where a pixel is not opaque in one of the rows that will
// read it (their opaque-pixel links: `readers`, one or two; opacity only grows, so what is skipped now is never read).
template <class Table, class P>
void shadeScanline(const ParallelSlice& s, int scanline, const Table table, std::int32_t* const (&readers)[2],
                   ShadedScanline<P>& out) {
    using Voxel = typename Table::Voxel;
    for (const auto& [b, e] : out.spans) std::fill(out.h.begin() + b, out.h.begin() + e, splatTo<P>(0.0f));
    out.spans.clear();
    out.reach.clear();
    out.scanline = scanline;
    const P w0 = splatTo<P>(1.0f - s.fi), w1 = splatTo<P>(s.fi);
    // Locals, not s's fields: those are loaded again after every store to h (grey pixels are stored by memcpy, which
    // may alias them).
    const int shift = s.c;
    const bool onVoxels = s.fi == 0.0f;
    std::int32_t* const linksA = readers[0];
    std::int32_t* const linksB = readers[1];
    auto nextVisible = [&](int u) {  // the second row's links only when the first row's hide u
        const int a = skipOpaque(linksA, u);
        return linksB && a != u ? std::min(a, skipOpaque(linksB, u)) : a;
    };
    P* h = out.h.data();
    forEachReachingRun<Voxel>(s, scanline, [&](int start, int end, const Voxel* v, int ua, int ue) {
        out.reach.append(ua, ue);
        // From the first pixel a reader sees to the run's end: checking each pixel's links costs more than shading
        // the few voxels behind opaque pixels in both rows that are left among them.
        int u = nextVisible(ua);
        if (u >= ue) return;
        const int first = u;
        if (onVoxels) {  // h[u] = S[p0(u)], exactly what the interpolation gives
            if constexpr (std::is_same_v<P, V2>)
                for (; u + 1 < ue; u += 2) storeGreyPair(h + u, shadeGreyPair(v + u + shift, table));
            for (; u < ue; ++u) h[u] = shaded<P>(v + u + shift, table);
        } else {
            // The pixel right of the run's last voxel (p0 + 1 = end) takes w0 S[p0] + w1 0, when the box has it.
            const int inside = std::min(ue, end - shift - 1);
            P left = u + shift >= start ? shaded<P>(v + u + shift, table) : splatTo<P>(0.0f);
            if constexpr (std::is_same_v<P, V2>) {
                // Two pixels a step, from the voxels right of each, (S[p0 + 1], S[p0 + 2]), and the pair left of
                // them, (S[p0], S[p0 + 1]).
                const V4 w0Pair = splat(w0[0]), w1Pair = splat(w1[0]);
                for (; u + 1 < inside; u += 2) {
                    const V4 right = shadeGreyPair(v + u + shift + 1, table);
                    const V4 leftPair{left[0], left[1], right[0], right[1]};
                    storeGreyPair(h + u, w0Pair * leftPair + w1Pair * right);
                    left = V2{right[2], right[3]};
                }
            }
            for (; u < inside; ++u) {
                const P next = shaded<P>(v + u + shift + 1, table);
                h[u] = w0 * left + w1 * next;
                left = next;
            }
            if (u < ue) h[u++] = w0 * left + w1 * splatTo<P>(0.0f);
        }
        out.spans.append(first, u);
    });
}

// Composites parallel-projection samples into one intermediate row of pixels P (front to back, opacity corrected for
// the slice spacing) and marks pixels opaque when they become so. A local copy of what it reads, so that the compiler
// keeps it in registers across the row's stores.
// kExactNearOpaque: FrameContext::exactNearOpaque, as a template argument, so that the other frames, nearly all, do not
// pay for the test (docs/BENCHMARKS.md, "Shear-warp tuning decisions": kExactNearOpaque).
template <class P, bool kExactNearOpaque>
struct RowCompositor {
    P* row;
    std::int32_t* links;
    const float* alphaCorrection;
    double spacingRatio;
    float opaqueAlpha;

    RowCompositor(const FrameContext& c, P* row, std::int32_t* links)
        : row(row),
          links(links),
          alphaCorrection(c.alphaCorrection),
          spacingRatio(c.spacingRatio),
          opaqueAlpha(c.opaqueAlpha) {}
    RowCompositor(P* row, std::int32_t* links, const float* alphaCorrection, double spacingRatio, float opaqueAlpha)
        : row(row),
          links(links),
          alphaCorrection(alphaCorrection),
          spacingRatio(spacingRatio),
          opaqueAlpha(opaqueAlpha) {}
    // A sample of zero opacity is zero in every channel (premultiplied colour): adding it leaves the pixel as it is,
    // so it needs no branch of its own (a branch on the sample, which mispredicts late).
    void operator()(int u, const P& sample) const {
        const float alpha = alphaOf(sample);
        const float ratio = kExactNearOpaque ? nearOpaqueCorrectionRatio(alphaCorrection, spacingRatio, alpha)
                                             : tableCorrectionRatio(alphaCorrection, alpha);
        P& pixel = row[u];
        compositeSample(pixel, sample, ratio);
        links[u] = alphaOf(pixel) >= opaqueAlpha;  // 0 until now: u is not opaque
    }
    // Pixels u..u + 3, none of them opaque: the same arithmetic as four calls above, bit for bit, with the opacity's
    // part (the correction, the transmittance, the opaque test) four pixels wide. Always inlined: GCC 12 otherwise
    // judges it big enough to call (docs/BENCHMARKS.md, "Shear-warp tuning decisions": compositeFourPixels).
    // kMasked: only the pixels of `visible` (bit n: u + n) are composited, the others left as they are (opaque ones).
    // Colour pixels: the four samples.
    template <bool kMasked = false>
    __attribute__((always_inline)) void four(int u, const V4 (&sample)[4], int visible = 0xF) const {
#if defined(__SSE2__)
        V4* pixel = row + u;
        const V4 alpha{sample[0][3], sample[1][3], sample[2][3], sample[3][3]};
        const V4 pixelAlpha{pixel[0][3], pixel[1][3], pixel[2][3], pixel[3][3]};
        const V4 t = transmittedRatio<kMasked>(alpha, pixelAlpha, visible);
        for (int n = 0; n < 4; ++n) pixel[n] += splat(t[n]) * sample[n];
        markOpaque(u, alpha, pixelAlpha, t, visible);
#else
        for (int n = 0; n < 4; ++n)
            if (visible >> n & 1) (*this)(u + n, sample[n]);
#endif
    }
    // Grey pixels: the samples of pixels u, u + 1 and of u + 2, u + 3 as two pairs (L, alpha, L, alpha).
    template <bool kMasked = false>
    __attribute__((always_inline)) void four(int u, const V4& samples01, const V4& samples23,
                                             int visible = 0xF) const {
#if defined(__SSE2__)
        V2* pixel = row + u;
        const V4 pixels01 = loadGreyPair(pixel), pixels23 = loadGreyPair(pixel + 2);
        const V4 alpha(_mm_shuffle_ps(__m128(samples01), __m128(samples23), _MM_SHUFFLE(3, 1, 3, 1)));
        const V4 pixelAlpha(_mm_shuffle_ps(__m128(pixels01), __m128(pixels23), _MM_SHUFFLE(3, 1, 3, 1)));
        const V4 t = transmittedRatio<kMasked>(alpha, pixelAlpha, visible);
        storeGreyPair(pixel, pixels01 + V4(_mm_unpacklo_ps(__m128(t), __m128(t))) * samples01);
        storeGreyPair(pixel + 2, pixels23 + V4(_mm_unpackhi_ps(__m128(t), __m128(t))) * samples23);
        markOpaque(u, alpha, pixelAlpha, t, visible);
#else
        const V2 samples[4] = {V2{samples01[0], samples01[1]}, V2{samples01[2], samples01[3]},
                               V2{samples23[0], samples23[1]}, V2{samples23[2], samples23[3]}};
        for (int n = 0; n < 4; ++n)
            if (visible >> n & 1) (*this)(u + n, samples[n]);
#endif
    }

#if defined(__SSE2__)
    // (1 - the pixels' opacity) times the correction ratio of the samples' opacity: what each sample is weighted by.
    // kMasked: lanes not in `visible` (opaque pixels) take 0, so that adding 0 times their sample leaves them as they
    // are (unmasked calls, about a volume axis, skip the masking).
    template <bool kMasked>
    __attribute__((always_inline)) V4 transmittedRatio(const V4& alpha, const V4& pixelAlpha, int visible) const {
        const V4 x = alpha * splat(float(kAlphaEntries));
        // min(int(x), last) as int(min(x, last)): the same for x >= 0 (a NaN would take the last entry)
        const __m128i e = _mm_cvttps_epi32(_mm_min_ps(__m128(x), _mm_set1_ps(float(kAlphaEntries - 1))));
        alignas(16) std::int32_t entry[4];
        _mm_store_si128(reinterpret_cast<__m128i*>(entry), e);
        // (value, slope) pairs, two floats each: transposed into the four values and the four slopes
        auto pair = [&](int n) {
            return _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(alphaCorrection + 2 * entry[n])));
        };
        const __m128 p01 = _mm_unpacklo_ps(pair(0), pair(1)), p23 = _mm_unpacklo_ps(pair(2), pair(3));
        const V4 value = V4(_mm_movelh_ps(p01, p23)), slope = V4(_mm_movehl_ps(p23, p01));
        V4 ratio = value + (x - V4(_mm_cvtepi32_ps(e))) * slope;
        if constexpr (kExactNearOpaque)
            if (const int exact = _mm_movemask_ps(__m128(alpha >= splat(kExactCorrectionFrom)))) [[unlikely]]
                ratio = exactCorrectionRatios(ratio, alpha, exact, spacingRatio);
        const V4 t = (splat(1.0f) - pixelAlpha) * ratio;
        if constexpr (!kMasked) return t;
        else return V4(_mm_and_ps(__m128(t), _mm_castsi128_ps(laneMask(visible))));
    }
    // All ones in the lanes of `lanes` (bit n: lane n), zero in the others.
    static __m128i laneMask(int lanes) {
        const __m128i bit = _mm_set_epi32(8, 4, 2, 1);
        return _mm_cmpeq_epi32(_mm_and_si128(_mm_set1_epi32(lanes), bit), bit);
    }
    // Marks the pixels of `visible` whose opacity the samples brought to the threshold: their links, 0 until now, or
    // 1. One load and store of the four links, not a branch on whether any turned opaque, which mispredicts
    // (docs/BENCHMARKS.md, "Shear-warp tuning decisions": markOpaque).
    void markOpaque(int u, const V4& alpha, const V4& pixelAlpha, const V4& t, int visible) const {
        const __m128i opaque = _mm_and_si128(_mm_castps_si128(__m128(pixelAlpha + t * alpha >= splat(opaqueAlpha))),
                                             laneMask(visible));
        __m128i* l = reinterpret_cast<__m128i*>(links + u);
        _mm_storeu_si128(l, _mm_or_si128(_mm_loadu_si128(l), _mm_srli_epi32(opaque, 31)));
    }
#endif
};

// Bit n set where pixel u + n is not opaque, n = 0..3.
inline int visible4(const std::int32_t* links, int u) {
#if defined(__SSE2__)
    const __m128i l = _mm_loadu_si128(reinterpret_cast<const __m128i*>(links + u));
    return _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(l, _mm_setzero_si128())));
#else
    return (links[u] == 0) | (links[u + 1] == 0) << 1 | (links[u + 2] == 0) << 2 | (links[u + 3] == 0) << 3;
#endif
}
// Whether none of pixels u..u + 3 is opaque.
inline bool noneOpaque4(const std::int32_t* links, int u) { return visible4(links, u) == 0xF; }

// Set bits of a 4-bit mask (x86-64's baseline has no popcnt instruction).
inline int lanesIn(int mask) {
    static constexpr std::int8_t kCount[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
    return kCount[mask & 0xF];
}

// The pixels a span's last group of four took past the span's end: [base, base + 4), of which `visible` (bit n:
// base + n) were not opaque.
struct GroupCarry {
    int base = INT_MIN / 2;
    int visible = 0;
    int end() const { return base + 4; }
    // How many of [begin, end) (inside the group) the group composited.
    int taken(int begin, int end) const {
        return lanesIn(visible & ((1 << (end - base)) - 1) & ~((1 << (begin - base)) - 1));
    }
};

// Composites one row from the scanlines above and below it (weights 1 - fj and fj; b null when it is transparent or
// its weight is 0) over the union of their reach. Every pixel there that is not opaque in this row was shaded by each
// scanline that reaches it (this row reads both), and h is zero where a scanline does not reach; so the loop needs
// no other bookkeeping, and the union's size is the row's reached count.
template <bool kExactNearOpaque, class P>
inline void compositeSpans(const FrameContext& c, const ParallelSlice& s, P* row, std::int32_t* links,
                           const ShadedScanline<P>& a, const ShadedScanline<P>* b, float fj, Counters& counters) {
    // The lambdas capture by value and return what they count: a local captured by reference has its address
    // taken, and the compiler then keeps it in memory and reloads it after every store to the row that might alias it
    // (the weights and the compositor's threshold are floats, as the row is).
    const RowCompositor<P, kExactNearOpaque> compositeSample(c, row, links);
    const bool fourPixels = c.fourPixels;
    // The samples taken in [begin, end): four pixels at a time from the first one not opaque, the opaque ones among
    // them masked (their transmittance taken as 0, so that adding their samples leaves them as they are); one at a
    // time only in the row's last three pixels. sampleAt(u) is pixel u's sample; pairAt(u), for grey pixels, those of
    // u and u + 1 in one register. A span's last group may run past its end, as far as the row's right border pixel
    // (u = width): a pixel between spans is reached by neither scanline, so its sample is zero and adding it leaves
    // the pixel as it is, and the next span's pixels that the group took are composited once, with their own
    // samples; that span resumes after them (`carry`). The pixels composited are counted in the span they belong to.
    // Spans are a few pixels long, and hidden pixels break them up, so those are masked instead of taking one pixel at
    // a time wherever a group of four holds one (docs/BENCHMARKS.md, "Shear-warp tuning decisions": masked groups).
    // Clipped, a group must not take pixels past the clip, whose samples are not zero.
    const int groupEnd = s.clipped ? s.uEnd : c.width + 1;
    auto composite = [compositeSample, links, fourPixels, groupEnd](int begin, int end, GroupCarry& carry,
                                                                     auto sampleAt, auto pairAt)
        __attribute__((always_inline)) {
        std::uint64_t taken = 0;
        if (carry.end() > begin) {  // the previous span's last group took [begin, carry.end())
            if (carry.end() >= end) return std::uint64_t(carry.taken(begin, end));
            taken = carry.taken(begin, carry.end());
            begin = carry.end();
        }
        for (int u = skipOpaque(links, begin); u < end;) {
            if (fourPixels && u + 4 <= groupEnd) {
                const int visible = visible4(links, u);  // bit 0 set: u is not opaque
                if constexpr (std::is_same_v<P, V4>) {
                    const V4 samples[4] = {sampleAt(u), sampleAt(u + 1), sampleAt(u + 2), sampleAt(u + 3)};
                    compositeSample.template four<true>(u, samples, visible);
                } else {
                    compositeSample.template four<true>(u, pairAt(u), pairAt(u + 2), visible);
                }
                if (u + 4 >= end) {
                    carry = {u, visible};
                    return taken + carry.taken(u, end);
                }
                taken += lanesIn(visible);
                u = skipOpaque(links, u + 4);
            } else {
                compositeSample(u, sampleAt(u));
                ++taken;
                u = skipOpaque(links, u + 1);
            }
        }
        return taken;
    };
    const P wa = splatTo<P>(1.0f - fj), wb = splatTo<P>(fj);
    const V4 waPair = splat(1.0f - fj), wbPair = splat(fj);
    const P* const ha = a.h.data();
    std::uint64_t taken = 0;
    int reached = 0;
    GroupCarry carry;
    if (b) {
        const P* const hb = b->h.data();
        auto sampleAt = [wa, wb, ha, hb](int u) { return wa * ha[u] + wb * hb[u]; };
        // [=]: the grey path reads the four, the colour path none (an explicit list is unused there).
        auto pairAt = [=](int u) {
            if constexpr (std::is_same_v<P, V2>) return waPair * loadGreyPair(ha + u) + wbPair * loadGreyPair(hb + u);
            else return V4{};  // colour pixels composite four samples of sampleAt
        };
        forEachUnionSpan(a.reach, &b->reach,
                         [&taken, &reached, &carry, composite, sampleAt, pairAt, clipped = s.clipped,
                          clipBegin = s.uBegin, clipEnd = s.uEnd](int begin, int end) {
                             if (clipped) {
                                 begin = std::max(begin, clipBegin);
                                 end = std::min(end, clipEnd);
                                 if (begin >= end) return;
                             }
                             reached += end - begin;
                             taken += composite(begin, end, carry, sampleAt, pairAt);
                         });
    } else {
        auto sampleAt = [wa, ha](int u) { return wa * ha[u]; };
        auto pairAt = [=](int u) {
            if constexpr (std::is_same_v<P, V2>) return waPair * loadGreyPair(ha + u);
            else return V4{};
        };
        for (auto [begin, end] : a.reach) {
            if (s.clipped) {
                begin = std::max(begin, s.uBegin);
                end = std::min(end, s.uEnd);
                if (begin >= end) continue;
            }
            reached += end - begin;
            taken += composite(begin, end, carry, sampleAt, pairAt);
        }
    }
    counters.addRow(taken, reached, s.uEnd - s.uBegin);
}

// Slices whose rows fall on voxel scanlines (fj = 0: parallel views about a volume axis, such as head-on and 45
// degrees about the vertical) read one scanline a row, and no other row reads it: shading it into a buffer to share
// would be wasted. Such a row is shaded and composited in one pass over the scanline's non-transparent runs and the
// row's non-opaque pixels, as VolPack does, carrying the right voxel's shading to the next pixel. The sample is the
// one compositeSpans would take (w0 S[p0] + w1 S[p0 + 1], zero outside the runs), bit for bit. Where four pixels in a
// row are not opaque and their voxels are inside the run, they are composited together (RowCompositor::four), and
// grey voxels are shaded in pairs.
template <bool kExactNearOpaque, class Table, class P>
void compositeScanline(const FrameContext& c, const ParallelSlice& s, int scanline, const Table table, P* row,
                       std::int32_t* links, Counters& counters) {
    using Voxel = typename Table::Voxel;
    constexpr bool kGrey = std::is_same_v<P, V2>;
    const P w0 = splatTo<P>(1.0f - s.fi), w1 = splatTo<P>(s.fi);
    const V4 w0Pair = splat(1.0f - s.fi), w1Pair = splat(s.fi);
    const RowCompositor<P, kExactNearOpaque> compositeSample(c, row, links);
    const bool fourPixels = c.fourPixels;
    const int shift = s.c;
    std::uint64_t taken = 0;
    int reached = 0;
    forEachReachingRun<Voxel>(s, scanline, [&](int start, int end, const Voxel* v, int ua, int ue) {
        reached += ue - ua;
        // Four pixels whose voxels, S[p0] to S[p0 + 4] (to S[p0 + 3] with fi = 0), are all in the run, none opaque.
        auto four = [&](int u, int last) { return fourPixels && u + 4 <= ue && last < end && noneOpaque4(links, u); };
        if (s.fi == 0.0f) {
            for (int u = skipOpaque(links, ua); u < ue;) {
                const int p0 = u + shift;
                if (four(u, p0 + 3)) {
                    if constexpr (kGrey) {
                        compositeSample.four(u, shadeGreyPair(v + p0, table), shadeGreyPair(v + p0 + 2, table));
                    } else {
                        const V4 samples[4] = {shaded<P>(v + p0, table), shaded<P>(v + p0 + 1, table),
                                               shaded<P>(v + p0 + 2, table), shaded<P>(v + p0 + 3, table)};
                        compositeSample.four(u, samples);
                    }
                    taken += 4;
                    u = skipOpaque(links, u + 4);
                } else {
                    compositeSample(u, shaded<P>(v + p0, table));
                    ++taken;
                    u = skipOpaque(links, u + 1);
                }
            }
            return;
        }
        int carried = INT_MIN;  // the pixel whose right voxel `right` holds
        P right = splatTo<P>(0.0f);
        for (int u = skipOpaque(links, ua); u < ue;) {
            const int p0 = u + shift;
            const P left = u == carried + 1 ? right : p0 >= start ? shaded<P>(v + p0, table) : splatTo<P>(0.0f);
            if (four(u, p0 + 4)) {
                if constexpr (kGrey) {
                    // (S[p0 + 1], S[p0 + 2]) and (S[p0 + 3], S[p0 + 4]), and the pairs left of them
                    const V4 right12 = shadeGreyPair(v + p0 + 1, table), right34 = shadeGreyPair(v + p0 + 3, table);
                    const V4 left01{left[0], left[1], right12[0], right12[1]};
                    const V4 left23{right12[2], right12[3], right34[0], right34[1]};
                    compositeSample.four(u, w0Pair * left01 + w1Pair * right12, w0Pair * left23 + w1Pair * right34);
                    right = V2{right34[2], right34[3]};
                } else {
                    const P s1 = shaded<P>(v + p0 + 1, table), s2 = shaded<P>(v + p0 + 2, table),
                            s3 = shaded<P>(v + p0 + 3, table);
                    right = shaded<P>(v + p0 + 4, table);
                    const V4 samples[4] = {w0 * left + w1 * s1, w0 * s1 + w1 * s2, w0 * s2 + w1 * s3,
                                           w0 * s3 + w1 * right};
                    compositeSample.four(u, samples);
                }
                carried = u + 3;
                taken += 4;
                u = skipOpaque(links, u + 4);
            } else {
                right = p0 + 1 < end ? shaded<P>(v + p0 + 1, table) : splatTo<P>(0.0f);
                carried = u;
                ++taken;
                compositeSample(u, w0 * left + w1 * right);
                u = skipOpaque(links, u + 1);
            }
        }
    });
    counters.addRow(taken, reached, s.uEnd - s.uBegin);
}

// Composites slice k into rows [w0, w1) of the intermediate image (parallel projections). `scratch` holds two
// scanlines, reused from row to row: row w's lower scanline is row w + 1's upper one.
template <class Table, class P, bool kExactNearOpaque>
void compositeBandParallel(const FrameContext& c, int k, Intermediate& image, int w0, int w1,
                           ShadedScanline<P> (&scratch)[2], Counters& counters) {
    const ShearWarpFactorization& f = *c.f;
    const SliceSetup setup = setupSlice(c, k);
    if (setup.uFirst > setup.uLast) return;
    ParallelSlice s;
    s.rle = setup.rle;
    s.c = setup.iShift + 1;
    s.fi = setup.fi;
    s.uBegin = setup.uFirst;
    s.uEnd = setup.uLast + 1;
    const Table table{static_cast<const typename Table::Shade*>(c.shade), c.colours};
    const RleSlice& slice = *s.rle;
    const int nj = f.dims.y;
    auto links = [&](int w) { return image.links.data() + std::size_t(w) * (c.width + 1); };
    auto rowInBox = [&](int w) {
        const double j = w - setup.offset.y;
        return j >= c.boxMin.y && j <= c.boxMax.y;
    };
    scratch[0].scanline = scratch[1].scanline = -1;  // their spans are still to be cleared
    // The scanline `index`, shaded now unless its scratch buffer holds it. A row reads two consecutive scanlines, so
    // buffer index & 1 never holds the other one a row needs, and no branch that often mispredicts searches both.
    auto scanline = [&](int index, std::int32_t* const (&readers)[2]) -> const ShadedScanline<P>& {
        ShadedScanline<P>& x = scratch[index & 1];
        if (x.scanline != index) shadeScanline(s, index, table, readers, x);
        return x;
    };
    auto transparent = [&](int index) { return slice.scanlines[index].runCount == 1; };
    // Only rows whose scanlines (j0 + 1 and j0 + 2) can reach the slice's occupied ones are visited; the other rows
    // in the box are transparent, and counted as such at once. Both the box test and j0 are monotone in w, so the
    // rows in the box and the rows to visit are intervals, found by bisection.
    auto firstRow = [](int lo, int hi, auto&& pred) {  // the first w in [lo, hi) where pred turns true, or hi
        while (lo < hi) {
            const int mid = lo + (hi - lo) / 2;
            if (pred(mid)) hi = mid;
            else lo = mid + 1;
        }
        return lo;
    };
    auto j0Of = [&](int w) { return std::clamp(floorToInt(w - setup.offset.y), -1, nj - 1); };
    const int boxBegin = firstRow(w0, w1, [&](int w) { return w - setup.offset.y >= c.boxMin.y; });
    const int boxEnd = firstRow(boxBegin, w1, [&](int w) { return !rowInBox(w); });
    const int visitBegin = firstRow(boxBegin, boxEnd, [&](int w) { return j0Of(w) + 2 >= slice.occupiedBegin; });
    const int visitEnd = firstRow(visitBegin, boxEnd, [&](int w) { return j0Of(w) + 1 >= slice.occupiedEnd; });
    counters.transparent += std::uint64_t((visitBegin - boxBegin) + (boxEnd - visitEnd)) * (s.uEnd - s.uBegin);
    // What the visited rows can reach: the pixels that see the slice's non-transparent voxels, p0 or p0 + 1 in
    // [occupiedIBegin, occupiedIEnd) (forEachReachingRun's runs all lie there).
    counters.occupied.add(visitBegin, visitEnd, std::max(slice.occupiedIBegin - s.c - 1, s.uBegin),
                         std::min(slice.occupiedIEnd - s.c, s.uEnd));
    // A borrowed copy's scanlines lie in as many slices of its owner (RleVolume::borrow), each a new stream where the
    // hardware's prefetch stops: the next row's new scanline is fetched ahead (docs/BENCHMARKS.md, "RLE copies shared
    // between principal axes"). An encoded slice's scanlines follow one another, and need no help.
    const bool scattered = c.rle->borrowed();
    for (int w = visitBegin; w < visitEnd; ++w) {
        const double j = w - setup.offset.y;
        const int j0 = std::clamp(floorToInt(j), -1, nj - 1);
        const float fj = static_cast<float>(j - j0);
        const int upper = j0 + 1, lower = j0 + 2;  // padded scanline indices
        if (scattered && lower + 1 <= nj + 1) {
            const RleScanline& next = slice.scanlines[lower + 1];
            __builtin_prefetch(next.runs);
            if (next.runCount > 1) {
                const char* v = static_cast<const char*>(next.voxels);
                for (int line = 0; line < 16; ++line) __builtin_prefetch(v + 64 * line);
            }
        }
        const bool needLower = fj != 0.0f && !transparent(lower);
        if (transparent(upper) && !needLower) {
            counters.transparent += s.uEnd - s.uBegin;
            continue;
        }
        // This row's pixels in the clip planes: scanlines are still shaded over the slice's (rows share them).
        ParallelSlice row = s;
        if (!c.halfSpaces.empty()) {
            int uFirst = s.uBegin, uLast = s.uEnd - 1;
            clipRowToHalfSpaces(c.halfSpaces, j, k, 1.0, setup.offset.x, uFirst, uLast);
            if (uFirst > uLast) {
                counters.transparent += s.uEnd - s.uBegin;
                continue;
            }
            row.uBegin = uFirst;
            row.uEnd = uLast + 1;
            row.clipped = true;
        }
        if (fj == 0.0f) {  // fj is the slice's: no row of it reads a second scanline
            compositeScanline<kExactNearOpaque>(c, row, upper, table, image.row<P>(w), links(w), counters);
            continue;
        }
        // Readers: the upper scanline is this row's last use of it (row w - 1 is done, or another band's); the lower
        // one is read again by row w + 1 when that row is in this band.
        std::int32_t* const upperReaders[2] = {links(w), nullptr};
        std::int32_t* const lowerReaders[2] = {links(w), w + 1 < boxEnd ? links(w + 1) : nullptr};
        const ShadedScanline<P>& a = scanline(upper, upperReaders);
        const ShadedScanline<P>* b = needLower ? &scanline(lower, lowerReaders) : nullptr;
        compositeSpans<kExactNearOpaque>(c, row, image.row<P>(w), links(w), a, b, fj, counters);
    }
}

// Composites every slice into rows [w0, w1) (parallel projections), in pixels P.
template <class Table, class P>
void compositeBandSlices(const FrameContext& c, Intermediate& image, int w0, int w1, Counters& counters) {
    ShadedScanline<P> scratch[2];
    scratch[0].reset(c.width);
    scratch[1].reset(c.width);
    const ShearWarpFactorization& f = *c.f;
    for (int n = 0; n < f.sliceCount; ++n)
        c.exactNearOpaque
            ? compositeBandParallel<Table, P, true>(c, f.firstSlice + n * f.sliceStep, image, w0, w1, scratch, counters)
            : compositeBandParallel<Table, P, false>(c, f.firstSlice + n * f.sliceStep, image, w0, w1, scratch,
                                                     counters);
}

// Composites every slice into rows [w0, w1) of the intermediate image: parallel projections that shade scanlines
// once, in grey pixels or colour ones; the others sample by sample (composite_per_sample.inl).
// Voxels of type Voxel: the wide encoding's or the compact one's (RleVolume::compact).
template <class Voxel>
void compositeBandOf(const FrameContext& c, Intermediate& image, int w0, int w1, const CompositePath& path,
                     Counters& counters) {
    using Grey = VoxelShading<GreyShade, Voxel>;
    if (!path.scanlines) return compositeBandPerSample<Voxel>(c, image, w0, w1, path.greyLights, counters);
    if (path.greyIntermediate) compositeBandSlices<Grey, V2>(c, image, w0, w1, counters);
    else if (path.greyLights) compositeBandSlices<Grey, V4>(c, image, w0, w1, counters);
    else compositeBandSlices<VoxelShading<ShadeEntry, Voxel>, V4>(c, image, w0, w1, counters);
}

void compositeBand(const FrameContext& c, Intermediate& image, int w0, int w1, const CompositePath& path,
                   Counters& counters) {
    if (c.rle->compact()) compositeBandOf<CompactVoxel>(c, image, w0, w1, path, counters);
    else compositeBandOf<ClassifiedVoxel>(c, image, w0, w1, path, counters);
}
