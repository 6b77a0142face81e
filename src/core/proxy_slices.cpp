#include "core/proxy_slices.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace volscope {

namespace {

// A monotonic stand-in for atan2(y, x) over [0, 4) (the "diamond angle"): enough to order points around a centre,
// without a transcendental per vertex.
double pseudoAngle(double x, double y) {
    const double sum = std::abs(x) + std::abs(y);
    if (sum == 0.0) return 0.0;
    const double p = y / sum;  // in [-1, 1]
    if (x < 0.0) return 2.0 - p;
    return p < 0.0 ? 4.0 + p : p;
}

}  // namespace

DepthFunction depthFromIndex(const glm::dmat4& viewFromIndex) {
    // depth = -z_view = -(row 2 of viewFromIndex) . (p, 1); glm is column-major: m[column][row].
    DepthFunction f;
    f.gradient = -glm::dvec3(viewFromIndex[0][2], viewFromIndex[1][2], viewFromIndex[2][2]);
    f.offset = -viewFromIndex[3][2];
    return f;
}

SlicePolygon intersectPlaneBox(const DepthFunction& depth, double planeDepth, const glm::dvec3& lo,
                               const glm::dvec3& hi) {
    SlicePolygon polygon;
    if (!(hi.x > lo.x && hi.y > lo.y && hi.z > lo.z)) return polygon;
    // Points closer than this are one point (a plane through a corner reaches it along three edges).
    const double size = glm::length(hi - lo);
    const double mergeDistance = 1e-12 * size;
    std::array<glm::dvec3, 12> points;
    int n = 0;
    auto add = [&](const glm::dvec3& p) {
        for (int i = 0; i < n; ++i)
            if (glm::length(points[i] - p) <= mergeDistance) return;
        points[n++] = p;
    };
    // The 12 edges: along axis a, at the four combinations of the other two axes' bounds, each from lo[a] to hi[a].
    for (int a = 0; a < 3; ++a) {
        const int b = (a + 1) % 3, c = (a + 2) % 3;
        for (int corner = 0; corner < 4; ++corner) {
            glm::dvec3 p0;
            p0[a] = lo[a];
            p0[b] = (corner & 1) ? hi[b] : lo[b];
            p0[c] = (corner & 2) ? hi[c] : lo[c];
            glm::dvec3 p1 = p0;
            p1[a] = hi[a];
            const double d0 = depth(p0) - planeDepth, d1 = depth(p1) - planeDepth;
            if (d0 == 0.0) add(p0);
            if (d1 == 0.0) add(p1);
            if ((d0 < 0.0 && d1 > 0.0) || (d0 > 0.0 && d1 < 0.0)) {
                glm::dvec3 p = p0;
                p[a] = lo[a] + (d0 / (d0 - d1)) * (hi[a] - lo[a]);
                add(p);
            }
        }
    }
    if (n < 3) return polygon;
    // Order around the centre in a projection along the index axis the plane's normal is closest to: the plane is
    // not parallel to that axis, so the projection keeps the polygon convex and its cyclic order.
    const glm::dvec3 g = glm::abs(depth.gradient);
    const int drop = g.x >= g.y && g.x >= g.z ? 0 : (g.y >= g.z ? 1 : 2);
    const int u = (drop + 1) % 3, v = (drop + 2) % 3;
    glm::dvec3 centre(0.0);
    for (int i = 0; i < n; ++i) centre += points[i];
    centre /= double(n);
    std::array<double, 12> angle;
    std::array<int, 12> order;
    for (int i = 0; i < n; ++i) {
        angle[i] = pseudoAngle(points[i][u] - centre[u], points[i][v] - centre[v]);
        order[i] = i;
    }
    std::sort(order.begin(), order.begin() + n, [&](int i, int j) { return angle[i] < angle[j]; });
    // Drop vertices in the middle of a straight run (a face's corners and its edge's cut on one line): a convex
    // polygon in a box has at most 6 corners. What is left with no area (a plane along an edge) is no polygon.
    auto cross2 = [&](const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
        return (b[u] - a[u]) * (c[v] - a[v]) - (b[v] - a[v]) * (c[u] - a[u]);
    };
    const double areaEpsilon = 1e-12 * size * size;
    std::array<glm::dvec3, 12> ring;
    int m = 0;
    for (int i = 0; i < n; ++i) ring[m++] = points[order[i]];
    for (bool removed = true; removed && m >= 3;) {
        removed = false;
        for (int i = 0; i < m; ++i) {
            const glm::dvec3& prev = ring[(i + m - 1) % m];
            const glm::dvec3& next = ring[(i + 1) % m];
            if (std::abs(cross2(prev, ring[i], next)) <= areaEpsilon) {
                std::copy(ring.begin() + i + 1, ring.begin() + m, ring.begin() + i);
                --m;
                removed = true;
                break;
            }
        }
    }
    if (m < 3) return polygon;
    VS_CHECK_LE(m, 6);
    polygon.count = m;
    std::copy(ring.begin(), ring.begin() + m, polygon.vertices.begin());
    return polygon;
}

