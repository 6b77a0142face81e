// View-aligned 3D-texture slicing and pre-integrated classification.
//
// CPU (label cpu): the proxy geometry of core/proxy_slices.h (planes through a corner or along an edge, views along
// an axis, a box one voxel thick, convexity and order, the slabs' polygons integrating to the box's volume, shared
// faces cut bit-identically), the vertex-shader proxy's rule (pathPolygon) against those polygons, and the
// pre-integration table of core/preintegration.h against analytic answers and against its O(N^3) reference.
// GL (labels gl;egl and gl;osmesa, once per backend; a backend this machine lacks skips with a message): the slicing
// renderer against Beer-Lambert and the double-precision reference, its convergence as the slices get denser, both
// blend orders, both skips on and off, pre-integration in it and in the ray-marcher, perspective off the axis, the
// 8-bit target, the vertex-shader proxy against the CPU's polygons and the reference. Images are small (<= 64x64):
// llvmpipe on two cores is slow.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <glad/gl.h>
#include <gtest/gtest.h>

#include "core/camera.h"
#include "core/error.h"
#include "core/image.h"
#include "core/optics.h"
#include "core/preintegration.h"
#include "core/proxy_slices.h"
#include "core/scene.h"
#include "io/preset_io.h"
#include "io/volume_reader.h"
#include "render/gl/gl_objects.h"
#include "render/gl/raymarch_renderer.h"
#include "render/gl/shader_library.h"
#include "render/gl/slicing_renderer.h"
#include "render/reference/reference_renderer.h"
#include "test_scenes.h"
#include "test_support.h"

