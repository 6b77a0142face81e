#include "render/shearwarp/shear_warp_renderer.h"

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstring>

#include "core/error.h"
#include "core/optics.h"
#include "render/shearwarp/parallel.h"

namespace volscope {

using shearwarp::parallelFor;

namespace {

// Four floats in one SIMD register (GCC/Clang vector extensions: SSE on x86-64, NEON on ARM).
typedef float V4 __attribute__((vector_size(16)));
typedef std::uint16_t V4u16 __attribute__((vector_size(8)));

// Entries of the opacity-correction table over alpha in [0, 1]; linear interpolation between them is within 1e-7
// of the exact ratio for alpha < 0.99, and within 1e-4 in the last entry (where the ratio has a kink at alpha = 1).
constexpr int kAlphaEntries = 4096;
// Tasks per thread: the intermediate image is cut into this many bands of rows per thread, which threads take in
// turn. A band runs through all slices with its rows inner, so it reads each slice's RLE scanlines for its rows as one
// contiguous stretch; bands of a few rows would jump between slices and wait on memory at every row.
constexpr int kBandsPerThread = 4;

double millisecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

V4 splat(float x) { return V4{x, x, x, x}; }

// Walks one RLE scanline forward: at(p) is the voxel at padded position p, or nullptr when it is transparent.
// Positions asked for never decrease.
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
};

struct alignas(64) Counters {  // one cache line per worker
    std::uint64_t taken = 0, transparent = 0, occluded = 0;
};

}  // namespace

// Shading of a unit of premultiplied colour for one quantized normal: shaded = premultiplied * a + alpha * s
// (Blinn-Phong is linear in the colour: shadeBlinnPhong(rgb) = rgb * a + s, summed over the lights).
struct ShearWarpRenderer::ShadeEntry {
    V4 a;  // a.w = 1, so the opacity passes through
    V4 s;  // s.w = 0
};

ShearWarpRenderer::ShearWarpRenderer() : ShearWarpRenderer(ShearWarpOptions{}) {}
ShearWarpRenderer::ShearWarpRenderer(ShearWarpOptions options) : options_(options) {}
ShearWarpRenderer::~ShearWarpRenderer() = default;

namespace {

// Everything the compositing loop reads, fixed for one frame.
struct FrameContext {
    const ShearWarpFactorization* f = nullptr;
    const RleVolume* rle = nullptr;
    const void* shade = nullptr;  // ShadeEntry[NormalTable::kSize]
    const float* alphaCorrection = nullptr;
    glm::dvec3 boxMin{0.0}, boxMax{0.0};  // in (i, j, k)
    float opaqueAlpha = 1.0f;
    double unitDistance = 1.0;
    int width = 0, height = 0;
};

// The intermediate image, with a border of one transparent pixel all round so that the warp's bilinear filter needs
// no bounds checks: pixel (u, w) is at pixels[(w + 1) * stride + u + 1], stride = width + 2.
struct Intermediate {
    int stride = 0;
    std::vector<V4> pixels;
    std::vector<std::int32_t> links;  // opaquePixelLinks, (width + 1) per row: 0 = not opaque; the last is a sentinel
    V4* row(int w) { return pixels.data() + std::size_t(w + 1) * stride + 1; }
    const V4* row(int w) const { return pixels.data() + std::size_t(w + 1) * stride + 1; }
};

template <class Shade>
inline V4 shadeVoxel(const ClassifiedVoxel* v, const Shade* table) {
    V4u16 q;
    std::memcpy(&q, v->premultiplied, sizeof q);
    const V4 c = __builtin_convertvector(q, V4) * splat(kClassifiedScale);
    const Shade& e = table[v->normal];
    return c * e.a + splat(c[3]) * e.s;
}

// Grey lights: shaded rgb = premultiplied rgb * a + alpha * s, alpha unchanged.
struct GreyShade {
    float a, s;
};
template <>
inline V4 shadeVoxel<GreyShade>(const ClassifiedVoxel* v, const GreyShade* table) {
    V4u16 q;
    std::memcpy(&q, v->premultiplied, sizeof q);
    const V4 c = __builtin_convertvector(q, V4) * splat(kClassifiedScale);
    const GreyShade e = table[v->normal];
    V4 r = c * splat(e.a) + splat(c[3] * e.s);
    r[3] = c[3];
    return r;
}

// Finds the first pixel at or after u that is not opaque, compressing the path of links on the way.
inline int skipOpaque(std::int32_t* links, int u) {
    if (links[u] == 0) return u;
    int v = u;
    while (links[v] != 0) v += links[v];
    while (links[u] != 0) {
        const int next = u + links[u];
        links[u] = v - u;
        u = next;
    }
    return v;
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
};

SliceSetup setupSlice(const FrameContext& c, int k) {
    const ShearWarpFactorization& f = *c.f;
    SliceSetup s;
    s.rle = &c.rle->slice(k);
    s.scale = f.sliceScale(k);
    s.offset = f.sliceOffset(k);
    s.uFirst = std::max(0, static_cast<int>(std::ceil(s.scale * c.boxMin.x + s.offset.x)));
    s.uLast = std::min(c.width - 1, static_cast<int>(std::floor(s.scale * c.boxMax.x + s.offset.x)));
    const double negOffset = -s.offset.x;
    s.iShift = static_cast<int>(std::floor(negOffset));
    s.fi = static_cast<float>(negOffset - s.iShift);
    return s;
}

// Composites slice k into row w of the intermediate image. kParallel: slice scale 1, weights constant per slice.
template <bool kParallel, class Shade>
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
    if (slice.runStart[j0 + 2] - slice.runStart[j0 + 1] == 1 && slice.runStart[j0 + 3] - slice.runStart[j0 + 2] == 1) {
        counters.transparent += s.uLast - s.uFirst + 1;
        return;
    }
    const float fj = static_cast<float>(j - j0);
    const int uFirst = s.uFirst, uLast = s.uLast;

