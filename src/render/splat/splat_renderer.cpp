#include "render/splat/splat_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/optics.h"
#include "core/sampling.h"
#include "core/second_derivative.h"
#include "core/voxel_grid.h"
#include "render/shearwarp/parallel.h"

namespace volscope {

using shearwarp::parallelFor;
using shearwarp::resolveThreadCount;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kBandRows = 16;   // image rows per band (one row of occlusion tiles)
constexpr int kTile = 16;       // occlusion tile side, pixels

double millisecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

// --- The footprint table ----------------------------------------------------------------------------------------

void SplatFootprint::build(const glm::dmat3& viewFromIndex, double radius, double sigma, double sheetMm) {
    VS_CHECK_GT(radius, 0.0);
    VS_CHECK_GT(sigma, 0.0);
    VS_CHECK_GT(sheetMm, 0.0);
    const glm::dmat3 indexFromView = glm::inverse(viewFromIndex);
    // The support {p : |indexFromView p| <= radius} reaches radius * |row a of viewFromIndex| along view axis a.
    for (int a = 0; a < 3; ++a)
        extent_[a] = radius * glm::length(glm::dvec3(viewFromIndex[0][a], viewFromIndex[1][a], viewFromIndex[2][a]));
    sheetMm_ = sheetMm;
    depthStep_ = sheetMm / kDepthPerSheet;
    const int cells = static_cast<int>(std::ceil(2.0 * extent_.z / depthStep_));
    // Slab fronts from -extent.z - sheet (the slab's back touches the support) to +extent.z, one depthStep apart.
    levels_ = cells + kDepthPerSheet + 1;
    for (int a = 0; a < 2; ++a) scale_[a] = static_cast<float>((kGrid - 1) / (2.0 * extent_[a]));
    table_.assign(std::size_t(levels_) * kGrid * kGrid, 0.0f);

    const double r2 = radius * radius, twoSigma2 = 2.0 * sigma * sigma;
    std::vector<double> cumulative(cells + 1);
    for (int gy = 0; gy < kGrid; ++gy)
        for (int gx = 0; gx < kGrid; ++gx) {
            const double x = -extent_.x + gx / double(scale_[0]), y = -extent_.y + gy / double(scale_[1]);
            // C(j): the kernel integrated along depth from -extent.z to -extent.z + j * depthStep (midpoint rule).
            // Depth runs along -z of view space; the kernel is symmetric, so either sign serves.
            cumulative[0] = 0.0;
            for (int j = 0; j < cells; ++j) {
                const double z = -extent_.z + (j + 0.5) * depthStep_;
                const glm::dvec3 r = indexFromView * glm::dvec3(x, y, z);
                const double q = glm::dot(r, r);
                cumulative[j + 1] = cumulative[j] + (q <= r2 ? std::exp(-q / twoSigma2) * depthStep_ : 0.0);
            }
            auto c = [&](int j) { return cumulative[std::clamp(j, 0, cells)]; };
            for (int level = 0; level < levels_; ++level) {
                // Front at -extent.z - sheet + level * depthStep: cells [level - kDepthPerSheet, level).
                const double w = c(level) - c(level - kDepthPerSheet);
                table_[(std::size_t(level) * kGrid + gy) * kGrid + gx] = static_cast<float>(w);
            }
        }
    // The truncated Gaussian's integral: (2 pi)^(3/2) sigma^3 P(chi^2_3 <= (R / sigma)^2), times |det| for mm^3.
    const double a = radius / sigma;
    const double inside = std::erf(a / std::sqrt(2.0)) - std::sqrt(2.0 / kPi) * a * std::exp(-0.5 * a * a);
    integral_ = std::abs(glm::determinant(viewFromIndex)) * std::pow(2.0 * kPi, 1.5) * sigma * sigma * sigma * inside;
}

int SplatFootprint::level(double front) const {
    const long long l = std::llround((front + extent_.z + sheetMm_) / depthStep_);
    return l >= 0 && l < levels_ ? static_cast<int>(l) : -1;
}

float SplatFootprint::at(int level, float x, float y) const {
    const float u = (x + float(extent_.x)) * scale_[0], v = (y + float(extent_.y)) * scale_[1];
    if (!(u >= 0.0f && v >= 0.0f && u < kGrid - 1 && v < kGrid - 1)) return 0.0f;
    const int iu = static_cast<int>(u), iv = static_cast<int>(v);
    const float fu = u - iu, fv = v - iv;
    const float* row = table_.data() + (std::size_t(level) * kGrid + iv) * kGrid + iu;
    const float top = row[0] + (row[1] - row[0]) * fu;
    const float bottom = row[kGrid] + (row[kGrid + 1] - row[kGrid]) * fu;
    return top + (bottom - top) * fv;
}

// --- The renderer -----------------------------------------------------------------------------------------------

// A voxel whose kernel can reach a visible sample.
struct SplatRenderer::Contributor {
    glm::vec3 world;
    float value;      // data units
    glm::vec3 gradient;  // world units (grid central differences)
    float secondDerivative;  // f'' (core/second_derivative.h), 0 unless the TF has boundary emphasis
};

namespace {

using Contributor = SplatRenderer::Contributor;

// A contributor as this view sees it.
struct Projected {
    float px = 0, py = 0;  // image position of the centre (pixel centres at integers)
    float depth = 0;       // mm along the view axis
    float pixelsPerMm = 1;
    int firstSheet = 0, lastSheet = -1;
    int x0 = 0, x1 = -1, y0 = 0, y1 = -1;  // the footprint's pixel rectangle, clipped to the image
    int contributor = 0;
};

// What the view needs, fixed for one frame.
struct View {
    glm::dmat4 viewFromWorld{1.0};
    bool perspective = false;
    glm::dvec2 halfExtent{1.0};
    int width = 0, height = 0;
    double sheetFront = 0.0;  // depth of the first slab's front
    int sheets = 0;
};

// Per pixel: where its ray is inside the region rays see, in depth, and what it needs for shading.
struct PixelRay {
    float depthIn = 0, depthOut = -1;
    float lengthPerDepth = 1;  // mm along the ray per mm of depth
    glm::vec3 toEye{0.0f};
};

bool project(const View& v, const SplatFootprint& fp, const glm::vec3& world, Projected& p) {
    const glm::dvec3 q = glm::dvec3(v.viewFromWorld * glm::dvec4(glm::dvec3(world), 1.0));
    const double depth = -q.z;
    double x, y, ppm;
    if (v.perspective) {
        if (!(depth > fp.extentZ())) return false;  // the kernel reaches the eye or lies behind it
        ppm = v.width / (2.0 * v.halfExtent.x * depth);
        x = (q.x / (depth * v.halfExtent.x) + 1.0) * 0.5 * v.width - 0.5;
        y = (1.0 - q.y / (depth * v.halfExtent.y)) * 0.5 * v.height - 0.5;
    } else {
        ppm = v.width / (2.0 * v.halfExtent.x);
        x = (q.x + v.halfExtent.x) * ppm - 0.5;
        y = (v.halfExtent.y - q.y) * ppm - 0.5;
    }
    p.px = float(x);
    p.py = float(y);
    p.depth = float(depth);
    p.pixelsPerMm = float(ppm);
    // Clamped before the conversion: a kernel just in front of a perspective eye projects arbitrarily far.
    auto pixel = [](double t, int last) { return static_cast<int>(std::clamp(t, -1.0, double(last) + 1.0)); };
    p.x0 = std::max(0, pixel(std::ceil(x - fp.extentX() * ppm), v.width - 1));
    p.x1 = std::min(v.width - 1, pixel(std::floor(x + fp.extentX() * ppm), v.width - 1));
    p.y0 = std::max(0, pixel(std::ceil(y - fp.extentY() * ppm), v.height - 1));
    p.y1 = std::min(v.height - 1, pixel(std::floor(y + fp.extentY() * ppm), v.height - 1));
    const double sheet = fp.sheetMm();
    p.firstSheet = std::max(0, static_cast<int>(std::floor((depth - fp.extentZ() - v.sheetFront) / sheet)));
    p.lastSheet = std::min(v.sheets - 1, static_cast<int>(std::floor((depth + fp.extentZ() - v.sheetFront) / sheet)));
    return p.x0 <= p.x1 && p.y0 <= p.y1 && p.firstSheet <= p.lastSheet;
}

// Calls f(x, y, w) for every pixel of rows [rowBegin, rowEnd) that the voxel's footprint in sheet `sheet` covers
// with a positive weight w (per mm^2). The one rasterization the renderer and splattedIntegral share.
template <class F>
void rasterize(const SplatFootprint& fp, const View& v, const Projected& p, int sheet, int rowBegin, int rowEnd,
               F&& f) {
    const int level = fp.level(v.sheetFront + sheet * fp.sheetMm() - p.depth);
    if (level < 0) return;
    const float mmPerPixel = 1.0f / p.pixelsPerMm;
    const int yEnd = std::min(p.y1 + 1, rowEnd);
    for (int y = std::max(p.y0, rowBegin); y < yEnd; ++y) {
        const float oy = (p.py - float(y)) * mmPerPixel;  // view y is up, image y down
        for (int x = p.x0; x <= p.x1; ++x) {
            const float w = fp.at(level, (float(x) - p.px) * mmPerPixel, oy);
            if (w > 0.0f) f(x, y, w);
        }
    }
}

struct WorldLight {
    glm::dvec3 toLight;
    glm::dvec3 color;
};

struct alignas(64) Counters {
    std::uint64_t classified = 0, occluded = 0, splats = 0, footprintPixels = 0;
};

View makeView(const Scene& scene, const Camera& camera, int width, int height, double sheetMm) {
    View v;
    v.viewFromWorld = camera.viewFromWorld();
    v.perspective = camera.projection == Projection::Perspective;
    v.halfExtent = camera.halfExtent(double(width) / height);
    v.width = width;
    v.height = height;
    // Slabs from the box's nearest corner to its farthest, in depth.
    glm::dvec3 lo, hi;
    scene.indexBox(lo, hi);
    const glm::dmat4 worldFromIndex = scene.volume().geometry().worldFromIndex();
    double nearest = std::numeric_limits<double>::infinity(), farthest = -nearest;
    for (int corner = 0; corner < 8; ++corner) {
        const glm::dvec3 index((corner & 1) ? hi.x : lo.x, (corner & 2) ? hi.y : lo.y, (corner & 4) ? hi.z : lo.z);
        const double depth = -(v.viewFromWorld * (worldFromIndex * glm::dvec4(index, 1.0))).z;
        nearest = std::min(nearest, depth);
        farthest = std::max(farthest, depth);
    }
    if (v.perspective) nearest = std::max(nearest, 0.0);
    v.sheetFront = nearest;
    v.sheets = farthest > nearest ? static_cast<int>(std::ceil((farthest - nearest) / sheetMm)) : 0;
    return v;
}

std::vector<PixelRay> pixelRays(const Scene& scene, const Camera& camera, const View& v) {
    std::vector<PixelRay> rays(std::size_t(v.width) * v.height);
    glm::dvec3 lo, hi;
    scene.indexBox(lo, hi);
    const glm::dmat4 indexFromWorld = scene.volume().geometry().indexFromWorld();
    const double tMin = v.perspective ? 0.0 : -std::numeric_limits<double>::infinity();
    for (int y = 0; y < v.height; ++y)
        for (int x = 0; x < v.width; ++x) {
            const Ray world = camera.rayThroughPixel(x, y, v.width, v.height);
            Ray ray;  // index space, t in world mm
            ray.origin = glm::dvec3(indexFromWorld * glm::dvec4(world.origin, 1.0));
            ray.direction = glm::dvec3(indexFromWorld * glm::dvec4(world.direction, 0.0));
            PixelRay& p = rays[std::size_t(y) * v.width + x];
            p.toEye = glm::vec3(-world.direction);
            const std::optional<RaySegment> s = intersectBox(ray, lo, hi, tMin);
            if (!s) continue;
            const double originDepth = -(v.viewFromWorld * glm::dvec4(world.origin, 1.0)).z;
            const double cosine = -(v.viewFromWorld * glm::dvec4(world.direction, 0.0)).z;
            p.depthIn = float(originDepth + s->tEntry * cosine);
            p.depthOut = float(originDepth + s->tExit * cosine);
            p.lengthPerDepth = float(1.0 / cosine);
        }
    return rays;
}

}  // namespace

SplatRenderer::SplatRenderer() : SplatRenderer(SplatOptions{}) {}
SplatRenderer::SplatRenderer(SplatOptions options) : options_(options) {
    if (!(options_.radius >= 0.5 && options_.radius <= 4.0))
        throw UsageError("splat kernel radius must be in [0.5, 4] voxels, got " + std::to_string(options_.radius));
    if (!(options_.sigma >= 0.1 && options_.sigma <= options_.radius))
        throw UsageError("splat sigma must be in [0.1, radius] voxels, got " + std::to_string(options_.sigma));
    if (!(options_.sheetVoxels >= 0.05 && options_.sheetVoxels <= 4.0))
        throw UsageError("splat sheet thickness must be in [0.05, 4] voxels, got " +
                         std::to_string(options_.sheetVoxels));
}
SplatRenderer::~SplatRenderer() = default;

namespace {

// Per voxel, the min and max value over the cube of half-width `reach` voxels around it (separable: one pass per
// axis). A voxel's kernel reaches samples within `radius` of it, and each of those is a weighted mean of voxels
// within `radius` of the sample, so reach = ceil(2 * radius) bounds every value the voxel takes part in.
void dilatedRanges(const Volume& volume, int reach, int threads, std::vector<float>& lo, std::vector<float>& hi) {
    const glm::ivec3 n = volume.dims();
    const std::size_t count = std::size_t(volume.voxelCount());
    lo.resize(count);
    hi.resize(count);
    visitVoxelGrid(volume, [&](const auto& grid) {
        parallelFor(threads, n.z, 1, [&](int k, int) {
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const std::size_t v = volume.index(i, j, k);
                    lo[v] = hi[v] = static_cast<float>(grid.mapping.apply(grid.stored(i, j, k)));
                }
        });
    });
    const std::size_t strides[3] = {1, std::size_t(n.x), std::size_t(n.x) * n.y};
    for (int axis = 0; axis < 3; ++axis) {
        const int length = n[axis];
        const std::size_t stride = strides[axis];
        // Lines along `axis`: every voxel whose coordinate on that axis is 0.
        const int other0 = axis == 0 ? 1 : 0, other1 = axis == 2 ? 1 : 2;
        const int lines = n[other0] * n[other1];
        parallelFor(threads, lines, 64, [&](int line, int) {
            glm::ivec3 start(0);
            start[other0] = line % n[other0];
            start[other1] = line / n[other0];
            const std::size_t base = volume.index(start.x, start.y, start.z);
            std::vector<float> l(length), h(length);
            for (int t = 0; t < length; ++t) {
                float a = std::numeric_limits<float>::infinity(), b = -a;
                for (int u = std::max(0, t - reach); u <= std::min(length - 1, t + reach); ++u) {
                    a = std::min(a, lo[base + u * stride]);
                    b = std::max(b, hi[base + u * stride]);
                }
                l[t] = a;
                h[t] = b;
            }
            for (int t = 0; t < length; ++t) {
                lo[base + t * stride] = l[t];
                hi[base + t * stride] = h[t];
            }
        });
    }
}

// The largest alpha over value ranges, in O(1) a query: a sparse table of maxima over the TF table's value entries
// (each the largest over every gradient row and f'' row, TfTable::maxAlphaPerValue). The entries asked about are
// those TfTable::maxAlphaOver reads.
class RangeMaxAlpha {
public:
    explicit RangeMaxAlpha(const TfTable& t) : table_(t) {
        levels_.push_back(t.maxAlphaPerValue());
        for (int width = 1; 2 * width <= t.valueCount; width *= 2) {
            const std::vector<float>& prev = levels_.back();
            std::vector<float> next(t.valueCount - 2 * width + 1);
            for (std::size_t i = 0; i < next.size(); ++i) next[i] = std::max(prev[i], prev[i + width]);
            levels_.push_back(std::move(next));
        }
    }
    float over(double lo, double hi) const {
        const TfTable& t = table_;
        if (!(t.valueStep() > 0)) return levels_.back()[0];
        const int i0 = std::clamp(static_cast<int>(std::floor((lo - t.valueMin) / t.valueStep())), 0, t.valueCount - 1);
        const int i1 = std::clamp(static_cast<int>(std::ceil((hi - t.valueMin) / t.valueStep())), 0, t.valueCount - 1);
        int k = 0;
        while ((2 << k) <= i1 - i0 + 1) ++k;
        return std::max(levels_[k][i0], levels_[k][i1 - (1 << k) + 1]);
    }

private:
    const TfTable& table_;
    std::vector<std::vector<float>> levels_;
};

// The emphasis table counts: switching boundary emphasis on leaves rgba as it was, but the contributors then need
// their f''.
bool sameTable(const TfTable& a, const TfTable& b) {
    return a.valueCount == b.valueCount && a.gradientCount == b.gradientCount && a.valueMin == b.valueMin &&
           a.valueMax == b.valueMax && a.gradientMax == b.gradientMax && a.rgba == b.rgba &&
           a.emphasis.gradientCount == b.emphasis.gradientCount &&
           a.emphasis.secondDerivativeCount == b.emphasis.secondDerivativeCount &&
           a.emphasis.secondDerivativeMax == b.emphasis.secondDerivativeMax && a.emphasis.rgba == b.emphasis.rgba;
}

}  // namespace