namespace volscope {
namespace {

using gl::GlBackend;
using namespace test;

// --- Proxy geometry -----------------------------------------------------------------------------------------------

// Twice the signed area of the polygon projected on the plane perpendicular to `normal` (index space).
double polygonArea(const SlicePolygon& p, const glm::dvec3& normal) {
    glm::dvec3 sum(0.0);
    for (int i = 0; i < p.count; ++i) sum += glm::cross(p.vertices[i], p.vertices[(i + 1) % p.count]);
    return 0.5 * std::abs(glm::dot(sum, glm::normalize(normal)));
}

// Every vertex on the plane and on the box's surface; consecutive edges all turn the same way (convex, in order).
void expectValidPolygon(const SlicePolygon& p, const DepthFunction& depth, double planeDepth, const glm::dvec3& lo,
                        const glm::dvec3& hi) {
    ASSERT_TRUE(p.count == 0 || (p.count >= 3 && p.count <= 6)) << p.count;
    const double scale = glm::length(hi - lo) * glm::length(depth.gradient);
    for (int i = 0; i < p.count; ++i) {
        const glm::dvec3& v = p.vertices[i];
        EXPECT_NEAR(depth(v), planeDepth, 1e-12 * std::max(1.0, scale));
        int onFace = 0;
        for (int a = 0; a < 3; ++a) {
            EXPECT_GE(v[a], lo[a] - 1e-12);
            EXPECT_LE(v[a], hi[a] + 1e-12);
            onFace += (std::abs(v[a] - lo[a]) < 1e-12 || std::abs(v[a] - hi[a]) < 1e-12) ? 1 : 0;
        }
        EXPECT_GE(onFace, 1) << "vertex inside the box";
    }
    double sign = 0.0;
    for (int i = 0; i < p.count; ++i) {
        const glm::dvec3 e0 = p.vertices[(i + 1) % p.count] - p.vertices[i];
        const glm::dvec3 e1 = p.vertices[(i + 2) % p.count] - p.vertices[(i + 1) % p.count];
        const double turn = glm::dot(glm::cross(e0, e1), depth.gradient);
        EXPECT_NE(turn, 0.0) << "three vertices in a line";
        if (sign == 0.0) sign = turn;
        EXPECT_GT(turn * sign, 0.0) << "not convex or out of order at vertex " << i;
    }
}

TEST(ProxySlices, ViewAlongAnAxisCutsRectanglesAndTheFaceItself) {
    const glm::dvec3 lo(0.0), hi(2.0, 3.0, 4.0);
    const DepthFunction depth{{0.0, 0.0, 1.0}, 0.0};
    for (double d : {0.0, 1.0, 2.5, 4.0}) {  // 0 and 4: the plane is a face
        const SlicePolygon p = intersectPlaneBox(depth, d, lo, hi);
        ASSERT_EQ(p.count, 4) << d;
        expectValidPolygon(p, depth, d, lo, hi);
        EXPECT_DOUBLE_EQ(polygonArea(p, depth.gradient), 6.0);
    }
    EXPECT_EQ(intersectPlaneBox(depth, -1e-9, lo, hi).count, 0);
    EXPECT_EQ(intersectPlaneBox(depth, 4.0 + 1e-9, lo, hi).count, 0);
}

TEST(ProxySlices, PlanesThroughCornersAndAlongEdges) {
    const glm::dvec3 lo(0.0), hi(1.0);
    // Along the diagonal (1,1,1): a corner alone (no area), the triangle through three corners, the regular
    // hexagon, the other triangle, the far corner.
    const DepthFunction diagonal{{1.0, 1.0, 1.0}, 0.0};
    const int counts[] = {0, 3, 6, 3, 0};
    const double areas[] = {0.0, std::sqrt(3.0) / 2.0, 3.0 * std::sqrt(3.0) / 4.0, std::sqrt(3.0) / 2.0, 0.0};
    const double depths[] = {0.0, 1.0, 1.5, 2.0, 3.0};
    for (int n = 0; n <= 4; ++n) {
        const double at = depths[n];
        const SlicePolygon p = intersectPlaneBox(diagonal, at, lo, hi);
        EXPECT_EQ(p.count, counts[n]) << "depth " << at;
        expectValidPolygon(p, diagonal, at, lo, hi);
        EXPECT_NEAR(polygonArea(p, diagonal.gradient), areas[n], 1e-12) << "depth " << at;
    }
    // Along (1,1,0): depth 0 touches the edge x = y = 0 only (no area); depth 1 holds two opposite edges (a
    // rectangle of sqrt 2 by 1); depth 2 the far edge.
    const DepthFunction edgeOn{{1.0, 1.0, 0.0}, 0.0};
    EXPECT_EQ(intersectPlaneBox(edgeOn, 0.0, lo, hi).count, 0);
    EXPECT_EQ(intersectPlaneBox(edgeOn, 2.0, lo, hi).count, 0);
    const SlicePolygon p = intersectPlaneBox(edgeOn, 1.0, lo, hi);
    ASSERT_EQ(p.count, 4);
    expectValidPolygon(p, edgeOn, 1.0, lo, hi);
    EXPECT_NEAR(polygonArea(p, edgeOn.gradient), std::sqrt(2.0), 1e-12);
    // A flat box has no area; a box one voxel thick does.
    EXPECT_EQ(intersectPlaneBox(diagonal, 0.5, glm::dvec3(0.0), glm::dvec3(1.0, 1.0, 0.0)).count, 0);
}

// The slabs' polygons integrate to the box's volume (midpoint rule over the depth: sum of area * spacing / |grad|),
// for random views of an ordinary box and of one a voxel thick; the error is the midpoint rule's, O(spacing^2).
TEST(ProxySlices, SlabsIntegrateToTheBoxVolume) {
    std::mt19937 random(7);
    std::normal_distribution<double> normal;
    struct Box {
        glm::dvec3 lo, hi;
    };
    const Box boxes[] = {{glm::dvec3(-0.5), glm::dvec3(9.5, 6.5, 4.5)}, {glm::dvec3(-0.5), glm::dvec3(15.5, 11.5, 0.5)}};
    for (const Box& box : boxes) {
        const glm::dvec3 extent = box.hi - box.lo;
        const double volume = extent.x * extent.y * extent.z;
        for (int trial = 0; trial < 20; ++trial) {
            const DepthFunction depth{glm::normalize(glm::dvec3(normal(random), normal(random), normal(random))), 3.0};
            const SliceStack stack = sliceStack(depth, box.lo, box.hi, 0.01, -1e9);
            double sum = 0.0;
            for (int k = 0; k < stack.count; ++k) {
                const SlicePolygon p = intersectPlaneBox(depth, stack.depth(k), box.lo, box.hi);
                expectValidPolygon(p, depth, stack.depth(k), box.lo, box.hi);
                sum += polygonArea(p, depth.gradient) * stack.spacing;
            }
            // Midpoint rule on a piecewise-quadratic area: relative error ~ (spacing / thickness)^2.
            EXPECT_NEAR(sum, volume, 2e-3 * volume) << "trial " << trial;
        }
    }
}

TEST(ProxySlices, BoxesSharingAFaceCutItIdentically) {
    const DepthFunction depth{glm::normalize(glm::dvec3(0.3, -0.7, 0.64)), 10.0};
    const glm::dvec3 a0(-0.5), a1(7.5, 7.5, 7.5), b0(7.5, -0.5, -0.5), b1(15.5, 7.5, 7.5);
    const std::vector<std::array<glm::dvec3, 2>> both = {{a0, a1}, {b0, b1}};
    const SliceStack stack = sliceStack(depth, a0, b1, 0.37, -1e9);
    int shared = 0;
    for (int k = 0; k < stack.count; ++k) {
        const SlicePolygon pa = intersectPlaneBox(depth, stack.depth(k), a0, a1);
        const SlicePolygon pb = intersectPlaneBox(depth, stack.depth(k), b0, b1);
        for (int i = 0; i < pa.count; ++i) {
            if (pa.vertices[i].x != 7.5) continue;
            bool found = false;
            for (int j = 0; j < pb.count; ++j) found = found || pb.vertices[j] == pa.vertices[i];
            EXPECT_TRUE(found) << "plane " << k << ": a vertex on the shared face differs between the boxes";
            ++shared;
        }
    }
    EXPECT_GT(shared, 10);
    // The triangles: every vertex carries its plane, planes come in the order asked for.
    for (bool frontToBack : {true, false}) {
        const ProxyGeometry g = proxySlices(depth, stack, both, frontToBack);
        ASSERT_EQ(g.firstVertex.size(), g.planeOfBatch.size() + 1);
        EXPECT_EQ(g.vertices.size() % 3, 0u);
        for (std::size_t n = 0; n < g.planeOfBatch.size(); ++n) {
            if (n > 0) {
                EXPECT_EQ(g.planeOfBatch[n] > g.planeOfBatch[n - 1], frontToBack);
            }
            for (int v = g.firstVertex[n]; v < g.firstVertex[n + 1]; ++v)
                EXPECT_EQ(g.vertices[std::size_t(v)].w, float(g.planeOfBatch[n]));
        }
    }
}

TEST(ProxySlices, StackCoversTheDepthRange) {
    const DepthFunction depth{{0.0, 0.0, 1.0}, 100.0};
    const SliceStack stack = sliceStack(depth, glm::dvec3(0.0), glm::dvec3(1.0, 1.0, 10.0), 0.3, -1e9);
    EXPECT_DOUBLE_EQ(stack.front, 100.0);
    EXPECT_EQ(stack.count, 34);  // ceil(10 / 0.3)
    EXPECT_GE(stack.front + stack.count * stack.spacing, 110.0);
    const SliceStack clipped = sliceStack(depth, glm::dvec3(0.0), glm::dvec3(1.0, 1.0, 10.0), 0.3, 105.0);
    EXPECT_DOUBLE_EQ(clipped.front, 105.0);
    EXPECT_EQ(clipped.count, 17);
    EXPECT_EQ(depthFromIndex(glm::dmat4(1.0))(glm::dvec3(1.0, 2.0, -3.0)), 3.0);
}

// Rezk-Salama & Kolb's paths (pathPolygon, which shaders/slice_proxy.vert mirrors) make the CPU's polygon: the same
// area in their slot order (a wrong order folds the ring and changes its area) and the same corners, for views along
// an axis (planes through faces too), at 45 degrees, along a diagonal (planes through corners and edges), 1e-6
// degree off an axis, at random, and for a box one voxel thick. A face 1e-6 degree off the plane makes the polygon
// ill-conditioned: a rounding of 1e-16 in a depth moves a vertex by 1e-16 / sin(1e-6 degree) ~ 6e-9 along that face,
// and the two algorithms round depths differently. So the area is held between the CPU's areas at the plane and
// 1e-12 of the box's size in front of and behind it (plus 1e-12 of its square), which is tight where the problem is
// well-conditioned; the vertices are compared (to 1e-9 of the size) where every axis is at least 1e-3 off the plane.
TEST(ProxySlices, PathPolygonIsTheCpuPolygon) {
    std::vector<glm::dvec3> views = {{0, 0, 1}, {0, 0, -1}, {1, 0, 0}, {0, -1, 0}, {1, 1, 0}, {1, 0, -1},
                                     {1, 1, 1}, {-1, 1, -1}, {1, -1, 1}};
    const double tiny = 1e-6 * std::acos(-1.0) / 180.0;  // 1e-6 degree
    views.push_back({0.0, std::sin(tiny), std::cos(tiny)});
    views.push_back({std::sin(tiny), -std::sin(tiny), -std::cos(tiny)});
    views.push_back(glm::dvec3(std::cos(tiny), 0.0, std::sin(tiny)));
    std::mt19937 random(11);
    std::normal_distribution<double> normal;
    for (int n = 0; n < 40; ++n) views.push_back({normal(random), normal(random), normal(random)});
    const std::array<glm::dvec3, 2> boxes[] = {{glm::dvec3(0.0), glm::dvec3(1.0)},
                                               {glm::dvec3(-0.5), glm::dvec3(6.5, 4.5, 8.5)},
                                               {glm::dvec3(-0.5), glm::dvec3(40.5, 30.5, 0.5)}};
    int polygons = 0;
    for (const auto& [lo, hi] : boxes) {
        const double size = glm::length(hi - lo), delta = 1e-12 * size;
        for (const glm::dvec3& view : views) {
            const DepthFunction depth{glm::normalize(view), 2.5};
            const glm::dvec3 g = glm::abs(depth.gradient);
            const bool wellConditioned = std::min({g.x, g.y, g.z}) > 1e-3;
            std::vector<double> planes;
            for (int corner = 0; corner < 8; ++corner)  // through every corner
                planes.push_back(depth(glm::dvec3((corner & 1) ? hi.x : lo.x, (corner & 2) ? hi.y : lo.y,
                                                  (corner & 4) ? hi.z : lo.z)));
            const SliceStack stack = sliceStack(depth, lo, hi, glm::length(hi - lo) / 23.0, -1e9);
            for (int k = 0; k < stack.count; ++k) planes.push_back(stack.depth(k));
            planes.push_back(stack.front - 0.1);  // outside: no area
            planes.push_back(stack.front + stack.count * stack.spacing + 0.1);
            for (double plane : planes) {
                const SlicePolygon cpu = intersectPlaneBox(depth, plane, lo, hi);
                const SlicePolygon path = pathPolygon(depth, plane, lo, hi);
                ASSERT_EQ(path.count, 6);
                const double area = polygonArea(path, depth.gradient), cpuArea = polygonArea(cpu, depth.gradient);
                const double before = polygonArea(intersectPlaneBox(depth, plane - delta, lo, hi), depth.gradient);
                const double after = polygonArea(intersectPlaneBox(depth, plane + delta, lo, hi), depth.gradient);
                EXPECT_GE(area, std::min({cpuArea, before, after}) - delta * size);
                EXPECT_LE(area, std::max({cpuArea, before, after}) + delta * size)
                    << "view " << view.x << "," << view.y << "," << view.z << " plane " << plane;
                for (int i = 0; i < 6; ++i) {
                    const glm::dvec3& v = path.vertices[std::size_t(i)];
                    if (cpu.count > 0) {
                        EXPECT_NEAR(depth(v), plane, delta);
                    }
                    EXPECT_TRUE(glm::all(glm::greaterThanEqual(v, lo)) && glm::all(glm::lessThanEqual(v, hi)));
                }
                if (cpu.count == 0) continue;
                ++polygons;
                if (!wellConditioned) continue;
                auto near = [&](const glm::dvec3& v, const SlicePolygon& in) {
                    for (int i = 0; i < in.count; ++i)
                        if (glm::length(in.vertices[std::size_t(i)] - v) <= 1e-9 * size) return true;
                    return false;
                };
                for (int i = 0; i < cpu.count; ++i)
                    EXPECT_TRUE(near(cpu.vertices[std::size_t(i)], path)) << "a CPU corner is missing, plane " << plane;
                for (int i = 0; i < 6; ++i)
                    EXPECT_TRUE(near(path.vertices[std::size_t(i)], cpu)) << "a corner too many, plane " << plane;
            }
        }
    }
    EXPECT_GT(polygons, 1000);
    // The far face of a view along an axis (where the dotted edges' ends matter) and the face at the front.
    const DepthFunction alongZ{{0.0, 0.0, 1.0}, 0.0};
    for (double d : {0.0, 4.0}) {
        const SlicePolygon face = pathPolygon(alongZ, d, glm::dvec3(0.0), glm::dvec3(2.0, 3.0, 4.0));
        EXPECT_DOUBLE_EQ(polygonArea(face, alongZ.gradient), 6.0) << d;
    }
    EXPECT_EQ(parseSliceProxy("vertex"), SliceProxy::VertexShader);
    EXPECT_EQ(parseSliceProxy("cpu"), SliceProxy::Cpu);
    EXPECT_FALSE(parseSliceProxy("gpu"));
}

// --- Pre-integration ------------------------------------------------------------------------------------------------

TfTable tableOf(const TransferFunction& tf, double lo, double hi, double unit, int count = 4096) {
    return rasterize(tf, lo, hi, 0.0, unit, count, 1);
}

TEST(Preintegration, ConstantTfIsBeerLambertEverywhere) {
    const glm::dvec3 rgb(0.2, 0.5, 0.9);
    const TfTable table = tableOf(constantTf(0.3, rgb), 0.0, 100.0, 2.0);
    const PreintegrationTable pre = preintegrate(table, 0.7, 64);
    const double expected = 1.0 - std::pow(1.0 - 0.3, 0.7 / 2.0);
    double worst = 0.0;
    for (int b = 0; b < pre.size; ++b)
        for (int f = 0; f < pre.size; ++f) {
            const glm::dvec4 e = pre.entry(f, b);
            worst = std::max({worst, std::abs(e.a - expected), glm::length(glm::dvec3(e) - rgb * expected)});
        }
    // Sub-segments composited in double: exact to rounding (float table entries are not involved: alpha is 0.3).
    EXPECT_LT(worst, 1e-7) << worst;
    // Twice the length is two segments composited.
    const glm::dvec4 one = pre.lookup(10.0, 60.0), two = rescaleSegment(one, 0.7, 1.4);
    FrontToBack acc;
    acc.add(one);
    acc.add(one);
    EXPECT_NEAR(two.a, acc.alpha, 1e-12);
    EXPECT_NEAR(two.r, acc.color.r, 1e-12);
}

// s_f == s_b is a point sample: exactly the ray-marcher's opacity-corrected sample of the TF there.
TEST(Preintegration, EqualEndsAreThePointSampleAndTheLimitIsContinuous) {
    const TfTable table = tableOf(mlCompositeTf(), 0.0, 1.0, 0.05);
    const double length = 0.02;
    const PreintegrationTable pre = preintegrate(table, length, 129);
    for (int i = 0; i < pre.size; i += 8) {
        const double s = pre.valueMin + i * pre.valueStep();
        const glm::dvec4 c = table.lookup(s, 0.0);
        const double alpha = opacityCorrection(c.a, length, table.unitDistance);
        const glm::dvec4 e = pre.entry(i, i);
        EXPECT_NEAR(e.a, alpha, 1e-14) << s;
        EXPECT_NEAR(e.g, c.g * alpha, 1e-14) << s;
    }
    // Next to the diagonal, entries differ from the point sample by at most what the TF changes over the gap: its
    // steepest opacity slope is 0.375 per unit value, and alpha' = 1 - (1 - alpha)^r (r = length / unitDistance)
    // changes by r (1 - alpha)^(r - 1) per unit alpha, at most r 0.6^(r - 1) for its largest alpha of 0.4.
    const double r = length / table.unitDistance;
    for (int i = 10; i < 118; i += 9) {
        const glm::dvec4 diag = pre.entry(i, i), next = pre.entry(i, i + 1);
        EXPECT_LE(std::abs(next.a - diag.a), 0.375 * pre.valueStep() * r * std::pow(0.6, r - 1.0) + 1e-12) << i;
    }
}

// Extinction linear in the value: alpha(s) = 1 - exp(-unit (p + q s)). The segment's opacity is then exact:
// 1 - exp(-L (p + q (s_f + s_b) / 2)), the same both ways; the dense TF table's interpolation is the only error.
TEST(Preintegration, LinearExtinctionHasTheAnalyticOpacity) {
    const double p = 0.5, q = 4.0, unit = 0.1, length = 0.25;
    TransferFunction tf;
    for (int n = 0; n <= 400; ++n) {
        const double s = n / 400.0;
        tf.opacityPoints.push_back({s, 1.0 - std::exp(-unit * (p + q * s))});
    }
    tf.colorPoints = {{0.0, glm::dvec3(0.7)}, {1.0, glm::dvec3(0.7)}};
    const PreintegrationTable pre = preintegrate(tableOf(tf, 0.0, 1.0, unit), length, 65);
    double worst = 0.0;
    for (int b = 0; b < pre.size; b += 4)
        for (int f = 0; f < pre.size; f += 4) {
            const double sf = f * pre.valueStep(), sb = b * pre.valueStep();
            const double expected = 1.0 - std::exp(-length * (p + q * 0.5 * (sf + sb)));
            const glm::dvec4 e = pre.entry(f, b);
            worst = std::max(worst, std::abs(e.a - expected));
            EXPECT_NEAR(e.a, pre.entry(b, f).a, 1e-12);           // opacity does not depend on direction
            EXPECT_NEAR(e.r, double(0.7f) * e.a, 1e-12);  // constant colour (a float table entry): c * opacity
        }
    // 1e-6: the 4096-entry table interpolates alpha linearly where 1 - exp is convex (curvature ~ (unit q)^2,
    // spacing 1/4096: 1e-8), and the sub-segment midpoint rule on a linear extinction is exact.
    EXPECT_LT(worst, 1e-6);
}

TEST(Preintegration, ThinFeatureBetweenSamplesIsSeen) {
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {0.49, 0.0}, {0.5, 0.8}, {0.51, 0.0}, {1.0, 0.0}};
    tf.colorPoints = {{0.0, glm::dvec3(1.0)}, {1.0, glm::dvec3(1.0)}};
    const TfTable table = tableOf(tf, 0.0, 1.0, 1.0);
    const PreintegrationTable pre = preintegrate(table, 1.0, 257);
    EXPECT_EQ(table.lookup(0.2, 0.0).a, 0.0);
    EXPECT_EQ(table.lookup(0.8, 0.0).a, 0.0);
    // The ramp's integral: 0.8 peak over 0.02 wide, a fraction 0.02 / 0.6 of the segment: roughly 0.8 * 0.5 * 0.033.
    const double a = pre.lookup(0.2, 0.8).a;
    EXPECT_GT(a, 0.01);
    EXPECT_LT(a, 0.03);
    EXPECT_NEAR(pre.lookup(0.8, 0.2).a, a, 1e-12);
}

// The O(N^2) table against the O(N^3) sequential composite it replaces, on a TF of sharp spikes (a table entry wide,
// up to alpha 0.98, colours changing across them) and segments from a tenth to 5x the unit distance (entries from
// nearly transparent to nearly opaque). Both use the same sub-segments; only the order of rounding differs, so
// 1e-12 is asked (the brief's bound was 1e-6). The thread count does not change a bit.
TEST(Preintegration, FastTableMatchesTheSequentialReference) {
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}};
    std::mt19937 random(5);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (int spike = 1; spike <= 12; ++spike) {
        const double at = spike / 13.0, width = 0.004 + 0.01 * uniform(random);
        tf.opacityPoints.push_back({at - width, 0.02 * uniform(random)});
        tf.opacityPoints.push_back({at, 0.5 + 0.48 * uniform(random)});
        tf.opacityPoints.push_back({at + width, 0.02 * uniform(random)});
    }
    tf.opacityPoints.push_back({1.0, 0.0});
    for (int n = 0; n <= 8; ++n)
        tf.colorPoints.push_back({n / 8.0, glm::dvec3(uniform(random), uniform(random), uniform(random))});
    const TfTable table = tableOf(tf, 0.0, 1.0, 0.5);
    for (double length : {0.05, 0.5, 2.5}) {
        const PreintegrationTable fast = preintegrate(table, length, 97);
        const PreintegrationTable slow = preintegrateReference(table, length, 97);
        double worst = 0.0, largest = 0.0;
        for (std::size_t i = 0; i < fast.rgba.size(); ++i) {
            const glm::dvec4 d = glm::abs(fast.rgba[i] - slow.rgba[i]);
            worst = std::max({worst, d.r, d.g, d.b, d.a});
            largest = std::max(largest, slow.rgba[i].a);
        }
        std::printf("[ preint   ] L %.2f: fast vs reference max |difference| %.3g (largest alpha %.4f)\n", length,
                    worst, largest);
        EXPECT_LT(worst, 1e-12) << "length " << length;
        EXPECT_GT(largest, 0.1);
        const PreintegrationTable one = preintegrate(table, length, 97, 1), three = preintegrate(table, length, 97, 3);
        EXPECT_TRUE(one.rgba == fast.rgba && three.rgba == fast.rgba) << "the table depends on the thread count";
    }
}

