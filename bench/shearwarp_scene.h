// What shearwarp_bench and shearwarp_profile share: the scene they render (the CT head's bone ramp), and the median
// they report.
#pragma once

#include <algorithm>
#include <vector>

#include "core/transfer_function.h"

namespace volscope::bench {

// A grey bone ramp: opacity 0 at 300 HU to 0.8 at 1500 HU, white.
inline TransferFunction boneRamp() {
    TransferFunction tf;
    tf.name = "bone-ramp";
    tf.opacityPoints = {{-3024.0, 0.0}, {300.0, 0.0}, {1500.0, 0.8}, {3071.0, 0.8}};
    tf.colorPoints = {{-3024.0, glm::dvec3(1.0)}, {3071.0, glm::dvec3(1.0)}};
    return tf;
}

// The upper median (the middle of an odd count), 0 for none.
inline double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
    return v[v.size() / 2];
}

}  // namespace volscope::bench
