// Volumes and transfer functions the renderer tests share, so that every renderer is held to the same scenes.
#pragma once

#include <memory>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>

#include "core/generators.h"
#include "core/transfer_function.h"
#include "core/volume.h"

namespace volscope::test {

// A volume of voxel type T whose voxel (i,j,k) holds valueAtIndex(i, j, k).
template <class T, class F>
std::shared_ptr<const Volume> makeVolume(const VolumeGeometry& g, F valueAtIndex, ValueMapping mapping = {}) {
    std::vector<T> voxels(static_cast<std::size_t>(g.voxelCount()));
    std::size_t n = 0;
    for (int k = 0; k < g.dims.z; ++k)
        for (int j = 0; j < g.dims.y; ++j)
            for (int i = 0; i < g.dims.x; ++i) voxels[n++] = static_cast<T>(valueAtIndex(i, j, k));
    return std::make_shared<const Volume>(g, VoxelStorage(std::move(voxels)), mapping);
}

template <class F>
std::shared_ptr<const Volume> makeFloatVolume(const VolumeGeometry& g, F valueAtIndex) {
    return makeVolume<float>(g, valueAtIndex);
}

// Marschner & Lobb (core/generators.h) at size^3; at its default 2 mm extent world coordinates are the signal's own.
inline std::shared_ptr<const Volume> makeMarschnerLobbVolume(int size) {
    return std::make_shared<const Volume>(makeMarschnerLobb(size));
}

// The same colour and opacity at every value.
inline TransferFunction constantTf(double alpha, const glm::dvec3& rgb) {
    TransferFunction tf;
    tf.opacityPoints = {{-1e6, alpha}, {1e6, alpha}};
    tf.colorPoints = {{-1e6, rgb}, {1e6, rgb}};
    return tf;
}

// Grey ramp over [lo, hi], opaque: a pixel's red is (value - lo) / (hi - lo).
inline TransferFunction greyRampTf(double lo, double hi) {
    TransferFunction tf;
    tf.opacityPoints = {{lo, 1.0}, {hi, 1.0}};
    tf.colorPoints = {{lo, glm::dvec3(0.0)}, {hi, glm::dvec3(1.0)}};
    return tf;
}

// A semi-transparent TF for the ML signal (values in [0, 1]): values below 0.3 are invisible, colour and opacity
// vary with the value.
inline TransferFunction mlCompositeTf() {
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {0.3, 0.0}, {0.6, 0.15}, {1.0, 0.4}};
    tf.colorPoints = {{0.0, {0.1, 0.2, 0.9}}, {0.5, {0.9, 0.6, 0.2}}, {1.0, {1.0, 1.0, 1.0}}};
    return tf;
}

inline glm::dmat3 rotationMatrix(const glm::dvec3& axis, double degrees) {
    return glm::dmat3(glm::rotate(glm::dmat4(1.0), glm::radians(degrees), glm::normalize(axis)));
}

}  // namespace volscope::test