// An opaque TF entry (alpha 1, tau = inf) makes the segments through it opaque, with no NaN.
TEST(Preintegration, OpaqueEntriesAreOpaqueNotNan) {
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {0.4, 0.0}, {0.45, 1.0}, {0.55, 1.0}, {0.6, 0.0}, {1.0, 0.0}};
    tf.colorPoints = {{0.0, glm::dvec3(0.2)}, {1.0, glm::dvec3(0.8)}};
    const PreintegrationTable pre = preintegrate(tableOf(tf, 0.0, 1.0, 1.0), 0.5, 65);
    for (const glm::dvec4& e : pre.rgba) ASSERT_FALSE(std::isnan(e.r + e.g + e.b + e.a));
    EXPECT_EQ(pre.lookup(0.5, 0.5).a, 1.0);
    EXPECT_EQ(pre.lookup(0.1, 0.9).a, 1.0);
    EXPECT_EQ(pre.lookup(0.9, 0.1).a, 1.0);
    EXPECT_EQ(pre.lookup(0.1, 0.2).a, 0.0);
}

TEST(Preintegration, GradientTfIsRefused) {
    TransferFunction tf = mlCompositeTf();
    tf.gradientOpacityPoints = {{0.0, 0.0}, {1.0, 1.0}};
    const TfTable table = rasterize(tf, 0.0, 1.0, 1.0, 1.0, 64, 8);
    const std::string message = thrown<UsageError>([&] { preintegrate(table, 1.0); });
    EXPECT_NE(message.find("1D"), std::string::npos) << message;
}

