// Proxy geometry for view-aligned 3D-texture slicing (Ikits, Kniss, Lefohn, Hansen, "Volume Rendering Techniques",
// GPU Gems 2004, ch. 39, sec. 39.4.1): planes perpendicular to the viewing direction, cut by the volume's box into
// convex polygons of 3 to 6 vertices, ordered around their centre by a pseudo-angle (no atan) and drawn as fans.
//
// Everything is in the volume's index space, where the box is axis-aligned; a plane is a level set of the view
// depth, which is an affine function of the index position (depth(p) = dot(gradient, p) + offset) under any
// orthonormal direction matrix and anisotropic spacing. No OpenGL here: the slicing renderer
// (src/render/gl/slicing_renderer.h) uploads what this produces.
#pragma once

#include <array>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

namespace volscope {

// The view depth (mm in front of the eye, along the view axis) of an index-space point.
struct DepthFunction {
    glm::dvec3 gradient{0.0, 0.0, 1.0};
    double offset = 0.0;
    double operator()(const glm::dvec3& p) const { return glm::dot(gradient, p) + offset; }
};

// The depth function of viewFromIndex (OpenGL view space, the camera looking down -z: depth = -z_view).
DepthFunction depthFromIndex(const glm::dmat4& viewFromIndex);

// A convex polygon where a plane cuts a box: 0 (no area: the plane misses, or touches only a corner or an edge) or
// 3..6 vertices in cyclic order.
struct SlicePolygon {
    int count = 0;
    std::array<glm::dvec3, 6> vertices{};
};

// The polygon where depth(p) == planeDepth cuts the box [lo, hi]. Degenerate cases: a plane through a corner or
// along an edge finds the same point on several edges (merged); a plane containing a face (a view exactly along
// an axis) finds the face's corners; a box of zero extent on an axis gives no area. Each edge is cut from its
// lower to its upper corner, so that boxes sharing a face compute bit-identical vertices on it.
SlicePolygon intersectPlaneBox(const DepthFunction& depth, double planeDepth, const glm::dvec3& lo,
                               const glm::dvec3& hi);

// Planes at depth front + (k + 0.5) * spacing, k = 0 .. count - 1: each plane stands for the slab of one spacing
// around it, as a ray sample stands for its interval (core/sampling.h), and the slabs tile [front, back].
struct SliceStack {
    double front = 0.0;
    double spacing = 1.0;
    int count = 0;
    double depth(int k) const { return front + (k + 0.5) * spacing; }
};

// The stack over the depths [nearest, farthest] of the box corners, starting no nearer than `minDepth` (a
// perspective eye's near plane).
SliceStack sliceStack(const DepthFunction& depth, const glm::dvec3& lo, const glm::dvec3& hi, double spacing,
                      double minDepth);

// The planes k of `stack` with nearest <= depth(k) <= farthest over the corners of [lo, hi]: first > last if none.
std::pair<int, int> planesCrossing(const DepthFunction& depth, const SliceStack& stack, const glm::dvec3& lo,
                                   const glm::dvec3& hi);

// Triangles (fans of the polygons) ready to draw: xyz the index-space vertex, w the plane index k (exact in float
// up to 2^24). Planes are ordered front to back or back to front; firstVertex[n] is where the n-th plane drawn
// starts (size planes + 1), so that a renderer can draw them in batches.
struct ProxyGeometry {
    std::vector<glm::vec4> vertices;
    std::vector<int> firstVertex;
    std::vector<int> planeOfBatch;  // the plane index k of each entry of firstVertex (but the last)
    std::size_t polygons = 0;
};

// Cuts every box (e.g. the volume box, or the non-empty bricks of an empty-space grid, clipped to it) by every plane
// of `stack` that crosses it. Boxes must not overlap: polygons of one plane are then disjoint on screen and need no
// order among themselves.
ProxyGeometry proxySlices(const DepthFunction& depth, const SliceStack& stack,
                          const std::vector<std::array<glm::dvec3, 2>>& boxes, bool frontToBack);
// The same for the planes drawn at positions [from, to) of that order (position 0 the first drawn): the whole
// stack's triangles, in the same order, are the concatenation of its ranges'. A renderer then holds one range's
// triangles at a time: the whole stack's were 46 M vertices at 512x512x864 (docs/BENCHMARKS.md, "Slicing at clinical
// size").
ProxyGeometry proxySlices(const DepthFunction& depth, const SliceStack& stack,
                          const std::vector<std::array<glm::dvec3, 2>>& boxes, bool frontToBack, int from, int to);
// An upper bound on the vertices proxySlices makes for the whole stack (12 a plane and box that it crosses).
std::size_t proxyVertexBound(const DepthFunction& depth, const SliceStack& stack,
                             const std::vector<std::array<glm::dvec3, 2>>& boxes);

// --- The vertex-shader proxy (Rezk-Salama & Kolb, "A Vertex Program for Efficient Box-Plane Intersection", VMV
// 2005; GPU Gems 2004 ch. 39, listing 39-1): no polygons on the CPU, one fan of 6 vertex slots per plane whose
// positions the vertex shader finds (shaders/slice_proxy.vert mirrors pathPolygon()).
enum class SliceProxy { Cpu, VertexShader };
std::optional<SliceProxy> parseSliceProxy(std::string_view name);  // "cpu" or "vertex"
const char* sliceProxyName(SliceProxy proxy);

// The corner of [lo, hi] nearest the eye (least depth), as 3 bits: bit a set takes hi[a]. Every edge away from it
// has non-decreasing depth, so each of the three monotone paths front -> back meets every plane between once.
int frontCorner(const DepthFunction& depth);

// The plane depth(p) == planeDepth through [lo, hi] by Rezk-Salama & Kolb's rule: with e0, e1, e2 the axes x, y, z,
// front corner v0 and back corner v7 = v0 ^ 7, path p runs v0 -> v0^e_p -> v0^e_p^e_(p+1) -> v7; slots 0, 2, 4
// are where the plane meets paths 0, 2, 1, and slot 2i+1 is where it meets the edge v0^e_p -> v0^e_p^e_(p+2) that
// leaves the previous slot's path toward the next (if it does; else the previous slot again). The 6 slots are then
// the polygon in cyclic order, with repeats (3 to 6 distinct points). On a path the plane is cut on the last edge
// that starts at or before it, and a slot's edge counts with both its ends: a plane through a corner, along an edge
// or containing a face (a view along an axis) then finds the corners intersectPlaneBox finds. A plane outside the
// box collapses onto the front or back corner (no area); a zero-extent box or an edge perpendicular to the view
// gives repeats, never a NaN. count is always 6.
SlicePolygon pathPolygon(const DepthFunction& depth, double planeDepth, const glm::dvec3& lo, const glm::dvec3& hi);

}  // namespace volscope