    RunCursor a, b;
    a.init(slice, j0 + 1);
    b.init(slice, j0 + 2);
    const Shade* table = static_cast<const Shade*>(c.shade);
    V4* row = image.row(w);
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
        const ClassifiedVoxel* a0 = a.at(p0);
        const ClassifiedVoxel* a1 = a.at(p0 + 1);
        const ClassifiedVoxel* b0 = b.at(p0);
        const ClassifiedVoxel* b1 = b.at(p0 + 1);
        if (!(a0 || a1 || b0 || b1)) {
            // Both scanlines are transparent from p0 to their runs' ends: the next pixel that can see a voxel has
            // p0 + 1 at the nearer end.
            const int nextP = std::min(a.end, b.end);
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
                // corrected / uncorrected opacity, interpolated in the table (value, slope pairs)
                const float x = alpha * kAlphaEntries;
                const int e = std::min(static_cast<int>(x), kAlphaEntries - 1);
                ratio = c.alphaCorrection[2 * e] + (x - e) * c.alphaCorrection[2 * e + 1];
            } else {
                const double spacing = f.sampleSpacingMmAt(u, w);
                ratio = static_cast<float>(opacityCorrection(alpha, spacing, c.unitDistance) / alpha);
            }
            V4& pixel = row[u];
            pixel += splat((1.0f - pixel[3]) * ratio) * sample;
            if (pixel[3] >= c.opaqueAlpha) links[u] = 1;
        }
        ++u;
    }
}

}  // namespace