// --- The slicing renderer, per backend ------------------------------------------------------------------------------

std::string describe(const ImageDifference& d) {
    char s[128];
    std::snprintf(s, sizeof s, "RMSE %.3g, max %.3g, SSIM %.5f", d.rmse, d.maxAbs, d.ssim);
    return s;
}

Image referenceImage(const Scene& scene, const Camera& camera, const RenderSettings& settings) {
    ReferenceRenderer reference;
    RenderStats stats;
    return reference.render(scene, camera, settings, stats);
}

std::shared_ptr<const Volume> ctHead() {
    static std::shared_ptr<const Volume> volume = [] {
        for (std::filesystem::path p : {std::filesystem::path(VOLSCOPE_SOURCE_DIR) / "data/Cranium.inv3",
                                        std::filesystem::path("/usr/share/doc/invesalius-examples/examples/Cranium.inv3")})
            if (std::filesystem::exists(p)) return std::make_shared<const Volume>(readVolume(p));
        return std::shared_ptr<const Volume>();
    }();
    return volume;
}

class SlicingTest : public testing::TestWithParam<GlBackend> {
protected:
    void SetUp() override {
        try {
            slicer_ = makeSlicingRenderer(GetParam());
        } catch (const GlUnavailable& e) {
            GTEST_SKIP() << "no " << gl::glBackendName(GetParam()) << " context on this machine: " << e.what();
        }
    }
    Image render(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats* out = nullptr) {
        RenderStats stats;
        Image image = slicer_->render(scene, camera, settings, stats);
        if (out) *out = stats;
        return image;
    }
    std::unique_ptr<SlicingRenderer> slicer_;
};

std::string backendName(const testing::TestParamInfo<GlBackend>& info) {
    return info.param == GlBackend::Egl ? "Egl" : "OsMesa";
}

TEST_P(SlicingTest, ShadersCompileAsGlsl330InEveryVariant) {
    const std::vector<std::vector<std::string>> variants = {
        {"VS_MAX_LIGHTS 1"},
        {"VS_MAX_LIGHTS 2", "VS_SHADE", "VS_TF_USES_GRADIENT", "VS_HARDWARE_FILTERING", "VS_GRADIENT_TEXTURE"},
        {"VS_MAX_LIGHTS 1", "VS_SHADE", "VS_PREINTEGRATED"},
        {"VS_MAX_LIGHTS 1", "VS_PREINTEGRATED", "VS_HARDWARE_FILTERING"},
        {"VS_MAX_LIGHTS 1", "VS_SHADE", "VS_TF_USES_GRADIENT", "VS_TF_USES_SECOND_DERIVATIVE"},
        {"VS_MAX_LIGHTS 1", "VS_SHADE", "VS_TRANSLUCENCY"},  // half-angle slicing's translucency
    };
    const gl::Shader vs = gl::compileShader(GL_VERTEX_SHADER, gl::composeShader("slice.vert", {}, 330), "slice.vert");
    const gl::Shader proxyVs =
        gl::compileShader(GL_VERTEX_SHADER, gl::composeShader("slice_proxy.vert", {}, 330), "slice_proxy.vert");
    gl::linkProgram(proxyVs, gl::compileShader(GL_FRAGMENT_SHADER, gl::composeShader("slice.frag", variants[0], 330),
                                               "slice"), "slice_proxy");
    const gl::Shader fullscreen =
        gl::compileShader(GL_VERTEX_SHADER, gl::composeShader("fullscreen.vert", {}, 330), "fullscreen.vert");
    for (const auto& defines : variants) {
        try {
            gl::linkProgram(vs, gl::compileShader(GL_FRAGMENT_SHADER, gl::composeShader("slice.frag", defines, 330), "slice"),
                            "slice");
            std::vector<std::string> raymarch = defines;
            raymarch.insert(raymarch.end(), {"VS_MODE 0", "VS_EMPTY_SPACE_SKIP", "VS_EARLY_TERMINATION", "VS_JITTER"});
            gl::linkProgram(fullscreen,
                            gl::compileShader(GL_FRAGMENT_SHADER, gl::composeShader("raymarch.frag", raymarch, 330), "raymarch"),
                            "raymarch");
        } catch (const Error& e) {
            ADD_FAILURE() << e.what();
        }
    }
    gl::linkProgram(fullscreen, gl::compileShader(GL_FRAGMENT_SHADER, gl::composeShader("slice_mark.frag", {}, 330), "mark"),
                    "mark");
    // Half-angle slicing's two passes (no pre-integration there).
    const gl::Shader halfAngleVs = gl::compileShader(
        GL_VERTEX_SHADER, gl::composeShader("slice_half_angle.vert", {}, 330), "slice_half_angle.vert");
    for (const auto& defines : variants) {
        if (std::find(defines.begin(), defines.end(), "VS_PREINTEGRATED") != defines.end()) continue;
        try {
            for (const char* pass : {"slice_half_angle.frag", "slice_light.frag"})
                gl::linkProgram(halfAngleVs,
                                gl::compileShader(GL_FRAGMENT_SHADER, gl::composeShader(pass, defines, 330), pass),
                                pass);
        } catch (const Error& e) {
            ADD_FAILURE() << e.what();
        }
    }
}

// Half-angle slicing (Kniss et al. 2002) against the reference's shadow rays on the ball in front of a wall, with the
// light on the eye's side (planes front to back for the eye) and facing the eye (back to front), at two steps: the
// shadow is where the reference puts it, and the error falls as the planes get denser.
TEST_P(SlicingTest, HalfAngleShadowsMatchTheShadowedReference) {
    ShadowCase c;
    const Scene& scene = c.scene;
    const Camera& camera = c.camera;
    RenderSettings& settings = c.settings;
    for (const glm::dvec3& toLight : kShadowLights) {
        c.light(toLight);
        settings.stepVoxels = 0.25;
        const Image truth = referenceImage(scene, camera, settings);
        RenderSettings unshadowed = settings;
        unshadowed.shadows = false;
        const double shadowEffect = compareImages(referenceImage(scene, camera, unshadowed), truth).rmse;
        double previous = 1.0;
        for (double step : {1.0, 0.25}) {
            settings.stepVoxels = step;
            RenderStats stats;
            const ImageDifference d = compareImages(render(scene, camera, settings, &stats), truth);
            std::printf("[ shadows  ] light %+.1f,%+.1f,%+.1f (%s) step %.2f: %s; unshadowed differs by RMSE %.3g\n",
                        toLight.x, toLight.y, toLight.z, stats.extra["eye_front_to_back"] ? "front to back" : "back to front",
                        step, describe(d).c_str(), shadowEffect);
            EXPECT_EQ(stats.extra["half_angle"], 1.0);
            EXPECT_EQ(stats.extra["eye_front_to_back"], toLight.y < 0 ? 1.0 : 0.0);
            EXPECT_LT(d.rmse, previous);
            previous = d.rmse;
        }
        // Against the shadow's own size: the slicer's error is a small part of what shadows change.
        EXPECT_LT(previous, 0.1 * shadowEffect);
        EXPECT_LT(previous, 0.01);
    }
}

// The light buffer taken in a batch of planes at a time (SlicingOptions::shadowBatchVoxels; the batch's planes before a
// sample lit through one sample between them, slice_half_angle.frag) against every plane at a time, both against the
// reference's shadow rays, for both lights, at the default step: 4 planes a batch (half a voxel), the light pass
// drawing every second plane, keep the error the exact method makes.
TEST_P(SlicingTest, HalfAngleBatchesOfPlanesKeepTheShadowedError) {
    ShadowCase c;
    c.settings.stepVoxels = 0.125;
    for (const glm::dvec3& toLight : kShadowLights) {
        c.light(toLight);
        const Image truth = referenceImage(c.scene, c.camera, c.settings);
        slicer_->options().shadowBatchVoxels = 0.0;
        RenderStats stats;
        const Image everyPlane = render(c.scene, c.camera, c.settings, &stats);
        EXPECT_EQ(stats.extra["light_batch_planes"], 1.0);
        EXPECT_EQ(stats.extra["light_group_planes"], 1.0);
        slicer_->options().shadowBatchVoxels = SlicingOptions().shadowBatchVoxels;
        const Image batched = render(c.scene, c.camera, c.settings, &stats);
        EXPECT_EQ(stats.extra["light_batch_planes"], 4.0);
        EXPECT_EQ(stats.extra["light_group_planes"], 2.0);
        EXPECT_FALSE(identical(everyPlane, batched));
        const double exact = compareImages(everyPlane, truth).rmse, approximate = compareImages(batched, truth).rmse;
        std::printf("[ batches ] light %+.1f,%+.1f,%+.1f: RMSE %.5f a plane at a time, %.5f 4 planes a batch\n",
                    toLight.x, toLight.y, toLight.z, exact, approximate);
        // Within a quarter of the exact method's error (0.0035 and 0.0036 a plane at a time, 0.0034 and 0.0037 in
        // batches here; 8 planes a batch made 0.0095 for the light on the eye's side, whose lit ball face the batch's
        // one sample between a sample and the buffer resolves poorly).
        EXPECT_LT(approximate, 1.25 * exact);
    }
}