Image SplatRenderer::render(const Scene& scene, const Camera& camera, const RenderSettings& settings,
                            RenderStats& stats) {
    VS_CHECK_GT(settings.width, 0);
    VS_CHECK_GT(settings.height, 0);
    if (settings.mode != CompositeMode::Composite)
        throw UsageError("the splat renderer composites only: use --mode composite");
    const Volume& volume = scene.volume();
    const VolumeGeometry& g = volume.geometry();
    const int threads = resolveThreadCount(settings.threads);
    const TfTable& table = scene.tfTable();
    const bool emphasis = table.usesSecondDerivative();

    // The contributing voxels, rebuilt when the volume or the TF's table changed.
    const bool sameVolume = volume_.lock() == scene.sharedVolume() && volumeAddress_ == &volume;
    if (!sameVolume) {
        const auto start = std::chrono::steady_clock::now();
        dilatedRanges(volume, static_cast<int>(std::ceil(2.0 * options_.radius)), threads, rangeMin_, rangeMax_);
        volume_ = scene.sharedVolume();
        volumeAddress_ = &volume;
        secondDerivative_.clear();
        haveList_ = false;
        stats.addStage("ranges", millisecondsSince(start));
    }
    glm::dvec3 boxMin, boxMax;
    scene.indexBox(boxMin, boxMax);
    if (!haveList_ || !sameTable(table_, table) || boxMin != listBoxMin_ || boxMax != listBoxMax_) {
        const auto start = std::chrono::steady_clock::now();
        // Boundary emphasis (the TF's f'' axis): each kernel carries its voxel's f'', the per-voxel values that
        // shear-warp classifies with and the GL renderers sample, computed once per volume.
        if (emphasis && secondDerivative_.empty()) secondDerivative_ = secondDerivativeVolume(volume);
        const glm::dmat4 worldFromIndex = g.worldFromIndex();
        const RangeMaxAlpha visible(table);
        const glm::ivec3 n = volume.dims();
        // With a crop box, voxels farther than the kernel radius outside it cannot reach a sample rays see.
        glm::dvec3 cropMin, cropMax;
        scene.indexBox(cropMin, cropMax);
        const glm::ivec3 first = glm::max(glm::ivec3(glm::ceil(cropMin - options_.radius)), glm::ivec3(0));
        const glm::ivec3 last = glm::min(glm::ivec3(glm::floor(cropMax + options_.radius)), n - 1);
        std::vector<std::vector<Contributor>> perSlice(n.z);
        visitVoxelGrid(volume, [&](const auto& grid) {
            parallelFor(threads, n.z, 1, [&](int k, int) {
                std::vector<Contributor>& out = perSlice[k];
                if (k < first.z || k > last.z) return;
                for (int j = first.y; j <= last.y; ++j)
                    for (int i = first.x; i <= last.x; ++i) {
                        const std::size_t v = volume.index(i, j, k);
                        if (!(visible.over(rangeMin_[v], rangeMax_[v]) > 0.0f)) continue;
                        Contributor c;
                        c.world = glm::vec3(worldFromIndex * glm::dvec4(i, j, k, 1.0));
                        c.value = float(grid.mapping.apply(grid.stored(i, j, k)));
                        c.gradient = glm::vec3(grid.gridGradient(i, j, k));
                        c.secondDerivative = emphasis ? secondDerivative_[v] : 0.0f;
                        out.push_back(c);
                    }
            });
        });
        contributors_.clear();
        for (const std::vector<Contributor>& slice : perSlice)
            contributors_.insert(contributors_.end(), slice.begin(), slice.end());
        table_ = table;
        listBoxMin_ = boxMin;
        listBoxMax_ = boxMax;
        haveList_ = true;
        stats.addStage("list", millisecondsSince(start));
    }
    stats.extra["contributing_voxels"] = double(contributors_.size());

    // The view: footprint table, slabs, each pixel's ray.
    const auto projectStart = std::chrono::steady_clock::now();
    const double sheetMm = options_.sheetVoxels * g.smallestSpacing();
    const View view = makeView(scene, camera, settings.width, settings.height, sheetMm);
    const glm::dmat3 worldFromIndexLinear =
        g.direction * glm::dmat3(glm::dvec3(g.spacing.x, 0, 0), glm::dvec3(0, g.spacing.y, 0),
                                 glm::dvec3(0, 0, g.spacing.z));
    SplatFootprint footprint;
    footprint.build(glm::dmat3(view.viewFromWorld) * worldFromIndexLinear, options_.radius, options_.sigma, sheetMm);
    const std::vector<PixelRay> rays = pixelRays(scene, camera, view);

    // Project the contributors and bin them by band, each band's list in order of first slab (stable, so the order
    // of sums in a sheet pixel is fixed whatever the thread count).
    std::vector<Projected> projected(contributors_.size());
    std::vector<char> visible(contributors_.size(), 0);
    parallelFor(threads, static_cast<int>(contributors_.size()), 4096, [&](int i, int) {
        visible[i] = project(view, footprint, contributors_[i].world, projected[i]);
        projected[i].contributor = i;
    });
    const int bands = (settings.height + kBandRows - 1) / kBandRows;
    std::vector<std::vector<int>> bandLists(bands);
    for (std::size_t i = 0; i < projected.size(); ++i) {
        if (!visible[i]) continue;
        for (int b = projected[i].y0 / kBandRows; b <= projected[i].y1 / kBandRows; ++b)
            bandLists[b].push_back(static_cast<int>(i));
    }
    parallelFor(threads, bands, 1, [&](int b, int) {
        std::stable_sort(bandLists[b].begin(), bandLists[b].end(),
                         [&](int a, int c) { return projected[a].firstSheet < projected[c].firstSheet; });
    });
    stats.addStage("project", millisecondsSince(projectStart));

    // Lights and shading, as the reference sets them up.
    const Material material = scene.material;
    std::vector<WorldLight> lights;
    double minGradient = 0.0;
    if (material.shade) {
        const glm::dmat3 worldFromView(camera.worldFromView());
        for (const Light& light : scene.lights) {
            const glm::dvec3 d = light.headlight ? worldFromView * light.direction : light.direction;
            lights.push_back({glm::normalize(d), light.color});
        }
        const double maxGradient = volume.stats().maxGradientMagnitude;
        minGradient = maxGradient > 0.0 ? kMinGradientFraction * maxGradient : 0.0;
    }
    const bool tfUsesGradient = table.gradientCount > 1;
    const double unitDistance = scene.unitDistance();
    const double opaque = settings.earlyTermination ? settings.terminationAlpha : options_.opaqueAlpha;

    const auto splatStart = std::chrono::steady_clock::now();
    Image image(settings.width, settings.height);
    const int width = settings.width;
    const int tiles = (width + kTile - 1) / kTile;
    const int channels = emphasis ? 6 : 5;
    std::vector<Counters> counters(threads);
    parallelFor(threads, bands, 1, [&](int band, int worker) {
        if (settings.cancelled()) return;  // the bands left undrawn; thrown below
        Counters& count = counters[worker];
        const int rowBegin = band * kBandRows, rowEnd = std::min(settings.height, rowBegin + kBandRows);
        const int rows = rowEnd - rowBegin;
        // Sheet buffer: weight, weighted value, weighted gradient (and weighted f'' with emphasis), per pixel.
        std::vector<float> sheet(std::size_t(channels) * width * rows, 0.0f);
        std::vector<FrontToBack> pixels(std::size_t(width) * rows);
        std::vector<char> tileOpaque(tiles, 0);
        const std::vector<int>& list = bandLists[band];
        std::vector<int> active;
        std::size_t next = 0;
        int opaqueTiles = 0;
        for (int s = 0; s < view.sheets && opaqueTiles < tiles; ++s) {
            while (next < list.size() && projected[list[next]].firstSheet <= s) active.push_back(list[next++]);
            std::size_t kept = 0;
            int dirtyBegin = width, dirtyEnd = -1;
            for (const int index : active) {
                const Projected& p = projected[index];
                if (p.lastSheet < s) continue;
                active[kept++] = index;
                bool hidden = true;
                for (int t = p.x0 / kTile; t <= p.x1 / kTile && hidden; ++t) hidden = tileOpaque[t];
                if (hidden) {
                    ++count.occluded;
                    continue;
                }
                ++count.splats;
                const Contributor& c = contributors_[p.contributor];
                dirtyBegin = std::min(dirtyBegin, p.x0);
                dirtyEnd = std::max(dirtyEnd, p.x1);
                rasterize(footprint, view, p, s, rowBegin, rowEnd, [&](int x, int y, float w) {
                    float* e = sheet.data() + (std::size_t(y - rowBegin) * width + x) * channels;
                    e[0] += w;
                    e[1] += w * c.value;
                    e[2] += w * c.gradient.x;
                    e[3] += w * c.gradient.y;
                    e[4] += w * c.gradient.z;
                    if (emphasis) e[5] += w * c.secondDerivative;
                    ++count.footprintPixels;
                });
            }
            active.resize(kept);
            if (dirtyEnd < dirtyBegin) continue;

            // Classify, shade and composite the sheet; clear what was written.
            const double front = view.sheetFront + s * sheetMm, back = front + sheetMm;
            for (int y = rowBegin; y < rowEnd; ++y)
                for (int x = dirtyBegin; x <= dirtyEnd; ++x) {
                    float* e = sheet.data() + (std::size_t(y - rowBegin) * width + x) * channels;
                    const float w = e[0];
                    if (!(w > 0.0f)) continue;
                    const glm::dvec3 weighted(e[2], e[3], e[4]);
                    const double value = double(e[1]) / w;
                    // f'' normalized as the value is: the kernels' reconstruction of the per-voxel f'', as the
                    // reference interpolates the same per-voxel values trilinearly (VoxelGrid::secondDerivative).
                    const double secondDerivative = emphasis ? double(e[5]) / w : 0.0;
                    std::fill(e, e + channels, 0.0f);
                    FrontToBack& pixel = pixels[std::size_t(y - rowBegin) * width + x];
                    if (pixel.alpha >= opaque) continue;
                    const PixelRay& ray = rays[std::size_t(y) * width + x];
                    const double overlap = std::min<double>(back, ray.depthOut) - std::max<double>(front, ray.depthIn);
                    if (!(overlap > 0.0)) continue;
                    ++count.classified;
                    const glm::dvec3 gradient = weighted / double(w);
                    const glm::dvec4 classified =
                        table.lookup(value, tfUsesGradient ? gradientMagnitude(gradient) : 0.0, secondDerivative);
                    if (!(classified.a > 0.0)) continue;
                    const double alpha = opacityCorrection(classified.a, overlap * ray.lengthPerDepth, unitDistance);
                    glm::dvec3 rgb(classified);
                    if (material.shade) {
                        glm::dvec3 shaded(0.0);
                        for (const WorldLight& light : lights)
                            shaded += shadeBlinnPhong(rgb, gradient, minGradient, light.toLight,
                                                      glm::dvec3(ray.toEye), light.color, material);
                        rgb = shaded;
                    }
                    pixel.add(premultiply(rgb, alpha));
                }
            // Tiles that became opaque.
            for (int t = dirtyBegin / kTile; t <= dirtyEnd / kTile; ++t) {
                if (tileOpaque[t]) continue;
                bool all = true;
                const int xEnd = std::min(width, (t + 1) * kTile);
                for (int y = 0; y < rows && all; ++y)
                    for (int x = t * kTile; x < xEnd && all; ++x) all = pixels[std::size_t(y) * width + x].alpha >= opaque;
                if (all) {
                    tileOpaque[t] = 1;
                    ++opaqueTiles;
                }
            }
        }
        for (int y = rowBegin; y < rowEnd; ++y)
            for (int x = 0; x < width; ++x) {
                const FrontToBack& pixel = pixels[std::size_t(y - rowBegin) * width + x];
                image.at(x, y) = glm::dvec4(pixel.over(scene.background), pixel.alpha);
            }
    });
    settings.throwIfCancelled();
    Counters total;
    for (const Counters& c : counters) {
        total.classified += c.classified;
        total.occluded += c.occluded;
        total.splats += c.splats;
        total.footprintPixels += c.footprintPixels;
    }
    stats.addStage("splat", millisecondsSince(splatStart));
    stats.samplesTaken += total.classified;
    stats.samplesSkipped += total.occluded;
    stats.extra["sheets"] = view.sheets;
    stats.extra["footprint_splats"] = double(total.splats);
    stats.extra["occluded_splats"] = double(total.occluded);
    stats.extra["footprint_pixels"] = double(total.footprintPixels);
    stats.extra["samples_per_pixel"] = double(total.classified) / (double(settings.width) * settings.height);
    return image;
}

double SplatRenderer::splattedIntegral(const Scene& scene, const Camera& camera, int width, int height,
                                       const glm::ivec3& voxel) {
    const VolumeGeometry& g = scene.volume().geometry();
    const double sheetMm = options_.sheetVoxels * g.smallestSpacing();
    const View view = makeView(scene, camera, width, height, sheetMm);
    const glm::dmat3 worldFromIndexLinear =
        g.direction * glm::dmat3(glm::dvec3(g.spacing.x, 0, 0), glm::dvec3(0, g.spacing.y, 0),
                                 glm::dvec3(0, 0, g.spacing.z));
    SplatFootprint footprint;
    footprint.build(glm::dmat3(view.viewFromWorld) * worldFromIndexLinear, options_.radius, options_.sigma, sheetMm);
    Projected p;
    if (!project(view, footprint, glm::vec3(g.worldFromIndex() * glm::dvec4(glm::dvec3(voxel), 1.0)), p)) return 0.0;
    double sum = 0.0;
    for (int s = p.firstSheet; s <= p.lastSheet; ++s)
        rasterize(footprint, view, p, s, 0, height, [&](int, int, float w) { sum += w; });
    return sum / (double(p.pixelsPerMm) * p.pixelsPerMm);
}

}  // namespace volscope