SliceStack sliceStack(const DepthFunction& depth, const glm::dvec3& lo, const glm::dvec3& hi, double spacing,
                      double minDepth) {
    VS_CHECK_GT(spacing, 0.0);
    double nearest = std::numeric_limits<double>::infinity(), farthest = -nearest;
    for (int corner = 0; corner < 8; ++corner) {
        const glm::dvec3 p((corner & 1) ? hi.x : lo.x, (corner & 2) ? hi.y : lo.y, (corner & 4) ? hi.z : lo.z);
        nearest = std::min(nearest, depth(p));
        farthest = std::max(farthest, depth(p));
    }
    SliceStack stack;
    stack.spacing = spacing;
    stack.front = std::max(nearest, minDepth);
    stack.count = farthest > stack.front ? int(std::ceil((farthest - stack.front) / spacing)) : 0;
    return stack;
}

std::pair<int, int> planesCrossing(const DepthFunction& depth, const SliceStack& stack, const glm::dvec3& lo,
                                   const glm::dvec3& hi) {
    double nearest = std::numeric_limits<double>::infinity(), farthest = -nearest;
    for (int corner = 0; corner < 8; ++corner) {
        const glm::dvec3 p((corner & 1) ? hi.x : lo.x, (corner & 2) ? hi.y : lo.y, (corner & 4) ? hi.z : lo.z);
        nearest = std::min(nearest, depth(p));
        farthest = std::max(farthest, depth(p));
    }
    // Planes k with nearest <= front + (k + 0.5) spacing <= farthest.
    const int k0 = std::max(0, int(std::ceil((nearest - stack.front) / stack.spacing - 0.5)));
    const int k1 = std::min(stack.count - 1, int(std::floor((farthest - stack.front) / stack.spacing - 0.5)));
    return {k0, k1};
}

ProxyGeometry proxySlices(const DepthFunction& depth, const SliceStack& stack,
                          const std::vector<std::array<glm::dvec3, 2>>& boxes, bool frontToBack, int from, int to) {
    ProxyGeometry geometry;
    from = std::max(from, 0);
    to = std::min(to, stack.count);
    if (from >= to) {
        geometry.firstVertex.push_back(0);
        return geometry;
    }
    // The planes k of draw positions [from, to).
    const int kLo = frontToBack ? from : stack.count - to, kHi = frontToBack ? to - 1 : stack.count - 1 - from;
    std::vector<std::vector<glm::vec4>> perPlane(std::size_t(kHi - kLo + 1));
    for (const auto& [lo, hi] : boxes) {
        const auto [k0, k1] = planesCrossing(depth, stack, lo, hi);
        for (int k = std::max(k0, kLo); k <= std::min(k1, kHi); ++k) {
            const SlicePolygon polygon = intersectPlaneBox(depth, stack.depth(k), lo, hi);
            if (polygon.count < 3) continue;
            ++geometry.polygons;
            std::vector<glm::vec4>& out = perPlane[std::size_t(k - kLo)];
            const auto vertex = [&](int i) { return glm::vec4(glm::vec3(polygon.vertices[std::size_t(i)]), float(k)); };
            for (int i = 1; i + 1 < polygon.count; ++i) out.insert(out.end(), {vertex(0), vertex(i), vertex(i + 1)});
        }
    }
    for (int n = from; n < to; ++n) {
        const int k = frontToBack ? n : stack.count - 1 - n;
        std::vector<glm::vec4>& plane = perPlane[std::size_t(k - kLo)];
        if (plane.empty()) continue;
        geometry.firstVertex.push_back(int(geometry.vertices.size()));
        geometry.planeOfBatch.push_back(k);
        geometry.vertices.insert(geometry.vertices.end(), plane.begin(), plane.end());
        std::vector<glm::vec4>().swap(plane);
    }
    geometry.firstVertex.push_back(int(geometry.vertices.size()));
    return geometry;
}

