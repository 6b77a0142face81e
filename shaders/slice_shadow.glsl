// What the half-angle passes share (Kniss, Kindlmann & Hansen, "Interactive Volume Rendering Using
// Multi-Dimensional Transfer Functions and Direct Manipulation Widgets", Vis 2001, and Kniss, Premoze, Hansen & Ebert,
// "Interactive Translucent Volume Rendering and Procedural Modeling", Vis 2002; GPU Gems 2004 ch. 39.5.1): the planes
// are level sets depth(p) = dot(depthGradient, p) + depthOffset of the axis halfway between the view and the light,
// sliceSpacing mm apart along it; the light travels along lightTravel (index space, per world mm), and a plane's slab
// is lightSpacing mm long along a light ray.

uniform float sliceFront;    // SliceStack::front
uniform float sliceSpacing;  // SliceStack::spacing, mm along the half-angle axis
uniform vec3 depthGradient;  // DepthFunction::gradient of the half-angle axis
uniform float depthOffset;
uniform vec3 lightTravel;    // -toLight in index space
uniform float lightSpacing;  // sliceSpacing / |cos| of the half angle: the slab along a light ray

// The parts of a plane's slab that a light ray through p (on the plane) crosses on the light's side of p (before)
// and beyond it (after), in mm: half a spacing each, or to where the ray enters the box when this is the first plane
// it meets (the first plane then stands for the chord from the box's face, as the view rays' first plane does), and
// to where it leaves when this is the last. With planesAhead > 0 (the eye pass of a batch of planes,
// slicing_renderer.cpp) `ahead` also spans that many planes between p's and the last one the light buffer holds, up
// to the box's face. One box test for all three.
struct LightSlab {
    float before, after, ahead;
};

// `spacing` the slab's length along the light ray (lightSpacing, or a group of planes' in the light pass).
LightSlab lightSlab(vec3 p, float spacing, float planesAhead) {
    LightSlab s = LightSlab(0.0, 0.0, 0.0);
    float uEntry, uExit;
    if (!intersectBoxBranchless(p, lightTravel, -3.0e38, uEntry, uExit)) return s;
    s.before = -spacing < uEntry ? max(-uEntry, 0.0) : 0.5 * spacing;
    s.after = spacing > uExit ? max(uExit, 0.0) : 0.5 * spacing;
    s.ahead = -(planesAhead + 1.0) * spacing < uEntry ? max(-uEntry, 0.0) : (planesAhead + 0.5) * spacing;
    return s;
}
