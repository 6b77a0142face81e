// Is this GL's fixed-function linear filtering as precise as interpolating by hand? GPUs typically quantise the
// filter weights (NVIDIA: 8 fractional bits, per the CUDA programming guide's "Linear Filtering" appendix), which puts
// an error of up to 1/512 of the neighbouring texels' difference into every sample: ~2 HU at a 1000 HU bone edge.
// llvmpipe filters 16-bit and float formats with float weights, but 8-bit ones on a fixed-point path. Rather than
// trusting either, volscope measures it once per context and format: a 2x1x1 3D (or 2x1 2D) texture holding 0 and
// 1 is sampled at 997 fractions between the texels and compared with the fraction itself.
#pragma once

#include <map>

#include <glad/gl.h>

namespace volscope::gl {

// Largest |filtered - exact| for texels 0 and 1 (normalised), for `internalFormat` in a 3D (`is3D`) or 2D texture.
// Needs a current context; restores the GL state it changes.
double measureLinearFilterError(GLenum internalFormat, bool is3D);

// The same, cached per (format, dimensionality) for the current context's lifetime (owned by a renderer).
class FilteringProbe {
public:
    double error(GLenum internalFormat, bool is3D);
    // Filtering whose error is below float rounding of a unit step: indistinguishable from the exact interpolation.
    bool isExact(GLenum internalFormat, bool is3D) { return error(internalFormat, is3D) <= kExactTolerance; }
    static constexpr double kExactTolerance = 1e-6;  // ~8 float ulps of 1; an 8-bit weight is off by up to 2e-3

private:
    std::map<std::pair<GLenum, bool>, double> cache_;
};

}  // namespace volscope::gl
