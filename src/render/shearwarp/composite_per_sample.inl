// The readable composite of the shear-warp renderer (Lacroute & Levoy 1994, section 4): each slice, front to back,
// resampled bilinearly per intermediate pixel from two voxel scanlines of classified, shaded voxels, and composited
// with compositeSample (composite.h). Runs of transparent voxels (from the RLE of both scanlines) and of opaque
// pixels (opaquePixelLinks) are skipped. Perspective views take this path; parallel ones the kernels' faster one
// (kernels/composite_kernels.inl), which gives the same image but for float rounding
// (ScanlineShadingMatchesPerSampleShading).
//
// Included by each kernel set (kernels/composite_*.cpp) inside its namespace, so that it is compiled for each
// instruction set too; it sees composite.h. The entry is compositeBandPerSample. No include guard, on purpose.

// Walks one RLE scanline forward: at(p) is the voxel at padded position p, or nullptr when it is transparent.
// Positions asked for never decrease; pair(p) asks for p and p + 1 and stays at p's run, so that the next pair may
// start at p again (a perspective slice magnified into the intermediate image has several pixels per voxel).
template <class Voxel>
struct RunCursor {
    const std::uint32_t* run = nullptr;
    const std::uint32_t* runLast = nullptr;
    const Voxel* data = nullptr;  // the current run's first voxel, when it is non-transparent
    int start = 0, end = 0;
    bool nonTransparent = false;

    void init(const RleSlice& s, int scanline) {
        const RleScanline& line = s.scanlines[scanline];
        run = line.runs;
        runLast = line.runs + line.runCount;
        data = line.voxelsOf<Voxel>();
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
    const Voxel* at(int p) {
        while (p >= end) advance();
        return nonTransparent ? data + (p - start) : nullptr;
    }
    void pair(int p, const Voxel*& v0, const Voxel*& v1) {
        v0 = at(p);
        if (p + 1 < end) {
            v1 = nonTransparent ? v0 + 1 : nullptr;
        } else {
            RunCursor next = *this;  // p + 1 is in a later run
            v1 = next.at(p + 1);
        }
    }
};

// The premultiplied colour and opacity of a classified voxel, in [0, 1].
template <class Table>
inline V4 premultipliedColor(const typename Table::Voxel* v, const Table& table) {
    const std::uint16_t* colour = table.colour(v);
#if defined(__SSE2__)
    // Widen to 32 bits and convert: three instructions, where the generic conversion goes through scalars.
    const __m128i q = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(colour));
    return V4(_mm_cvtepi32_ps(_mm_unpacklo_epi16(q, _mm_setzero_si128()))) * splat(kClassifiedScale);
#else
    V4u16 q;
    std::memcpy(&q, colour, sizeof q);
    return __builtin_convertvector(q, V4) * splat(kClassifiedScale);
#endif
}

// The voxel shaded: its colour times the shading of its normal (VoxelShading).
template <class Table>
inline V4 shadeVoxel(const typename Table::Voxel* v, const Table& table) {
    const V4 c = premultipliedColor(v, table);
    if constexpr (std::is_same_v<typename Table::Shade, GreyShade>) {
        const GreyShade e = table.shadeOf(v);
        V4 r = c * splat(e.a) + splat(c[3] * e.s);
        r[3] = c[3];
        return r;
    } else {
        const ShadeEntry& e = table.shadeOf(v);
        return c * e.a + splat(c[3]) * e.s;
    }
}

// Corrected / uncorrected opacity for a sample of opacity alpha > 0 at spacing ratio d, computed exactly. Out of line:
// inlined into the compositing loops, its library calls cost them registers (docs/BENCHMARKS.md, "Shear-warp tuning
// decisions": exactCorrectionRatio).
__attribute__((noinline)) float exactCorrectionRatio(float alpha, double spacingRatio) {
    return static_cast<float>(opacityCorrection(alpha, spacingRatio, 1.0) / alpha);
}
// tableCorrectionRatio, exact from kExactCorrectionFrom up (FrameContext::exactNearOpaque frames).
inline float nearOpaqueCorrectionRatio(const float* table, double spacingRatio, float alpha) {
    if (alpha >= kExactCorrectionFrom) [[unlikely]] return exactCorrectionRatio(alpha, spacingRatio);
    return tableCorrectionRatio(table, alpha);
}