// Translucency (Kniss et al. 2003's forward-scattered light, carried in the light buffer's rgb) against the reference's
// shadow rays, on the ball and wall in an orange TF (so that the scattered light is tinted), for both lights.
TEST_P(SlicingTest, HalfAngleTranslucencyMatchesTheTranslucentReference) {
    ShadowCase c;
    c.scene.setTransferFunction(ballAndWallTf(glm::dvec3(1.0, 0.7, 0.4)));
    c.settings.lighting.translucency = 0.8;
    for (const glm::dvec3& toLight : kShadowLights) {
        c.light(toLight);
        const Image truth = referenceImage(c.scene, c.camera, c.settings);
        RenderSettings opaque = c.settings;
        opaque.lighting.translucency = 0.0;
        const double effect = compareImages(referenceImage(c.scene, c.camera, opaque), truth).rmse;
        const ImageDifference d = compareImages(render(c.scene, c.camera, c.settings), truth);
        std::printf("[ translucency ] light %+.1f,%+.1f,%+.1f step 0.25: %s; without translucency RMSE %.3g\n",
                    toLight.x, toLight.y, toLight.z, describe(d).c_str(), effect);
        // The light buffer's blur (slice_light.frag, coneBlur) spreads the scattered light as sqrt(d^2 - d_o^2)
        // tan(theta) behind the ball where the reference's cone of rays spreads it as (d - d_o) tan(theta): 0.0175
        // and 0.0088 for the two lights here, against 0.0045 and 0.0034 before the cone's blur.
        EXPECT_LT(d.rmse, 0.1 * effect);
        EXPECT_LT(d.rmse, 0.025);
    }
}

// The cone's blur of the light buffer (shaders/slice_light.frag, coneBlur) softens a thin opaque plate's shadow edge
// as the reference's cone of shadow rays does (shadow_test.cpp, ConeSoftensAThinOccludersShadowEdge), and the image
// stays near the reference's.
TEST_P(SlicingTest, HalfAngleConeSoftensAThinOccludersShadowEdge) {
    ShadowCase c;
    c.scene = Scene(plateAndWall(), plateAndWallTf());
    c.scene.material.specular = 0.0;
    c.camera = frameVolume(c.volume->geometry());
    fitToVolume(c.camera, c.volume->geometry(), 1.0);
    c.settings.stepVoxels = 0.5;
    c.light(kPlateLight);
    const Image sharp = render(c.scene, c.camera, c.settings);
    c.settings.lighting.translucency = 1.0;
    const Image soft = render(c.scene, c.camera, c.settings);
    const Image truth = referenceImage(c.scene, c.camera, c.settings);
    const std::vector<double> sharpProfile = wallProfileAcrossPlateShadow(sharp, c.camera, 24);
    const std::vector<double> softProfile = wallProfileAcrossPlateShadow(soft, c.camera, 24);
    const std::vector<double> truthProfile = wallProfileAcrossPlateShadow(truth, c.camera, 24);
    ASSERT_EQ(softProfile.size(), truthProfile.size());
    double squares = 0.0;
    for (std::size_t i = 0; i < softProfile.size(); ++i) squares += std::pow(softProfile[i] - truthProfile[i], 2);
    const double profileRmse = std::sqrt(squares / double(softProfile.size()));
    std::printf("[ cone ] edge width %d px without translucency, %d with (reference %d); the wall's profile against "
                "the reference's: RMSE %.4f\n",
                edgeWidth(sharpProfile), edgeWidth(softProfile), edgeWidth(truthProfile), profileRmse);
    EXPECT_LE(edgeWidth(sharpProfile), 2);
    EXPECT_GE(edgeWidth(softProfile), edgeWidth(sharpProfile) + 2);
    EXPECT_LE(std::abs(edgeWidth(softProfile) - edgeWidth(truthProfile)), 2);
    // The wall only: the plate's face, a step from 0 to opacity 1 in one voxel, bands between the half-angle planes at
    // this step whether or not there is translucency. The light buffer's blur grows as sqrt(d^2 - d_o^2) tan(theta)
    // behind an occluder at d_o where the reference's cone grows as (d - d_o) tan(theta): a little wider on the
    // shadow's side (RMSE 0.060 over the profile here, the edge 6 px wide against the reference's 5).
    EXPECT_LT(profileRmse, 0.08);
}

// Translucency 0 is the shadows' image bit for bit, also after a translucent frame (the light buffer's clear colour
// and blend function are the frame's own).
TEST_P(SlicingTest, ZeroTranslucencyIsTheShadowedImage) {
    ShadowCase c;
    c.light(kShadowLights[0]);
    c.settings.stepVoxels = 1.0;
    const Image shadowed = render(c.scene, c.camera, c.settings);
    RenderSettings translucent = c.settings;
    translucent.lighting.translucency = 0.5;
    EXPECT_FALSE(identical(shadowed, render(c.scene, c.camera, translucent)));
    EXPECT_TRUE(identical(shadowed, render(c.scene, c.camera, c.settings)));
}

// A uniform box: every pixel is Beer-Lambert for its chord, whatever the spacing, since a ray's first and last
// planes stand for the ends of its chord (slice.frag).
TEST_P(SlicingTest, UniformBoxMatchesBeerLambertAtAnySpacing) {
    const double kAlpha = 0.2;
    const glm::dvec3 kColor(0.9, 0.5, 0.2), kBackground(0.1, 0.2, 0.3);
    VolumeGeometry g;
    g.dims = {7, 5, 9};
    g.spacing = {1.0, 0.7, 1.3};
    g.origin = {-4.0, 6.0, 1.5};
    g.direction = rotationMatrix({1, 2, 3}, 40.0);
    auto volume = makeFloatVolume(g, [](int, int, int) { return 7.0; });
    Scene scene(volume, constantTf(kAlpha, kColor));
    scene.material.shade = false;
    scene.background = kBackground;
    const CameraCase cases[] = {{Projection::Orthographic, 37, -23, 11, 1.0}, {Projection::Perspective, -71, 33, 17, 1.0},
                                {Projection::Perspective, 20, 10, 0, 0.02}};
    for (const CameraCase& cc : cases)
        for (double step : {0.25, 1.5}) {
            const Camera camera = cameraFor(g, cc);
            RenderSettings settings;
            settings.width = 40;
            settings.height = 32;
            settings.stepVoxels = step;
            const Image image = render(scene, camera, settings);
            const OrientedBox box = volumeBox(g);
            int hits = 0, off = 0;
            double worst = 0.0;
            for (int y = 0; y < settings.height; ++y)
                for (int x = 0; x < settings.width; ++x) {
                    const Ray ray = camera.rayThroughPixel(x, y, settings.width, settings.height);
                    const std::optional<Chord> chord = chordThrough(box, ray, tMinFor(camera));
                    const double a = chord ? 1.0 - std::pow(1.0 - kAlpha, chord->length() / scene.unitDistance()) : 0.0;
                    const double e = std::abs(image.at(x, y).a - a);
                    // A chord shorter than a slab may meet no plane at all and is lost: slicing's own limit at the
                    // silhouette. A chord of a slab or more (slabs are spacing / cos(theta) long, < 1.1 spacing in
                    // these views) meets a plane, and then the ends rule makes it exact.
                    if (!chord || chord->length() < 1.1 * settings.stepMillimetres(scene)) continue;
                    ++hits;
                    worst = std::max(worst, e);
                    // 2e-5 as for the ray-marcher (float rounding over ~100 slabs). A pixel centre that the
                    // rasteriser and the shader's ray-box test place on different sides of a polygon's edge (within
                    // float rounding of the box's outline) can lose or gain one slab: counted, not failed.
                    off += e > 2e-5 ? 1 : 0;
                }
            std::printf("[ box      ] az %4.0f step %.2f: %d of %d pixels off by > 2e-5, worst %.3g\n", cc.azimuth, step,
                        off, hits, worst);
            EXPECT_GT(hits, settings.width * settings.height / 10);
            EXPECT_LE(off, hits / 100) << "more than 1% of the pixels off: not a rounding effect at the outline";
        }
}

