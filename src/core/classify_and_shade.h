// One sample's step from value to composited colour, written once: the TF at the sample's value (and gradient
// magnitude, and f'' under boundary emphasis: Kindlmann & Durkin 1998), the opacity corrected for the segment the
// sample stands for, Blinn-Phong under the scene's lights, premultiplied (optics.h; Levoy 1988, Max 1995). A sample
// the TF makes invisible whatever its gradient is dropped before its gradient is computed.
// The reference calls this; shaders/classify_and_shade.glsl mirrors it under the same name for the GL renderers.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/optics.h"
#include "core/scene.h"
#include "core/transfer_function.h"

namespace volscope {

struct WorldLight {
    glm::dvec3 toLight;  // unit, world space
    glm::dvec3 color;
};

// What classifyAndShade needs that does not depend on the sample, made once per frame.
struct ClassifyAndShadeContext {
    const TfTable* table = nullptr;
    bool tfUsesGradient = false;          // the table has a gradient axis
    bool tfUsesSecondDerivative = false;  // and a third axis, f'' (boundary emphasis)
    // Per value entry of the table, its largest alpha over every gradient row (only when tfUsesGradient): a sample
    // whose neighbouring entries are all 0 here is invisible whatever its gradient, so its gradient is not needed.
    std::vector<float> maxAlphaOverGradient;
    double unitDistance = 1.0;
    bool shade = false;
    Material material;
    std::vector<WorldLight> lights;  // headlights turned into world space (only when shading)
    double minGradient = 0.0;        // kMinGradientFraction of the volume's largest gradient (only when shading)

    // Conservative: false only when the opacity is 0 at this value for every gradient magnitude. The entries read
    // are those TfTable::lookup interpolates between (as in TfTable::maxAlphaOver).
    bool mayBeVisible(double value) const {
        const TfTable& t = *table;
        const double x = (value - t.valueMin) / t.valueStep();
        if (!(x == x)) return true;  // NaN: let lookup decide
        const int last = t.valueCount - 1;
        const int i0 = static_cast<int>(std::clamp(std::floor(x), 0.0, double(last)));
        const int i1 = static_cast<int>(std::clamp(std::ceil(x), 0.0, double(last)));
        return maxAlphaOverGradient[i0] > 0.0f || maxAlphaOverGradient[i1] > 0.0f;
    }

    // Blinn-Phong summed over the lights.
    glm::dvec3 shadeSample(const glm::dvec3& rgb, const glm::dvec3& gradient, const glm::dvec3& toEye) const {
        glm::dvec3 sum(0.0);
        for (const WorldLight& light : lights)
            sum += shadeBlinnPhong(rgb, gradient, minGradient, light.toLight, toEye, light.color, material);
        return sum;
    }
};

// The context of a frame of `scene` seen by `camera`; lights and minGradient only in composite mode with
// Material::shade (the other modes classify once per ray, unshaded).
ClassifyAndShadeContext makeClassifyAndShadeContext(const Scene& scene, const Camera& camera, bool compositeMode);

// The sample at index-space point p with value `value`, standing for `length` mm of its ray: false when it adds
// nothing (zero alpha), else its premultiplied colour and corrected opacity in `premultiplied`. `grid` gives
// gradient(p) and secondDerivative(p) (VoxelGrid); toEye is the unit direction to the eye in world space.
template <class Grid>
bool classifyAndShade(const ClassifyAndShadeContext& c, const Grid& grid, const glm::dvec3& p, double value,
                      double length, const glm::dvec3& toEye, glm::dvec4& premultiplied) {
    const TfTable& table = *c.table;
    glm::dvec4 classified;
    glm::dvec3 gradient(0.0);
    bool haveGradient = false;
    if (c.tfUsesGradient) {
        if (!c.mayBeVisible(value)) return false;
        gradient = grid.gradient(p);
        haveGradient = true;
        classified = c.tfUsesSecondDerivative
                         ? table.lookup(value, gradientMagnitude(gradient), grid.secondDerivative(p))
                         : table.lookup(value, gradientMagnitude(gradient));
    } else {
        classified = table.lookup(value, 0.0);
    }
    // A zero-alpha sample would add exactly 0 to colour and alpha: skip it (and its gradient).
    if (!(classified.a > 0.0)) return false;
    const double alpha = opacityCorrection(classified.a, length, c.unitDistance);
    glm::dvec3 rgb(classified);
    if (c.shade) {
        if (!haveGradient) gradient = grid.gradient(p);
        rgb = c.shadeSample(rgb, gradient, toEye);
    }
    premultiplied = premultiply(rgb, alpha);
    return true;
}

}  // namespace volscope