// What compositeRow needs of slice k, computed once per slice and band.
struct SliceSetup {
    const RleSlice* rle = nullptr;
    double scale = 1.0;
    glm::dvec2 offset{0.0};
    int uFirst = 0, uLast = -1;
    // Parallel projections: floor(i(u)) = u + iShift, frac(i(u)) = fi.
    int iShift = 0;
    float fi = 0.0f;
    int k = 0;
    double thickness = 1.0;  // slices' worth of ray a sample stands for (ShearWarpFactorization::firstSliceThickness)
};

SliceSetup setupSlice(const FrameContext& c, int k) {
    const ShearWarpFactorization& f = *c.f;
    SliceSetup s;
    s.rle = &c.rle->slice(k);
    s.k = k;
    s.scale = f.sliceScale(k);
    s.offset = f.sliceOffset(k);
    s.uFirst = std::max(0, static_cast<int>(std::ceil(s.scale * c.boxMin.x + s.offset.x)));
    s.uLast = std::min(c.width - 1, static_cast<int>(std::floor(s.scale * c.boxMax.x + s.offset.x)));
    const double negOffset = -s.offset.x;
    s.iShift = static_cast<int>(std::floor(negOffset));
    s.fi = static_cast<float>(negOffset - s.iShift);
    if (k == f.firstSlice) s.thickness = f.firstSliceThickness;
    return s;
}