// Marschner-Lobb against the reference at the same step, and convergence toward the reference at a fine step as the
// planes get denser.
TEST_P(SlicingTest, MarschnerLobbMatchesAndConvergesToTheReference) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    Camera camera = orbitCamera(volume->geometry(), 30, 20);
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.stepVoxels = 0.125;
    const Image truth = referenceImage(scene, camera, settings);
    double previous = 1.0;
    for (double step : {2.0, 1.0, 0.5, 0.25, 0.125}) {
        settings.stepVoxels = step;
        const Image image = render(scene, camera, settings);
        const ImageDifference d = compareImages(image, truth);
        std::printf("[ converge ] ML step %.3f voxel: %s\n", step, describe(d).c_str());
        EXPECT_LT(d.rmse, previous) << "no closer to the reference at step " << step;
        previous = d.rmse;
    }
    // At the reference's own step: planes and the ray lattice sample different points (a plane's depth, a ray's
    // entry + (i + 0.5) step), so what is left is sampling error of a shaded signal at 1/8 voxel.
    EXPECT_LT(previous, 2e-3);
}

// Boundary emphasis (the TF's f'' axis, Kniss et al. 2002) classifies as in the ray-marcher and the reference: the
// same widget as gl_test's, on Marschner-Lobb, with and without emphasis.
TEST_P(SlicingTest, BoundaryEmphasisMatchesTheReference) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlBoundaryTf());
    Camera camera = orbitCamera(volume->geometry(), 30, 20);
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.stepVoxels = 0.25;
    const Image off = render(scene, camera, settings);
    scene.setTransferFunction(mlBoundaryTf(1.0));
    RenderStats stats;
    const Image on = render(scene, camera, settings, &stats);
    EXPECT_EQ(stats.extra["second_derivative"], 1.0);
    EXPECT_GT(compareImages(on, off).rmse, 0.01) << "emphasis did not change the picture";
    const ImageDifference d = compareImages(on, referenceImage(scene, camera, settings));
    std::printf("[ emphasis ] ML boundary emphasis at 1/4 voxel: %s\n", describe(d).c_str());
    // Planes and the reference's ray lattice sample different points: the sampling error of MarschnerLobbMatches...
    // at this step, not a classification difference (without emphasis the same bound holds).
    EXPECT_LT(d.rmse, 4e-3);
}

TEST_P(SlicingTest, BlendOrdersAgreeAndSkipsChangeNothing) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    Camera camera = orbitCamera(volume->geometry(), -50, 35);
    RenderSettings settings;
    settings.width = settings.height = 48;
    settings.stepVoxels = 0.5;
    SlicingOptions& options = slicer_->options();
    options.brickSize = 8;  // a 41^3 volume has 6^3 such bricks; at 16 the pre-integration dilation fills them all
    for (bool preintegration : {false, true}) {
        options.preintegration = preintegration;
        options.blendOrder = SlicingOptions::BlendOrder::FrontToBack;
        options.emptySpaceSkipping = false;
        RenderStats plainStats, skipStats;
        const Image plain = render(scene, camera, settings, &plainStats);
        options.blendOrder = SlicingOptions::BlendOrder::BackToFront;
        const Image backToFront = render(scene, camera, settings);
        options.emptySpaceSkipping = true;
        const Image backToFrontSkipping = render(scene, camera, settings);
        options.blendOrder = SlicingOptions::BlendOrder::FrontToBack;
        const Image skipping = render(scene, camera, settings, &skipStats);
        // Over and under composite the same slabs in opposite orders: equal up to float rounding (1e-6 per blend,
        // a few hundred blends).
        EXPECT_LT(compareImages(plain, backToFront).maxAbs, 1e-5);
        // The skip removes only polygons in bricks where every sample has alpha 0; the remaining fragments sample
        // the pixel's own ray at the same plane, so the same numbers come out (1e-6: the compiler may schedule
        // the same arithmetic differently). Bricks cut the outline of a plane's polygon into pieces whose float
        // vertices lie within rounding of the whole polygon's edge, so a pixel centre on that edge can be covered
        // in one and not in the other: at most 0.2% of the pixels may differ, by one slab.
        for (const ImageDifference& d : {compareImages(plain, skipping, 1e-6),
                                         compareImages(backToFront, backToFrontSkipping, 1e-6)}) {
            std::printf("[ skip     ] on vs off: %lld pixels differ by > 1e-6, max %.3g\n", d.pixelsOverTolerance,
                        d.maxAbs);
            EXPECT_LE(d.pixelsOverTolerance, settings.width * settings.height / 500);
        }
        EXPECT_LT(skipStats.samplesTaken, plainStats.samplesTaken);
        EXPECT_GT(skipStats.extra["bricks_empty"], 0.0);
        EXPECT_EQ(skipStats.extra["preintegrated"], preintegration ? 1.0 : 0.0);
        std::printf("[ skip     ] ML%s: fragments %llu -> %llu, polygons %.0f -> %.0f\n",
                    preintegration ? " pre-integrated" : "", (unsigned long long)plainStats.samplesTaken,
                    (unsigned long long)skipStats.samplesTaken, plainStats.extra["polygons"], skipStats.extra["polygons"]);
    }
}

// The vertex-shader proxy (shaders/slice_proxy.vert) against the CPU's polygons: the same fragments, so the same
// image, on views along an axis, 1e-6 degree off it, at 45 degrees, along a diagonal and in perspective, for
// Marschner-Lobb and for a box one voxel thick, in both blend orders, with and without the empty-brick skip (the
// vertex proxy then cuts the non-empty bricks' bounding box). The fragment shader decides each sample from the
// pixel's own ray, so only coverage can differ: a pixel centre within float rounding of a polygon's outline (the
// vertices are rounded differently: double then float here, float there) gains or loses one slab. Hence: at most
// 0.2% of the pixels differ by more than 1e-6, and without the brick skip the RMSE stays below 1e-4 (measured: 0,
// the same images). With the skip the CPU cuts polygons along every non-empty brick's faces, the vertex proxy does
// not, and pixel centres on those interior edges differ by one slab as in BlendOrdersAgreeAndSkipsChangeNothing
// (measured: up to 3 of 1600 pixels, RMSE 4e-4): only the pixel count is bounded then.
TEST_P(SlicingTest, VertexProxyMakesTheCpuProxysImage) {
    VolumeGeometry thin;
    thin.dims = {24, 20, 1};
    thin.spacing = {1.0, 1.2, 0.8};
    auto thinVolume = makeFloatVolume(thin, [](int i, int j, int) { return 0.05 * (i + 2 * j); });
    TransferFunction thinTf;
    thinTf.opacityPoints = {{0.0, 0.1}, {3.0, 0.9}};
    thinTf.colorPoints = {{0.0, {0.9, 0.5, 0.2}}, {3.0, {0.2, 0.6, 1.0}}};
    struct Case {
        const char* name;
        bool thinBox;
        CameraCase camera;
    };
    const Case cases[] = {{"ML along an axis", false, {Projection::Orthographic, 0, 0, 0}},
                          {"ML 1e-6 degree off an axis", false, {Projection::Orthographic, 1e-6, 1e-6, 0}},
                          {"ML 45 degrees", false, {Projection::Orthographic, 45, 0, 0}},
                          {"ML along a diagonal", false, {Projection::Orthographic, 45, 35.264389682754654, 0}},
                          {"ML perspective", false, {Projection::Perspective, -50, 35, 10}},
                          {"thin box", true, {Projection::Orthographic, 30, 20, 0}},
                          {"thin box along its thin axis", true, {Projection::Orthographic, 0, 90, 0}},
                          {"thin box edge-on", true, {Projection::Orthographic, 90, 0, 0}}};
    auto ml = makeMarschnerLobbVolume(41);
    SlicingOptions& options = slicer_->options();
    options.brickSize = 8;
    RenderSettings settings;
    settings.width = settings.height = 40;
    settings.stepVoxels = 0.5;
    int compared = 0;
    for (const Case& c : cases) {
        Scene scene(c.thinBox ? thinVolume : ml, c.thinBox ? thinTf : mlCompositeTf());
        const Camera camera = cameraFor(scene.volume().geometry(), c.camera);
        for (bool skip : {false, true})
            for (auto order : {SlicingOptions::BlendOrder::FrontToBack, SlicingOptions::BlendOrder::BackToFront}) {
                if (c.thinBox && skip) continue;  // its bricks are all full
                options.emptySpaceSkipping = skip;
                options.blendOrder = order;
                options.proxy = SliceProxy::Cpu;
                RenderStats cpuStats, vertexStats;
                const Image cpu = render(scene, camera, settings, &cpuStats);
                options.proxy = SliceProxy::VertexShader;
                const Image vertex = render(scene, camera, settings, &vertexStats);
                EXPECT_EQ(vertexStats.extra["vertex_proxy"], 1.0);
                EXPECT_EQ(vertexStats.extra["vertices"], 0.0);
                const ImageDifference d = compareImages(cpu, vertex, 1e-6);
                std::printf("[ vproxy   ] %-28s skip %d %s: %lld px > 1e-6, RMSE %.3g, max %.3g, fragments %llu vs %llu\n",
                            c.name, skip, order == SlicingOptions::BlendOrder::FrontToBack ? "f2b" : "b2f",
                            d.pixelsOverTolerance, d.rmse, d.maxAbs, (unsigned long long)cpuStats.samplesTaken,
                            (unsigned long long)vertexStats.samplesTaken);
                EXPECT_LE(d.pixelsOverTolerance, settings.width * settings.height / 500) << c.name;
                if (!skip) {
                    EXPECT_LT(d.rmse, 1e-4) << c.name;
                }
                EXPECT_GT(cpuStats.samplesTaken, 0u);
                if (skip) {
                    EXPECT_GT(vertexStats.extra["bricks_empty"], 0.0);
                }
                ++compared;
            }
    }
    EXPECT_EQ(compared, 26);
    options.proxy = SliceProxy::Cpu;
}