Image ShearWarpRenderer::render(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                                RenderStats& stats) {
    if (settings.mode != CompositeMode::Composite) throw UsageError("shearwarp renders composite only");
    VS_CHECK_GT(settings.width, 0);
    VS_CHECK_GT(settings.height, 0);
    const int threads = shearwarp::resolveThreadCount(settings.threads);
    const Volume& volume = scene.volume();

    // --- Classification and encoding, only when something changed ---------------------------------------------
    auto start = std::chrono::steady_clock::now();
    if (volume_.expired() || volume_.lock() != scene.sharedVolume()) {
        classified_.reset();
        volume_ = scene.sharedVolume();
    }
    const ClassifiedVolume::Stats cs =
        classified_.classify(volume, scene.tfTable(), options_.transparentAlpha, threads);
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    factorization_ = factorizeView(camera, volume.geometry(), settings.width, settings.height, boxMin, boxMax);
    const ShearWarpFactorization& f = factorization_;
    RleVolume& rle = rle_[f.principalAxis];
    bool encoded = false;
    if (!rle.valid(classified_.revision())) {
        rle.build(classified_, f.principalAxis, threads);
        encoded = true;
    }
    if (!cs.unchanged || encoded) {
        const double ms = millisecondsSince(start);
        stats.addStage("classify", ms);
        if (!cs.unchanged) stats.extra["tf_change_ms"] = ms;
        stats.extra["classify_ms"] = cs.prepareMs + cs.classifyMs;
        stats.extra["encode_ms"] = encoded ? rle.buildMs() : 0.0;
        stats.extra["reclassified_bricks"] = cs.reclassifiedBricks;
        stats.extra["kept_bricks"] = cs.keptBricks;
        stats.extra["transparent_bricks"] = cs.transparentBricks;
    }

    // --- Shading table and opacity correction, only when the lighting or the spacing changed --------------------
    start = std::chrono::steady_clock::now();
    const glm::dmat3 worldFromView(camera.worldFromView());
    const glm::dvec3 toEye =
        f.perspective ? glm::normalize(camera.eye() - volume.geometry().centerWorld()) : worldFromView[2];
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
    auto permute = [&](const glm::dvec3& v) { return glm::dvec3(v[f.axes.x], v[f.axes.y], v[f.axes.z]); };
    c.boxMin = permute(boxMin);
    c.boxMax = permute(boxMax);
    c.opaqueAlpha = static_cast<float>(settings.earlyTermination ? settings.terminationAlpha : options_.opaqueAlpha);
    c.unitDistance = unitDistance;
    c.width = f.intermediateSize.x;
    c.height = f.intermediateSize.y;
    Intermediate intermediate;  // zeroed: transparent, not opaque
    intermediate.stride = c.width + 2;
    intermediate.pixels.resize(std::size_t(intermediate.stride) * (c.height + 2));
    intermediate.links.resize(std::size_t(c.width + 1) * c.height);
    const int bands = std::clamp(kBandsPerThread * threads, 1, std::max(1, c.height));
    const int bandRows = (c.height + bands - 1) / bands;
    std::vector<Counters> counters(threads);
    parallelFor(threads, bands, 1, [&](int band, int worker) {
        const int w0 = band * bandRows, w1 = std::min(c.height, w0 + bandRows);
        for (int n = 0; n < f.sliceCount; ++n) {
            const SliceSetup slice = setupSlice(c, f.firstSlice + n * f.sliceStep);
            for (int w = w0; w < w1; ++w) {
                Counters& mine = counters[worker];
                if (f.perspective)
                    grey ? compositeRow<false, GreyShade>(c, slice, intermediate, w, mine)
                         : compositeRow<false, ShadeEntry>(c, slice, intermediate, w, mine);
                else
                    grey ? compositeRow<true, GreyShade>(c, slice, intermediate, w, mine)
                         : compositeRow<true, ShadeEntry>(c, slice, intermediate, w, mine);
            }
        }
    });
    Counters total;
    for (const Counters& n : counters) {
        total.taken += n.taken;
        total.transparent += n.transparent;
        total.occluded += n.occluded;
    }
    stats.addStage("composite", millisecondsSince(start));

    // --- Warp --------------------------------------------------------------------------------------------------
    start = std::chrono::steady_clock::now();
    Image image(settings.width, settings.height);
    const glm::dvec3 background = scene.background;
    const glm::dvec4 backgroundPixel(background, 0.0);
    const glm::dmat3& fromImage = f.intermediateFromImage;
    const bool perspective = f.perspective;
    parallelFor(threads, settings.height, 8, [&](int y, int) {
        glm::dvec4* out = &image.at(0, y);
        const glm::dvec3 h0 = fromImage * glm::dvec3(0.0, y, 1.0), dx = fromImage[0];
        for (int x = 0; x < settings.width; ++x) {
            const glm::dvec3 h = h0 + double(x) * dx;
            double u = h.x, w = h.y;
            if (perspective) {
                if (!(h.z > 0.0)) {
                    out[x] = backgroundPixel;
                    continue;
                }
                u /= h.z;
                w /= h.z;
            }
            if (!(u > -1.0 && w > -1.0 && u < c.width && w < c.height)) {
                out[x] = backgroundPixel;
                continue;
            }
            const int u0 = static_cast<int>(std::floor(u)), w0 = static_cast<int>(std::floor(w));
            const float fu = static_cast<float>(u - u0), fw = static_cast<float>(w - w0);
            const V4* r0 = intermediate.row(w0) + u0;
            const V4* r1 = intermediate.row(w0 + 1) + u0;
            const V4 top = r0[0] + splat(fu) * (r0[1] - r0[0]);
            const V4 bottom = r1[0] + splat(fu) * (r1[1] - r1[0]);
            const V4 p = top + splat(fw) * (bottom - top);
            if (p[3] == 0.0f) {
                out[x] = backgroundPixel;
                continue;
            }
            FrontToBack accumulated;
            accumulated.color = glm::dvec3(p[0], p[1], p[2]);
            accumulated.alpha = p[3];
            out[x] = glm::dvec4(accumulated.over(background), accumulated.alpha);
        }
    });
    stats.addStage("warp", millisecondsSince(start));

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
    stats.extra["nontransparent_voxels"] = double(classified_.nonTransparentVoxels());
    stats.extra["threads"] = threads;
    return image;
}

}  // namespace volscope
