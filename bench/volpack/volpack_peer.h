// The peer: VolPack 1.0b3 (Lacroute's own shear-warp library, Debian libvolpack1-dev) rendering the same volume,
// classification and view as volscope's shear-warp, for the benchmark. VolPack takes 8-bit scalars, computes its
// own 13-bit normals and gradients (vpVolumeNormals), classifies into its run-length encoded volume
// (vpClassifyVolume) and renders it (vpRenderClassifiedVolume) with a shading lookup table (vpShadeTable).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/image.h"
#include "core/optics.h"
#include "core/scene.h"

namespace volscope::bench {

struct VolPackInput {
    glm::ivec3 dims{1};
    std::vector<std::uint8_t> density;  // x fastest
    std::vector<float> opacity;         // 256 entries: opacity of each density value
    bool rgb = false;  // an RGB image (VolPack colours by material: white here, so the channels are equal)
    // VolPack's object space: the volume centred at the origin, its largest dimension spanning [-1/2, 1/2], cubic
    // voxels. eyeFromObject takes it to VolPack's eye space, where the image window is [-1/2, 1/2]^2.
    glm::dmat4 eyeFromObject{1.0};
    Material material;
    glm::dvec3 lightDirection{0.0, 0.0, 1.0};  // in eye space, toward the light
    double maxRayOpacity = 0.999;
    double minVoxelOpacity = 0.0;
    int width = 512, height = 512;
};

// The peer's input for a scene whose volume stores 8-bit levels (`levels`, x fastest, the volume's own voxels): the
// transfer function's opacity at zero gradient for each level's value, the scene's material, a headlight, and the
// camera's parallel view at size x size.
VolPackInput volPackInputFor(const Scene& scene, const std::vector<std::uint8_t>& levels, const Camera& camera,
                             int size);

class VolPackPeer {
public:
    VolPackPeer();
    ~VolPackPeer();
    // Normals and classification; throws std::runtime_error with VolPack's message.
    void setup(const VolPackInput& input);
    // One frame: the shading table and the render (what an interactive VolPack program does per frame).
    void render();
    // The last frame as an Image over a black background, row 0 at the top.
    Image image() const;

private:
    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace volscope::bench