// The vertex proxy converges to the reference as MarschnerLobbMatchesAndConvergesToTheReference holds the CPU proxy
// to: the same bound at the reference's step.
TEST_P(SlicingTest, VertexProxyMatchesTheReference) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    Camera camera = orbitCamera(volume->geometry(), 30, 20);
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.stepVoxels = 0.125;
    const Image truth = referenceImage(scene, camera, settings);
    slicer_->options().proxy = SliceProxy::VertexShader;
    double previous = 1.0;
    for (double step : {1.0, 0.25, 0.125}) {
        settings.stepVoxels = step;
        const ImageDifference d = compareImages(render(scene, camera, settings), truth);
        std::printf("[ vproxy   ] ML step %.3f voxel: %s\n", step, describe(d).c_str());
        EXPECT_LT(d.rmse, previous) << "no closer to the reference at step " << step;
        previous = d.rmse;
    }
    EXPECT_LT(previous, 2e-3);
}

TEST_P(SlicingTest, CtHeadMatchesTheReferenceAndTheOpacitySkipStaysWithinItsBound) {
    auto volume = ctHead();
    if (!volume) GTEST_SKIP() << "the CT head (data/Cranium.inv3) is not here";
    const Preset preset = readPresetFile(presetDirectory() / "ct-bone.json");
    Scene scene(volume, preset.transferFunction, preset.material);
    Camera camera = frameVolume(volume->geometry());
    camera.azimuthDegrees = 30;
    RenderSettings settings;
    settings.width = settings.height = 64;
    settings.stepVoxels = 0.5;
    const Image reference = referenceImage(scene, camera, settings);
    RenderStats full;
    const Image image = render(scene, camera, settings, &full);
    const ImageDifference d = compareImages(image, reference);
    std::printf("[ vs ref   ] CT head ct-bone, step 0.5: %s\n", describe(d).c_str());
    // The same step as the reference but other sample points (a plane, not the ray's lattice) on bone edges of
    // ~1500 HU per voxel: 64 px of a 256 voxel head put ~4 voxels in a pixel, so a pixel sees a ramp crossed at a
    // different depth. Measured ~6e-3; 1.5e-2 leaves room for the other backend's rounding.
    EXPECT_LT(d.rmse, 1.5e-2);
    EXPECT_GT(d.ssim, 0.98);
    settings.earlyTermination = true;
    slicer_->options().planesPerBatch = 8;
    RenderStats early;
    const Image terminated = render(scene, camera, settings, &early);
    std::printf("[ opaque   ] planes drawn %.0f of %.0f, fragments %llu vs %llu\n", early.extra["planes_drawn"],
                early.extra["planes_with_polygons"], (unsigned long long)early.samplesTaken,
                (unsigned long long)full.samplesTaken);
    EXPECT_LT(early.samplesTaken, full.samplesTaken);
    // What a marked pixel leaves out: (1 - A) times the brightest a shaded slab can be.
    const Material& mat = scene.material;
    EXPECT_LE(compareImages(terminated, image).maxAbs,
              (1.0 - settings.terminationAlpha) * (mat.ambient + mat.diffuse + mat.specular) + 1e-6);
}

// At a low sampling rate pre-integration lowers the error against the reference at a fine step, in the slicer and
// in the ray-marcher. The case it is for: a smooth volume (the distance from the centre, linear along a ray but near
// the centre, as pre-integration assumes between two samples) and a TF with a thin shell (half a voxel wide in
// value) that point samples 2 voxels apart step over. On a signal that is not linear between samples (Marschner-Lobb
// at 2 voxels) it does not help: its end-point interpolation then errs like the trapezoid rule, twice the midpoint
// rule of point samples.
TEST_P(SlicingTest, PreintegrationLowersTheErrorAtLowSamplingRates) {
    VolumeGeometry g;
    g.dims = glm::ivec3(32);
    auto volume = makeFloatVolume(g, [](int i, int j, int k) { return glm::length(glm::dvec3(i, j, k) - 15.5); });
    TransferFunction thin;
    thin.opacityPoints = {{0.0, 0.0}, {9.75, 0.0}, {10.0, 0.8}, {10.25, 0.0}, {30.0, 0.0}};
    thin.colorPoints = {{0.0, {0.9, 0.6, 0.2}}, {30.0, {1.0, 1.0, 1.0}}};
    Scene scene(volume, thin);
    Camera camera = orbitCamera(volume->geometry(), 20, 10);
    RenderSettings settings;
    settings.width = settings.height = 48;
    settings.stepVoxels = 0.125;
    const Image truth = referenceImage(scene, camera, settings);
    auto raymarcher = makeRaymarchRenderer(GetParam());
    settings.stepVoxels = 2.0;
    double errors[2][2];
    for (int pre = 0; pre < 2; ++pre) {
        slicer_->options().preintegration = pre == 1;
        raymarcher->options().preintegration = pre == 1;
        RenderStats stats;
        errors[0][pre] = compareImages(render(scene, camera, settings), truth).rmse;
        errors[1][pre] = compareImages(raymarcher->render(scene, camera, settings, stats), truth).rmse;
        EXPECT_EQ(stats.extra["preintegrated"], double(pre));
    }
    std::printf("[ preint   ] step 2 voxels, RMSE vs reference at 1/8: slice %.4f -> %.4f, raymarch %.4f -> %.4f\n",
                errors[0][0], errors[0][1], errors[1][0], errors[1][1]);
    EXPECT_LT(errors[0][1], 0.5 * errors[0][0]);
    EXPECT_LT(errors[1][1], 0.5 * errors[1][0]);
    // The table is rebuilt on a TF change only.
    RenderStats again, changed;
    raymarcher->render(scene, camera, settings, again);
    EXPECT_EQ(again.extra["preintegration_ms"], 0.0);
    scene.setTransferFunction(thin);
    raymarcher->render(scene, camera, settings, changed);
    EXPECT_GT(changed.extra["preintegration_ms"], 0.0);
}

// Perspective: planes stay perpendicular to the view axis, so off the axis a plane meets a ray at the angle theta
// (the slab is spacing / cos(theta) long along it, which the opacity correction takes into account) and the samples
// are no longer at the ray lattice's depths. The error against the reference is measured by angle in a wide view.
TEST_P(SlicingTest, PerspectiveErrorOffTheAxis) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    Camera camera = frameVolume(volume->geometry(), Projection::Perspective);
    camera.fieldOfViewDegrees = 60;
    camera.azimuthDegrees = 30;
    camera.elevationDegrees = 20;
    fitToVolume(camera, volume->geometry(), 1.0);
    RenderSettings settings;
    settings.width = settings.height = 48;
    settings.stepVoxels = 0.25;
    const Image image = render(scene, camera, settings);
    const Image reference = referenceImage(scene, camera, settings);
    const ImageDifference d = compareImages(image, reference);
    // RMSE by the ray's angle to the view axis (pixels the volume covers, reference alpha > 0.01).
    const glm::dvec3 axis = -glm::dvec3(camera.worldFromView()[2]);
    double sum[3] = {0, 0, 0};
    int count[3] = {0, 0, 0};
    for (int y = 0; y < settings.height; ++y)
        for (int x = 0; x < settings.width; ++x) {
            if (reference.at(x, y).a < 0.01) continue;
            const Ray ray = camera.rayThroughPixel(x, y, settings.width, settings.height);
            const double degrees = glm::degrees(std::acos(std::min(1.0, glm::dot(ray.direction, axis))));
            const int bin = std::min(2, int(degrees / 10.0));
            const glm::dvec3 e = glm::dvec3(image.at(x, y)) - glm::dvec3(reference.at(x, y));
            sum[bin] += glm::dot(e, e);
            count[bin] += 3;
        }
    double rmse[3];
    for (int b = 0; b < 3; ++b) rmse[b] = count[b] ? std::sqrt(sum[b] / count[b]) : 0.0;
    std::printf("[ persp.   ] 60 degree view, step 1/4: %s; RMSE at 0-10, 10-20, 20+ degrees off the axis: %.3g, %.3g, "
                "%.3g (%d, %d, %d pixels)\n",
                describe(d).c_str(), rmse[0], rmse[1], rmse[2], count[0] / 3, count[1] / 3, count[2] / 3);
    // Sampling error as on the axis (the orthographic figure at 1/4 voxel is 2.3e-3), not more.
    EXPECT_LT(d.rmse, 5e-3);
    ASSERT_GT(count[2], 30);
    // Measured 2.0e-3, 2.7e-3, 5.4e-3: the error grows off the axis, where the samples sit furthest from the ray
    // lattice's depths and where the box's outline (chords shorter than a slab, which meet no plane) lies. 1e-2
    // holds it; leaving out the 1 / cos(theta) slab length would add ~6% of each pixel's opacity at 20 degrees.
    EXPECT_LT(rmse[2], 1e-2);
}

