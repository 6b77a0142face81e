// The vertex-shader proxy of view-aligned slicing (Rezk-Salama & Kolb, "A Vertex Program for Efficient Box-Plane
// Intersection", VMV 2005; GPU Gems 2004 ch. 39, listing 39-1): one instance per plane, 12 vertices (the fan of a
// 6-slot polygon) of one static buffer holding only the slot numbers; this shader intersects the plane with the box's
// edges along the three paths from the front corner to the back one. It mirrors pathPolygon() in
// core/proxy_slices.cpp, whose test holds it against the CPU polygons; see there for the order of the slots.
// The vertex only decides which pixels a plane covers; slice.frag puts the sample on the pixel's own ray.
layout(location = 0) in float vertexSlot;
uniform mat4 clipFromIndex;
uniform vec3 proxyMin;        // the box cut (the volume's, or the bounding box of its non-empty bricks)
uniform vec3 proxyMax;
uniform int frontCorner;      // core frontCorner(): bit a set takes proxyMax[a]
uniform vec3 depthGradient;   // DepthFunction::gradient (mm of view depth per index unit)
uniform float firstPlaneDepth;  // depth of plane 0 minus the front corner's depth (mm; computed in double)
uniform float sliceSpacing;
uniform int firstPlane;       // plane of instance 0 of this draw, and +1 or -1 per instance
uniform int planeStep;
flat out int planeIndex;

vec3 corner(int bits) {
    bits ^= frontCorner;
    return vec3((bits & 1) != 0 ? proxyMax.x : proxyMin.x, (bits & 2) != 0 ? proxyMax.y : proxyMin.y,
                (bits & 4) != 0 ? proxyMax.z : proxyMin.z);
}

float depthOf(int bits) { return dot(depthGradient, corner(bits) - corner(0)); }

vec3 onEdge(int i, int j, float di, float dj, float plane) {
    float lambda = dj > di ? clamp((plane - di) / (dj - di), 0.0, 1.0) : 0.0;
    return corner(i) + lambda * (corner(j) - corner(i));
}

vec3 onPath(int p, float plane) {
    int a = 1 << p, b = a | (1 << ((p + 1) % 3));
    float da = depthOf(a), db = depthOf(b), dBack = depthOf(7);
    if (plane >= db) return onEdge(b, 7, db, dBack, plane);
    if (plane >= da) return onEdge(a, b, da, db, plane);
    return onEdge(0, a, 0.0, da, plane);
}

void main() {
    int k = firstPlane + planeStep * gl_InstanceID;
    float plane = firstPlaneDepth + float(k) * sliceSpacing;
    // Outside [front, back] no polygon: every slot at the front corner (pathPolygon's rule).
    if (!(plane >= 0.0 && plane <= depthOf(7))) {
        gl_Position = clipFromIndex * vec4(corner(0), 1.0);
        planeIndex = k;
        return;
    }
    int slot = int(vertexSlot);
    int p = slot < 2 ? 0 : (slot < 4 ? 2 : 1);  // paths 0, 2, 1 (pathPolygon's kPathOfSlot)
    vec3 v = onPath(p, plane);
    if ((slot & 1) != 0) {
        int a = 1 << p, c = a | (1 << ((p + 2) % 3));
        float da = depthOf(a), dc = depthOf(c);
        if (plane >= da && plane <= dc) v = onEdge(a, c, da, dc, plane);
    }
    gl_Position = clipFromIndex * vec4(v, 1.0);
    planeIndex = k;
}
