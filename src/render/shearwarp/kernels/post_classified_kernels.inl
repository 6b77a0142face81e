// Shear-warp deluxe's composite (../post_classified.h; Sweeney & Mueller 2002): per slice and sub-slice, per
// intermediate row, over the runs of cells the TF can see, samples interpolated from the voxels' values and
// gradients, classified, shaded and composited front to back. Four intermediate pixels at a time, as Lacroute &
// Levoy's kernel (and RowCompositor::four, which composites them) does: the TF's coordinates, the normal's cell and
// the opacity correction four lanes wide, the table entries and the shading lane by lane. One pixel at a time only at
// a row's right end (and where Tuning::compositeFourPixels is off, for the tests), by the same operations per lane.
//
// Included by each kernel set (composite_sse2.cpp, composite_avx2.cpp) inside its namespace, after
// composite_kernels.inl, whose RowCompositor it uses. The entry is compositePostClassified. No include guard, on
// purpose.

typedef double V4d __attribute__((vector_size(32)));
typedef std::int32_t V4i __attribute__((vector_size(16)));
// Four TF coordinates in float or in double (PostClassifiedFrame::floatCoordinates).
template <class Real>
using V4Real = std::conditional_t<std::is_same_v<Real, float>, V4, V4d>;

// The double-precision helpers work in place: a 32-byte vector passed or returned by value would change the
// baseline set's calling convention (GCC's -Wpsabi).
inline V4i splatI(int x) { return V4i{x, x, x, x}; }
inline void sqrt4(V4& x) {
#if defined(__SSE2__)
    x = V4(_mm_sqrt_ps(__m128(x)));
#else
    for (int l = 0; l < 4; ++l) x[l] = std::sqrt(x[l]);
#endif
}
inline void sqrt4(V4d& x) {
#if defined(__SSE2__)
    __m128d half[2];
    std::memcpy(half, &x, sizeof x);
    half[0] = _mm_sqrt_pd(half[0]);
    half[1] = _mm_sqrt_pd(half[1]);
    std::memcpy(&x, half, sizeof x);
#else
    for (int l = 0; l < 4; ++l) x[l] = std::sqrt(x[l]);
#endif
}
inline V4 abs4(const V4& x) { return V4(V4i(x) & splatI(0x7fffffff)); }
// min(x, hi) for x > 0, else 0 (NaN included): as `x > 0 ? std::min(x, hi) : 0` lane by lane.
template <class VR>
inline void clampEntry(VR& x, double hi) {
    using Real = std::remove_reference_t<decltype(x[0])>;
    const Real h = static_cast<Real>(hi);
    const VR zero{0, 0, 0, 0}, top{h, h, h, h};
    x = x > zero ? (top < x ? top : x) : zero;
}

// Entries e[0] and e[1] of the TF table interpolated with weight t of e[1].
inline V4 entryLerp(const glm::vec4* e, const V4& t) {
    V4 a, b;
    std::memcpy(&a, e, sizeof a);
    std::memcpy(&b, e + 1, sizeof b);
    return a + t * (b - a);
}

// NormalTable::encode of four float gradients (x, y, z lane by lane), by the same float operations; kZeroNormal where
// |g|^2 (in the coordinates' precision, float or double) is at most minGradient2 or the direction is undefined.
template <class VR>
inline V4i encodeNormals(const V4& gx, const V4& gy, const V4& gz, const VR& length2, double minGradient2) {
    constexpr int kRes = NormalTable::kResolution;
    const auto flip = gz < splat(0.0f);  // two-sided: fold onto z >= 0
    const V4 nx = flip ? -gx : gx, ny = flip ? -gy : gy, nz = flip ? -gz : gz;
    const V4 l1 = abs4(nx) + abs4(ny) + abs4(nz);
    const V4 px = nx / l1, py = ny / l1;
    const V4 qx = px + py, qy = px - py;
    auto cell = [](const V4& q) {
        const V4i c = __builtin_convertvector((q + splat(1.0f)) * splat(0.5f) * splat(float(kRes)), V4i);
        const V4i low = c < splatI(0) ? splatI(0) : c;
        return low > splatI(kRes - 1) ? splatI(kRes - 1) : low;
    };
    const V4i index = cell(qy) * splatI(kRes) + cell(qx);
    using Real = std::remove_reference_t<decltype(length2[0])>;
    const Real m = static_cast<Real>(minGradient2);
    const VR least{m, m, m, m};
    const auto usable = (l1 > splat(0.0f)) & __builtin_convertvector(length2 > least, V4i);
    return usable ? index : splatI(NormalTable::kZeroNormal);
}