// A view the box fills, of a dense material: every pixel turns opaque after a few planes, and the remaining planes
// are not drawn at all.
TEST_P(SlicingTest, OpaqueImageStopsDrawingPlanes) {
    VolumeGeometry g;
    g.dims = glm::ivec3(16);
    auto volume = makeFloatVolume(g, [](int, int, int) { return 1.0; });
    Scene scene(volume, constantTf(0.8, {0.8, 0.7, 0.6}));
    Camera camera = frameVolume(g);
    camera.zoom = 4.0;  // the view window inside the box's front face
    RenderSettings settings;
    settings.width = settings.height = 24;
    settings.stepVoxels = 0.5;
    RenderStats all, early;
    const Image full = render(scene, camera, settings, &all);
    settings.earlyTermination = true;
    slicer_->options().planesPerBatch = 4;
    const Image stopped = render(scene, camera, settings, &early);
    std::printf("[ opaque   ] planes drawn %.0f of %.0f\n", early.extra["planes_drawn"], all.extra["planes_drawn"]);
    EXPECT_LT(early.extra["planes_drawn"], 0.5 * all.extra["planes_drawn"]);
    EXPECT_EQ(early.extra["pixels_marked_done"], double(settings.width * settings.height));
    const Material& mat = scene.material;
    EXPECT_LE(compareImages(stopped, full).maxAbs,
              (1.0 - settings.terminationAlpha) * (mat.ambient + mat.diffuse + mat.specular) + 1e-6);
}

// The CPU proxy's planes cut and drawn in many ranges (forced small through the test hook) make the image of one
// range bit for bit, in both blend orders, with the opacity skip's groups crossing the ranges, and half-angle slicing.
TEST_P(SlicingTest, ProxyRangesDrawTheImageOfOneRange) {
    auto volume = makeMarschnerLobbVolume(24);
    // Dense enough that early termination finishes pixels group by group, shaded by the signal's gradients.
    Scene scene(volume, constantTf(0.15, {0.9, 0.8, 0.7}));
    const Camera camera = orbitCamera(volume->geometry(), 30, 20, Projection::Orthographic);
    RenderSettings settings;
    settings.width = settings.height = 32;
    settings.stepVoxels = 0.5;
    slicer_->options().planesPerBatch = 3;
    struct Restore {
        ~Restore() { slicing::testing::setProxyRangeVertices(0); }
    } restore;
    for (const bool frontToBack : {true, false}) {
        for (const bool early : {false, true}) {
            slicer_->options().blendOrder =
                frontToBack ? SlicingOptions::BlendOrder::FrontToBack : SlicingOptions::BlendOrder::BackToFront;
            settings.earlyTermination = early;
            slicing::testing::setProxyRangeVertices(0);
            RenderStats one, many;
            const Image whole = render(scene, camera, settings, &one);
            slicing::testing::setProxyRangeVertices(500);
            const Image ranged = render(scene, camera, settings, &many);
            const std::string name = std::string(frontToBack ? "front to back" : "back to front") +
                                     (early ? ", early termination" : "");
            EXPECT_TRUE(identical(whole, ranged)) << name << ": " << describe(compareImages(whole, ranged));
            EXPECT_EQ(one.extra["planes_drawn"], many.extra["planes_drawn"]) << name;
            EXPECT_EQ(one.extra["polygons"], many.extra["polygons"]) << name;
            EXPECT_EQ(one.samplesTaken, many.samplesTaken) << name;
            EXPECT_EQ(one.extra["proxy_ranges"], 1.0) << name;
            if (early && frontToBack) {
                EXPECT_GT(one.extra["pixels_marked_done"], 0.0) << "the skip is exercised";
            }
            EXPECT_GT(many.extra["proxy_ranges"], 4.0) << name << ": the ranges did not split";
        }
    }
    // A dense box filling the view: every pixel is done after a few planes, so the groups' count across ranges
    // decides where drawing stops.
    {
        VolumeGeometry g;
        g.dims = glm::ivec3(16);
        Scene dense(makeFloatVolume(g, [](int, int, int) { return 1.0; }), constantTf(0.8, {0.8, 0.7, 0.6}));
        Camera close = frameVolume(g);
        close.zoom = 4.0;
        RenderSettings s = settings;
        s.width = s.height = 24;
        s.earlyTermination = true;
        slicer_->options().blendOrder = SlicingOptions::BlendOrder::FrontToBack;
        slicer_->options().planesPerBatch = 4;
        slicing::testing::setProxyRangeVertices(0);
        RenderStats one, many;
        const Image whole = render(dense, close, s, &one);
        slicing::testing::setProxyRangeVertices(40);
        EXPECT_TRUE(identical(whole, render(dense, close, s, &many))) << "dense box";
        EXPECT_LT(one.extra["planes_drawn"], 0.5 * one.extra["planes"]);
        EXPECT_EQ(one.extra["planes_drawn"], many.extra["planes_drawn"]) << "dense box";
        EXPECT_GT(many.extra["proxy_ranges"], 2.0) << "dense box: the ranges did not split";
    }
    slicer_->options().blendOrder = SlicingOptions::BlendOrder::FrontToBack;
    settings.earlyTermination = false;
    ShadowCase c;
    c.light(kShadowLights[0]);
    c.settings.stepVoxels = 1.0;
    slicing::testing::setProxyRangeVertices(0);
    const Image whole = render(c.scene, c.camera, c.settings);
    slicing::testing::setProxyRangeVertices(500);
    EXPECT_TRUE(identical(whole, render(c.scene, c.camera, c.settings))) << "half-angle slicing";
}

// The 8-bit target rounds each blended slab to 1/255: thin opacities at a fine step vanish.
TEST_P(SlicingTest, EightBitTargetCostsAccuracy) {
    auto volume = makeMarschnerLobbVolume(41);
    Scene scene(volume, mlCompositeTf());
    const Camera camera = frameVolume(volume->geometry());
    RenderSettings settings;
    settings.width = settings.height = 32;
    settings.stepVoxels = 0.125;
    const Image truth = referenceImage(scene, camera, settings);
    const double floatError = compareImages(render(scene, camera, settings), truth).rmse;
    slicer_->options().floatTarget = false;
    const double byteError = compareImages(render(scene, camera, settings), truth).rmse;
    std::printf("[ 8-bit    ] RMSE float target %.4f, RGBA8 target %.4f\n", floatError, byteError);
    EXPECT_GT(byteError, 5.0 * floatError);
}

// The pass puts back the state it changes (blend function, depth test and mask, colour mask, buffer binding).
TEST_P(SlicingTest, PassRestoresGlState) {
    auto volume = makeMarschnerLobbVolume(9);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 8;
    settings.earlyTermination = true;
    glBlendFunc(GL_SRC_ALPHA, GL_ONE);
    glDepthFunc(GL_GEQUAL);
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
    glDisable(GL_DEPTH_TEST);
    render(scene, frameVolume(volume->geometry()), settings);
    GLint src = 0, dst = 0, depthFunc = 0;
    GLboolean depthMask = GL_FALSE, colorMask[4] = {};
    glGetIntegerv(GL_BLEND_SRC_RGB, &src);
    glGetIntegerv(GL_BLEND_DST_RGB, &dst);
    glGetIntegerv(GL_DEPTH_FUNC, &depthFunc);
    glGetBooleanv(GL_DEPTH_WRITEMASK, &depthMask);
    glGetBooleanv(GL_COLOR_WRITEMASK, colorMask);
    EXPECT_EQ(src, GL_SRC_ALPHA);
    EXPECT_EQ(dst, GL_ONE);
    EXPECT_EQ(depthFunc, GL_GEQUAL);
    EXPECT_EQ(depthMask, GL_TRUE);
    EXPECT_EQ(colorMask[0], GL_TRUE);
    EXPECT_FALSE(glIsEnabled(GL_BLEND));
    EXPECT_FALSE(glIsEnabled(GL_DEPTH_TEST));
}

TEST_P(SlicingTest, OnlyCompositeMode) {
    auto volume = makeMarschnerLobbVolume(9);
    Scene scene(volume, mlCompositeTf());
    RenderSettings settings;
    settings.width = settings.height = 8;
    settings.mode = CompositeMode::Mip;
    RenderStats stats;
    const std::string message =
        thrown<UsageError>([&] { slicer_->render(scene, frameVolume(volume->geometry()), settings, stats); });
    EXPECT_NE(message.find("composite"), std::string::npos) << message;
}

INSTANTIATE_TEST_SUITE_P(Egl, SlicingTest, testing::Values(GlBackend::Egl), backendName);
INSTANTIATE_TEST_SUITE_P(OsMesa, SlicingTest, testing::Values(GlBackend::OsMesa), backendName);

}  // namespace
}  // namespace volscope