ProxyGeometry proxySlices(const DepthFunction& depth, const SliceStack& stack,
                          const std::vector<std::array<glm::dvec3, 2>>& boxes, bool frontToBack) {
    return proxySlices(depth, stack, boxes, frontToBack, 0, stack.count);
}

std::size_t proxyVertexBound(const DepthFunction& depth, const SliceStack& stack,
                             const std::vector<std::array<glm::dvec3, 2>>& boxes) {
    std::size_t crossings = 0;
    for (const auto& [lo, hi] : boxes) {
        const auto [k0, k1] = planesCrossing(depth, stack, lo, hi);
        if (k1 >= k0) crossings += std::size_t(k1 - k0 + 1);
    }
    return 12 * crossings;  // a hexagon's fan, the most a plane cuts from a box: 4 triangles
}

std::optional<SliceProxy> parseSliceProxy(std::string_view name) {
    if (name == "cpu") return SliceProxy::Cpu;
    if (name == "vertex") return SliceProxy::VertexShader;
    return std::nullopt;
}

const char* sliceProxyName(SliceProxy proxy) { return proxy == SliceProxy::Cpu ? "cpu" : "vertex"; }

int frontCorner(const DepthFunction& depth) {
    return (depth.gradient.x < 0.0 ? 1 : 0) | (depth.gradient.y < 0.0 ? 2 : 0) | (depth.gradient.z < 0.0 ? 4 : 0);
}

SlicePolygon pathPolygon(const DepthFunction& depth, double planeDepth, const glm::dvec3& lo, const glm::dvec3& hi) {
    const int front = frontCorner(depth);
    // Corners by their bits relative to the front corner; depths relative to it (the plane's too).
    auto corner = [&](int bits) {
        bits ^= front;
        return glm::dvec3((bits & 1) ? hi.x : lo.x, (bits & 2) ? hi.y : lo.y, (bits & 4) ? hi.z : lo.z);
    };
    const glm::dvec3 origin = corner(0);
    auto depthOf = [&](int bits) { return glm::dot(depth.gradient, corner(bits) - origin); };
    const double plane = planeDepth - depth(origin);
    // The point at `plane` on the edge i -> j (depths di <= dj), clamped to it; a perpendicular edge gives i.
    auto onEdge = [&](int i, int j, double di, double dj) {
        const double lambda = dj > di ? std::clamp((plane - di) / (dj - di), 0.0, 1.0) : 0.0;
        return corner(i) + lambda * (corner(j) - corner(i));
    };
    auto onPath = [&](int p) {
        const int a = 1 << p, b = a | (1 << ((p + 1) % 3));
        const double da = depthOf(a), db = depthOf(b), dBack = depthOf(7);
        // The last edge that starts at or before the plane: a plane through a face perpendicular to the path's
        // first edges (a view along an axis) then finds that face's corners, as intersectPlaneBox does.
        if (plane >= db) return onEdge(b, 7, db, dBack);
        if (plane >= da) return onEdge(a, b, da, db);
        return onEdge(0, a, 0.0, da);
    };
    SlicePolygon polygon;
    polygon.count = 6;
    // Outside [front, back] no polygon: every slot at the front corner (a perpendicular last edge would otherwise
    // keep its start).
    if (!(plane >= 0.0 && plane <= depthOf(7))) {
        polygon.vertices.fill(origin);
        return polygon;
    }
    constexpr int kPathOfSlot[6] = {0, 0, 2, 2, 1, 1};
    for (int slot = 0; slot < 6; ++slot) {
        const int p = kPathOfSlot[slot];
        glm::dvec3 v = onPath(p);
        if (slot % 2 == 1) {
            const int a = 1 << p, c = a | (1 << ((p + 2) % 3));
            const double da = depthOf(a), dc = depthOf(c);
            // Both ends included: the far face of a view along an axis needs its corner from this edge.
            if (plane >= da && plane <= dc) v = onEdge(a, c, da, dc);
        }
        polygon.vertices[std::size_t(slot)] = v;
    }
    return polygon;
}

}  // namespace volscope
