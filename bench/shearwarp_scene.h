// The scene shearwarp_bench and shearwarp_profile render: the CT head's bone ramp.
#pragma once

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

}  // namespace volscope::bench
