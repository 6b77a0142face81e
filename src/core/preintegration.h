// Pre-integrated classification (Engel, Kraus, Ertl, "High-Quality Pre-Integrated Volume Rendering Using
// Hardware-Accelerated Pixel Shading", Graphics Hardware 2001): instead of classifying point samples, classify the
// segment between two samples, with the scalar taken to vary linearly from s_f (front) to s_b (back) across it.
// The table holds, per (s_f, s_b), the premultiplied colour and opacity of the emission-absorption integral
// (Max 1995) over a segment `segmentLength` mm long, so that a thin TF feature between two samples still shows:
// the cure for slicing artifacts at low sampling rates.
//
// Built in double precision from the rasterised 1D TF (TfTable): each segment is integrated front to back in
// sub-segments a quarter of a table entry long in value (the TF is linear between its entries), each with the
// extinction tau = -log1p(-alpha) / unitDistance of its midpoint value; in O(N^2) for N entries, as below. The
// s_f == s_b case is its limit, one sub-segment: alpha' = opacityCorrection(alpha(s), segmentLength, unitDistance), colour c(s) alpha', exactly a
// point sample of the ray-marcher. shaders/classification.glsl (lookupPreintegrated) and
// shaders/compositing.glsl (rescaleSegment) mirror lookup() and rescaleSegment().
#pragma once

#include <vector>

#include <glm/glm.hpp>

#include "core/transfer_function.h"

namespace volscope {

struct PreintegrationTable {
    int size = 0;  // size x size entries, s_f fastest
    double valueMin = 0.0;
    double valueMax = 1.0;
    double segmentLength = 1.0;  // mm
    std::vector<glm::dvec4> rgba;  // premultiplied colour, opacity

    double valueStep() const { return (valueMax - valueMin) / (size - 1); }
    const glm::dvec4& entry(int front, int back) const { return rgba[std::size_t(back) * size + front]; }
    // Bilinear between entries, with the coordinates clamped to the table, as a GL texture with LINEAR filtering
    // and texcoord (index + 0.5) / size reads it.
    glm::dvec4 lookup(double sFront, double sBack) const;
};

// Throws volscope::Error (UsageError) for a TF table with a gradient axis: the table is for 1D TFs only.
// O(N^2) in the table size: the sub-segments of one value gap all have the same length, so each gap composites
// its windows of cells from running block prefixes and suffixes (preintegration.cpp); `threads` workers (0: all
// cores) take one gap at a time, and the table does not depend on their number.
PreintegrationTable preintegrate(const TfTable& table, double segmentLength, int size = 256, int threads = 0);

// The same table composited entry by entry, sub-segment by sub-segment, front to back: O(N^3), kept to test and to
// time preintegrate() against. Its s_f == s_b limit and sub-segments are the same; the two differ by the order of
// rounding only (below 1e-12 on the tests' TFs), except where a TF entry is opaque (alpha 1): there this one
// interpolates inf - inf into a NaN, the fast one makes the cell opaque.
PreintegrationTable preintegrateReference(const TfTable& table, double segmentLength, int size = 256);

// A segment `toLength` mm long from an entry integrated over `fromLength`: the opacity corrected as for a point
// sample, 1 - (1 - alpha)^(to / from), the colour scaled alike (exact where the TF is constant over the segment).
glm::dvec4 rescaleSegment(const glm::dvec4& entry, double fromLength, double toLength);

}  // namespace volscope