template <bool kExactNearOpaque, class Real>
void compositePostClassifiedRows(const PostClassifiedFrame& c, Intermediate& intermediate, int w0, int w1,
                                 Counters& counters) {
    const ShearWarpFactorization& f = *c.f;
    const PostClassifiedSlices& slices = *c.slices;
    const TfTable& table = *c.table;
    const int nk = f.dims.z, stride = slices.stride();
    const int width = c.width;
    const int subSlices = std::max(1, c.intermediateSlices);
    const bool tfUsesGradient = table.gradientCount > 1;
    const bool shaded = c.shade || c.greyShade;
    const bool needLength = tfUsesGradient || shaded;
    // In Real: float where every magnitude the coordinates meet is an ordinary float, else double (a table over
    // denormal values has a step whose inverse float cannot hold; values near 1e30 have |g|^2 past float's range).
    using VR = V4Real<Real>;
    const Real toEntry = Real(1.0 / table.valueStep()), valueMin = Real(table.valueMin);
    const double lastEntry = table.valueCount - 1;
    const Real toGradientEntry = Real(table.gradientStep() > 0.0 ? 1.0 / table.gradientStep() : 0.0);
    const double lastGradientEntry = table.gradientCount - 1;
    const VR valueMinR{valueMin, valueMin, valueMin, valueMin};
    const VR toEntryR{toEntry, toEntry, toEntry, toEntry};
    const VR toGradientEntryR{toGradientEntry, toGradientEntry, toGradientEntry, toGradientEntry};
    // Compared squared (in Real: double where |g|^2 passes what a float holds).
    const double minGradient2 = c.minGradient * c.minGradient;
    const double scaleU = c.samplingScale.x, scaleW = c.samplingScale.y;
    const double toSliceU = 1.0 / scaleU, toSliceW = 1.0 / scaleW;
    const glm::vec4* const rgba = table.rgba.data();
    const int valueCount = table.valueCount;
    const glm::vec4* const factoredValues = slices.factoredValues();
    const float* const gradientFactors = slices.gradientFactors();
    const int lastValuePair = table.valueCount - 2, lastGradientPair = table.gradientCount - 2;
    for (int n = 0; n < f.sliceCount; ++n) {
        const int k = f.firstSlice + n * f.sliceStep;
        // The last slice has no pair beyond it: its own sample only.
        const int subs = n + 1 < f.sliceCount ? subSlices : 1;
        for (int m = 0; m < subs; ++m) {
            const double kk = k + f.sliceStep * (double(m) / subSlices);
            // Each sample stands for the 1 / k slice around it; the first and last slices' also for the half slice
            // between them and the box's face (the reference's ray runs face to face): 1/2 + 1/2k slices, and one
            // slice alone for the whole slice (PostClassifiedFrame::endCorrection). With k = 1 every sample stands
            // for one slice.
            const bool end = subSlices > 1 && (m == 0 && (n == 0 || n + 1 == f.sliceCount));
            const float* correction = end ? c.endCorrection : c.alphaCorrection;
            const double correctionSpacing = end ? c.endSpacingRatio : c.spacingRatio;
            const int kLow = std::clamp(static_cast<int>(std::floor(kk)), 0, std::max(0, nk - 2));
            const float fz = static_cast<float>(std::clamp(kk - kLow, 0.0, 1.0));
            const int kHigh = std::min(kLow + 1, nk - 1);
            const glm::dvec2 offset = f.shearCoefficients * (kk - f.referenceSlice) + f.translation;
            // Intermediate pixel (u, w) is at (u / scaleU, w / scaleW) in the slices' own frame: i = u / scaleU -
            // offset.x.
            const int uBoxFirst = std::max(0, static_cast<int>(std::ceil(scaleU * (c.boxMin.x + offset.x))));
            const int uBoxLast = std::min(width - 1, static_cast<int>(std::floor(scaleU * (c.boxMax.x + offset.x))));
            if (uBoxFirst > uBoxLast) continue;
            const V4* low = slices.voxels(kLow);
            const V4* high = slices.voxels(kHigh);
            const V4 zWeight = splat(fz);
            // The slice the next pair adds, at this sample's voxel column: fetched a pass of the band ahead, so
            // that its scanlines wait in L2 (each starts a new page, where the hardware's stream prefetch stops).
            const V4* ahead = slices.voxels(std::clamp(f.sliceStep > 0 ? kHigh + 1 : kLow - 1, 0, nk - 1));
            for (int w = w0; w < w1; ++w) {
                const double j = w * toSliceW - offset.y;
                if (!(j >= c.boxMin.y && j <= c.boxMax.y)) continue;
                int uRowFirst = uBoxFirst, uRowLast = uBoxLast;
                clipRowToHalfSpaces(c.halfSpaces, j, kk, scaleU, scaleU * offset.x, uRowFirst, uRowLast);
                if (uRowFirst > uRowLast) continue;
                const int j0 = std::clamp(static_cast<int>(std::floor(j)), -1, f.dims.y - 1);
                const V4 jWeight = splat(static_cast<float>(j - j0));
                const int q = j0 + 1;  // the padded scanline, and the cell row
                const std::size_t rowStart = std::size_t(q) * stride;
                // Padded voxel column p of this sample's slice pair and scanline pair, interpolated in j and k:
                // gradient and value at once. A row's samples move along i, so each column is made once and read by
                // the samples between it and the next (one or two; more under matched sampling).
                auto column = [&](int p) {
                    const std::size_t e = rowStart + std::size_t(p);
                    __builtin_prefetch(ahead + e);
                    __builtin_prefetch(ahead + e + stride);
                    const V4 a = low[e] + jWeight * (low[e + stride] - low[e]);
                    const V4 b = high[e] + jWeight * (high[e + stride] - high[e]);
                    return a + zWeight * (b - a);
                };
                V4* pixels = intermediate.row<V4>(w);
                std::int32_t* links = intermediate.links.data() + std::size_t(w) * (width + 1);
                const RowCompositor<V4, kExactNearOpaque> compositeSample(pixels, links, correction,
                                                                          correctionSpacing, c.opaqueAlpha);
                const std::int32_t* runEnd = slices.runsEnd(kLow, q);
                for (const std::int32_t* run = slices.runsBegin(kLow, q); run != runEnd; run += 2) {
                    // Cell p holds i in [p - 1, p].
                    const int uBegin =
                        std::max(uRowFirst, static_cast<int>(std::ceil(scaleU * (run[0] - 1 + offset.x))));
                    const int uEnd = std::min(uRowLast, static_cast<int>(std::floor(scaleU * (run[1] - 1 + offset.x))));
                    if (uBegin > uEnd) continue;
                    counters.occupied.add(w, w + 1, uBegin, uEnd + 1);
                    int visited = 0, taken = 0;
                    int made = INT_MIN;  // the padded column `left` holds; `right` holds the next
                    V4 left = splat(0.0f), right = splat(0.0f);
                    // Pixels u..u + 3 in a group: those past the run (its next pixels may be another run's) and the
                    // opaque ones, jumped by their links (Lacroute & Levoy 1994, section 4.2), masked out.
                    for (int u = skipOpaque(links, uBegin); u <= uEnd;) {
                        const bool four = c.fourPixels && u + 4 <= width + 1;  // pixels and links end at u = width
                        const int inRun = uEnd - u >= 3 ? 0xF : (1 << (uEnd - u + 1)) - 1;
                        const int lanes = four ? visible4(links, u) & inRun : 1;
                        // Four lanes even for one pixel: every lane's position reads inside the padded slices.
                        V4 voxel[4];
                        for (int l = 0; l < 4; ++l) {
                            const double i = (u + l) * toSliceU - offset.x;
                            const int i0 = std::clamp(floorToInt(i), -1, f.dims.x - 1);
                            const int p = i0 + 1;
                            if (p != made) {
                                left = p == made + 1 ? right : column(p);
                                right = column(p + 1);
                                made = p;
                            }
                            voxel[l] = left + splat(static_cast<float>(i - i0)) * (right - left);
                        }
                        const V4 gx{voxel[0][0], voxel[1][0], voxel[2][0], voxel[3][0]};
                        const V4 gy{voxel[0][1], voxel[1][1], voxel[2][1], voxel[3][1]};
                        const V4 gz{voxel[0][2], voxel[1][2], voxel[2][2], voxel[3][2]};
                        const V4 value{voxel[0][3], voxel[1][3], voxel[2][3], voxel[3][3]};
                        // The TF at the value (and gradient magnitude), interpolated between entries as
                        // TfTable::lookup does: the coordinates four lanes at once; each lane's entries four channels
                        // at once.
                        VR x = (__builtin_convertvector(value, VR) - valueMinR) * toEntryR;
                        clampEntry(x, lastEntry);
                        V4i e0 = __builtin_convertvector(x, V4i);
                        e0 = e0 < splatI(lastValuePair) ? e0 : splatI(lastValuePair);
                        const V4 vf = __builtin_convertvector(x - __builtin_convertvector(e0, VR), V4);
                        VR length2{0, 0, 0, 0};
                        if (needLength) {
                            const VR dx = __builtin_convertvector(gx, VR), dy = __builtin_convertvector(gy, VR),
                                     dz = __builtin_convertvector(gz, VR);
                            length2 = dx * dx + dy * dy + dz * dz;
                        }
                        V4i g0 = splatI(0);
                        V4 gf = splat(0.0f);
                        if (tfUsesGradient) {
                            VR y = length2;
                            sqrt4(y);
                            y *= toGradientEntryR;
                            clampEntry(y, lastGradientEntry);
                            g0 = __builtin_convertvector(y, V4i);
                            g0 = g0 < splatI(lastGradientPair) ? g0 : splatI(lastGradientPair);
                            gf = __builtin_convertvector(y - __builtin_convertvector(g0, VR), V4);
                        }
                        V4 classified[4];
                        if (factoredValues) {  // opacity(v) times the gradient's factor, both interpolated
                            for (int l = 0; l < 4; ++l) classified[l] = entryLerp(factoredValues + e0[l], splat(vf[l]));
                        } else {
                            for (int l = 0; l < 4; ++l) {
                                const glm::vec4* entry = rgba + std::size_t(g0[l]) * valueCount + e0[l];
                                classified[l] = entryLerp(entry, splat(vf[l]));
                                if (tfUsesGradient)
                                    classified[l] += splat(gf[l]) * (entryLerp(entry + valueCount, splat(vf[l])) -
                                                                     classified[l]);
                            }
                        }
                        V4 alpha{classified[0][3], classified[1][3], classified[2][3], classified[3][3]};
                        if (factoredValues) {
                            const V4 f0{gradientFactors[g0[0]], gradientFactors[g0[1]], gradientFactors[g0[2]],
                                        gradientFactors[g0[3]]};
                            const V4 f1{gradientFactors[g0[0] + 1], gradientFactors[g0[1] + 1],
                                        gradientFactors[g0[2] + 1], gradientFactors[g0[3] + 1]};
                            alpha *= f0 + gf * (f1 - f0);
                        }
                        alpha = splat(1.0f) < alpha ? splat(1.0f) : alpha;
                        // A sample the TF leaves transparent adds zero: only the count needs it apart.
                        int seen = 0;
                        for (int l = 0; l < 4; ++l) seen |= (alpha[l] > 0.0f) << l;
                        seen &= lanes;
                        visited += lanesIn(lanes);
                        taken += lanesIn(seen);
                        if (seen) {
                            V4i normal = splatI(NormalTable::kZeroNormal);
                            if (shaded) normal = encodeNormals(gx, gy, gz, length2, minGradient2);
                            // Premultiplied, then shaded as shadeVoxel does: c * a + alpha * s (a.w = 1, s.w = 0).
                            V4 sample[4];
                            // Lane 3 set by a select, not a store into the vector (which would stall its reload).
                            const V4i alphaLane{0, 0, 0, -1};
                            for (int l = 0; l < 4; ++l) {
                                const V4 a = splat(alpha[l]);
                                V4 premultiplied = alphaLane ? a : classified[l] * a;
                                if (c.greyShade) {  // the colour path's operations in each channel
                                    const GreyShade shade = c.greyShade[normal[l]];
                                    premultiplied = alphaLane ? a : premultiplied * splat(shade.a) + a * shade.s;
                                } else if (c.shade) {
                                    const ShadeEntry& shade = c.shade[normal[l]];
                                    premultiplied = premultiplied * shade.a + a * shade.s;
                                }
                                // Masked lanes add nothing, even where their sample is a NaN.
                                sample[l] = seen >> l & 1 ? premultiplied : splat(0.0f);
                            }
                            if (four) {
                                compositeSample.template four<true>(u, sample, seen);
                            } else {
                                compositeSample(u, sample[0]);
                            }
                        }
                        // Past the run, no link is read: a group ending at the row's last pixel would read the
                        // next row's links (past the array on the last row).
                        const int next = u + (four ? 4 : 1);
                        u = next <= uEnd ? skipOpaque(links, next) : next;
                    }
                    counters.occluded += std::uint64_t(uEnd - uBegin + 1 - visited);
                    counters.taken += std::uint64_t(taken);
                    counters.transparent += std::uint64_t(visited - taken);
                }
            }
        }
    }
}

void compositePostClassified(const PostClassifiedFrame& c, Intermediate& intermediate, int w0, int w1,
                             Counters& counters) {
    // kExactNearOpaque: a sub-slice spacing under the unit distance (RowCompositor). The ends' spacing is never the
    // shorter one.
    const bool exactNearOpaque = c.spacingRatio < 1.0 || c.endSpacingRatio < 1.0;
    if (c.floatCoordinates)
        (exactNearOpaque ? compositePostClassifiedRows<true, float> : compositePostClassifiedRows<false, float>)(
            c, intermediate, w0, w1, counters);
    else
        (exactNearOpaque ? compositePostClassifiedRows<true, double> : compositePostClassifiedRows<false, double>)(
            c, intermediate, w0, w1, counters);
}