// Composites slice k into row w of the intermediate image. kParallel: slice scale 1, weights constant per slice.
template <bool kParallel, class Table>
void compositeRow(const FrameContext& c, const SliceSetup& s, Intermediate& image, int w, Counters& counters) {
    const ShearWarpFactorization& f = *c.f;
    if (s.uFirst > s.uLast) return;
    const double scale = s.scale;
    const glm::dvec2 offset = s.offset;
    const double j = (w - offset.y) / scale;
    if (!(j >= c.boxMin.y && j <= c.boxMax.y)) return;
    const int nj = f.dims.y;
    const int j0 = std::clamp(static_cast<int>(std::floor(j)), -1, nj - 1);
    const RleSlice& slice = *s.rle;
    // Two scanlines with one (transparent) run each: nothing to do on this row.
    if (slice.scanlines[j0 + 1].runCount == 1 && slice.scanlines[j0 + 2].runCount == 1) {
        counters.transparent += s.uLast - s.uFirst + 1;
        return;
    }
    const float fj = static_cast<float>(j - j0);
    int uFirst = s.uFirst, uLast = s.uLast;
    clipRowToHalfSpaces(c.halfSpaces, j, s.k, scale, offset.x, uFirst, uLast);
    if (uFirst > uLast) return;

    using Voxel = typename Table::Voxel;
    RunCursor<Voxel> a, b;
    a.init(slice, j0 + 1);
    b.init(slice, j0 + 2);
    const Table table{static_cast<const typename Table::Shade*>(c.shade), c.colours};
    V4* row = image.row<V4>(w);
    std::int32_t* links = image.links.data() + std::size_t(w) * (c.width + 1);

    const int iShift = s.iShift;
    const float fiConst = s.fi;
    const float w11c = fiConst * fj, w01c = fiConst - w11c, w10c = fj - w11c, w00c = 1.0f - fiConst - fj + w11c;

    int u = uFirst;
    while (u <= uLast) {
        const int next = skipOpaque(links, u);
        if (next != u) {
            counters.occluded += std::min(next, uLast + 1) - u;
            u = next;
            if (u > uLast) break;
        }
        int p0;
        float fi;
        if constexpr (kParallel) {
            p0 = u + iShift + 1;
            fi = fiConst;
        } else {
            const double i = (u - offset.x) / scale;
            const int i0 = static_cast<int>(std::floor(i));
            p0 = std::clamp(i0, -1, f.dims.x - 1) + 1;
            fi = static_cast<float>(i - (p0 - 1));
        }
        const Voxel *a0, *a1, *b0, *b1;
        a.pair(p0, a0, a1);
        b.pair(p0, b0, b1);
        if (!(a0 || a1 || b0 || b1)) {
            // Both scanlines are transparent from p0 to their runs' ends (p0's runs, or when p0 + 1 starts the next
            // run, that one's): the next pixel that can see a voxel has p0 + 1 at the nearer end.
            auto transparentEnd = [p0](const RunCursor<Voxel>& r) {
                if (p0 + 1 < r.end) return r.end;
                RunCursor<Voxel> next = r;
                next.at(p0 + 1);
                return next.end;
            };
            const int nextP = std::min(transparentEnd(a), transparentEnd(b));
            int nextU;
            if constexpr (kParallel) {
                nextU = nextP - 2 - iShift;
            } else {
                const double target = scale * (nextP - 2) + offset.x;
                nextU = target > double(INT_MAX / 2) ? INT_MAX / 2 : static_cast<int>(std::ceil(target));
            }
            nextU = std::max(nextU, u + 1);
            counters.transparent += std::min(nextU, uLast + 1) - u;
            u = nextU;
            continue;
        }
        float w00 = w00c, w01 = w01c, w10 = w10c, w11 = w11c;
        if constexpr (!kParallel) {
            w11 = fi * fj;
            w01 = fi - w11;
            w10 = fj - w11;
            w00 = 1.0f - fi - fj + w11;
        }
        V4 sample = splat(0.0f);
        if (a0) sample += splat(w00) * shadeVoxel(a0, table);
        if (a1) sample += splat(w01) * shadeVoxel(a1, table);
        if (b0) sample += splat(w10) * shadeVoxel(b0, table);
        if (b1) sample += splat(w11) * shadeVoxel(b1, table);
        ++counters.taken;
        const float alpha = sample[3];
        if (alpha > 0.0f) {
            float ratio;
            if constexpr (kParallel) {
                ratio = c.exactNearOpaque ? nearOpaqueCorrectionRatio(c.alphaCorrection, c.spacingRatio, alpha)
                                          : tableCorrectionRatio(c.alphaCorrection, alpha);
            } else {
                const double spacing = f.sampleSpacingMmAt(u, w) * s.thickness;
                ratio = static_cast<float>(opacityCorrection(alpha, spacing, c.unitDistance) / alpha);
            }
            V4& pixel = row[u];
            compositeSample(pixel, sample, ratio);
            links[u] = pixel[3] >= c.opaqueAlpha;  // 0 until now; no branch on the sample (see markOpaque)
        }
        ++u;
    }
}

// Composites every slice into rows [w0, w1) of the intermediate image, sample by sample, voxels of type Voxel.
template <class Voxel>
void compositeBandPerSample(const FrameContext& c, Intermediate& image, int w0, int w1, bool greyLights,
                            Counters& counters) {
    using Grey = VoxelShading<GreyShade, Voxel>;
    using Colour = VoxelShading<ShadeEntry, Voxel>;
    const ShearWarpFactorization& f = *c.f;
    for (int n = 0; n < f.sliceCount; ++n) {
        const SliceSetup slice = setupSlice(c, f.firstSlice + n * f.sliceStep);
        for (int w = w0; w < w1; ++w) {
            if (f.perspective)
                greyLights ? compositeRow<false, Grey>(c, slice, image, w, counters)
                           : compositeRow<false, Colour>(c, slice, image, w, counters);
            else
                greyLights ? compositeRow<true, Grey>(c, slice, image, w, counters)
                           : compositeRow<true, Colour>(c, slice, image, w, counters);
        }
    }
}
