// Renders the box phantom with the reference renderer through the installed headers and libraries.
#include <cstdio>
#include <memory>

#include "core/generators.h"
#include "io/image_io.h"
#include "render/renderers.h"

int main(int argc, char** argv) {
    using namespace volscope;
    auto box = std::make_shared<const Volume>(makeBox(16));  // every voxel 200
    TransferFunction tf;
    tf.opacityPoints = {{0, 0}, {255, 0.5}};
    tf.colorPoints = {{0, {1, 1, 1}}, {255, {1, 0.8, 0.6}}};
    const Scene scene(box, tf);
    Camera camera = frameVolume(box->geometry());
    fitToVolume(camera, box->geometry(), 1.0);
    RenderSettings settings;
    settings.width = settings.height = 48;
    RenderStats stats;
    const Image image = makeRenderer("reference")->render(scene, camera, settings, stats);
    writeImage(image, argc > 1 ? argv[1] : "box.png");
    const double centre = image.at(24, 24).a, corner = image.at(0, 0).a;
    std::printf("centre alpha %.6f corner alpha %.6f\n", centre, corner);
    // A ray through the box crosses 16 voxels of opacity 0.39 (value 200) per unit distance: all but opaque. The
    // corner sees none of it.
    const bool expected = centre > 0.99 && corner == 0.0;
    if (!expected) std::fprintf(stderr, "render_box: CHECK failed: the box should be opaque in the centre only\n");
    return expected ? 0 : 1;
}
