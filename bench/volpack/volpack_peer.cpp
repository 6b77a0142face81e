#include "volpack_peer.h"

#include <algorithm>
#include <cstddef>
#include <stdexcept>
#include <string>

#include <volpack.h>

namespace volscope::bench {

namespace {

// The raw voxel VolPack classifies and shades: its example programs' layout.
struct RawVoxel {
    short normal;           // 13-bit encoded normal (VolPack's own)
    unsigned char density;  // 8-bit scalar
    unsigned char gradient; // gradient magnitude, 0..VP_GRAD_MAX
};
constexpr int kNormalField = 0, kDensityField = 1, kGradientField = 2;

void check(vpContext* vpc, vpResult result, const char* what) {
    if (result != VP_OK)
        throw std::runtime_error(std::string("VolPack ") + what + ": " + vpGetErrorString(vpGetError(vpc)));
}

}  // namespace

struct VolPackPeer::State {
    vpContext* vpc = nullptr;
    std::vector<RawVoxel> voxels;
    std::vector<float> densityRamp;
    std::vector<float> shadeTable;
    std::vector<unsigned char> pixels;
    VolPackInput input;
    ~State() {
        if (vpc) vpDestroyContext(vpc);
    }
};

VolPackPeer::VolPackPeer() : state_(std::make_unique<State>()) {}
VolPackPeer::~VolPackPeer() = default;

void VolPackPeer::setup(const VolPackInput& in) {
    State& s = *state_;
    s.input = in;
    s.vpc = vpCreateContext();
    vpContext* vpc = s.vpc;
    const glm::ivec3 d = in.dims;
    check(vpc, vpSetVolumeSize(vpc, d.x, d.y, d.z), "vpSetVolumeSize");
    check(vpc, vpSetVoxelSize(vpc, sizeof(RawVoxel), 3, 1, 1), "vpSetVoxelSize");
    check(vpc, vpSetVoxelField(vpc, kNormalField, sizeof(short), offsetof(RawVoxel, normal), VP_NORM_MAX),
          "vpSetVoxelField");
    check(vpc, vpSetVoxelField(vpc, kDensityField, 1, offsetof(RawVoxel, density), 255), "vpSetVoxelField");
    check(vpc, vpSetVoxelField(vpc, kGradientField, 1, offsetof(RawVoxel, gradient), VP_GRAD_MAX),
          "vpSetVoxelField");
    s.voxels.assign(std::size_t(d.x) * d.y * d.z, RawVoxel{});
    const int xs = sizeof(RawVoxel), ys = xs * d.x, zs = ys * d.y;
    check(vpc, vpSetRawVoxels(vpc, s.voxels.data(), int(s.voxels.size() * sizeof(RawVoxel)), xs, ys, zs),
          "vpSetRawVoxels");
    check(vpc,
          vpVolumeNormals(vpc, const_cast<unsigned char*>(in.density.data()), int(in.density.size()), kDensityField,
                          kGradientField, kNormalField),
          "vpVolumeNormals");
    s.densityRamp = in.opacity;
    check(vpc, vpSetClassifierTable(vpc, 0, kDensityField, s.densityRamp.data(), int(256 * sizeof(float))),
          "vpSetClassifierTable");
    check(vpc, vpSetd(vpc, VP_MIN_VOXEL_OPACITY, in.minVoxelOpacity), "VP_MIN_VOXEL_OPACITY");
    check(vpc, vpClassifyVolume(vpc), "vpClassifyVolume");

    // Shading: one material, white (grey) or coloured through the shade table's channels.
    const int channels = in.rgb ? 3 : 1;
    s.shadeTable.assign(std::size_t(VP_NORM_MAX + 1) * channels, 0.0f);
    check(vpc,
          vpSetLookupShader(vpc, channels, 1, kNormalField, s.shadeTable.data(),
                            int(s.shadeTable.size() * sizeof(float)), 0, nullptr, 0),
          "vpSetLookupShader");
    const Material& m = in.material;
    check(vpc, vpSetMaterial(vpc, VP_MATERIAL0, VP_AMBIENT, VP_BOTH_SIDES, m.ambient, m.ambient, m.ambient), "mat");
    check(vpc, vpSetMaterial(vpc, VP_MATERIAL0, VP_DIFFUSE, VP_BOTH_SIDES, m.diffuse, m.diffuse, m.diffuse), "mat");
    check(vpc, vpSetMaterial(vpc, VP_MATERIAL0, VP_SPECULAR, VP_BOTH_SIDES, m.specular, m.specular, m.specular),
          "mat");
    check(vpc, vpSetMaterial(vpc, VP_MATERIAL0, VP_SHINYNESS, VP_BOTH_SIDES, m.specularPower, 0.0, 0.0), "mat");
    check(vpc, vpSetLight(vpc, VP_LIGHT0, VP_DIRECTION, in.lightDirection.x, in.lightDirection.y,
                          in.lightDirection.z),
          "light");
    check(vpc, vpSetLight(vpc, VP_LIGHT0, VP_COLOR, 1.0, 1.0, 1.0), "light");
    check(vpc, vpEnable(vpc, VP_LIGHT0, 1), "light");
    check(vpc, vpEnable(vpc, VP_DEPTH_CUE, 0), "depth cue");

    // View: the model matrix carries everything (VolPack's matrices are [row][column], column vectors).
    check(vpc, vpCurrentMatrix(vpc, VP_MODEL), "matrix");
    vpMatrix4 model;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) model[r][c] = in.eyeFromObject[c][r];
    check(vpc, vpSetMatrix(vpc, model), "vpSetMatrix");
    check(vpc, vpCurrentMatrix(vpc, VP_VIEW), "matrix");
    check(vpc, vpIdentityMatrix(vpc), "matrix");
    check(vpc, vpCurrentMatrix(vpc, VP_PROJECT), "matrix");
    check(vpc, vpIdentityMatrix(vpc), "matrix");
    check(vpc, vpWindow(vpc, VP_PARALLEL, -0.5, 0.5, -0.5, 0.5, -0.5, 0.5), "vpWindow");
    check(vpc, vpCurrentMatrix(vpc, VP_MODEL), "matrix");

    s.pixels.assign(std::size_t(in.width) * in.height * channels, 0);
    check(vpc,
          vpSetImage(vpc, s.pixels.data(), in.width, in.height, in.width * channels,
                     in.rgb ? VP_RGB : VP_LUMINANCE),
          "vpSetImage");
    check(vpc, vpSetd(vpc, VP_MAX_RAY_OPACITY, in.maxRayOpacity), "VP_MAX_RAY_OPACITY");
}

void VolPackPeer::render() {
    vpContext* vpc = state_->vpc;
    check(vpc, vpShadeTable(vpc), "vpShadeTable");
    check(vpc, vpRenderClassifiedVolume(vpc), "vpRenderClassifiedVolume");
}

Image VolPackPeer::image() const {
    const State& s = *state_;
    const int w = s.input.width, h = s.input.height, channels = s.input.rgb ? 3 : 1;
    Image image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            // VolPack's image row 0 is the bottom.
            const unsigned char* p = s.pixels.data() + (std::size_t(h - 1 - y) * w + x) * channels;
            const double r = p[0] / 255.0, g = p[channels > 1 ? 1 : 0] / 255.0, b = p[channels > 1 ? 2 : 0] / 255.0;
            image.at(x, y) = glm::dvec4(r, g, b, 1.0);
        }
    return image;
}

VolPackInput volPackInputFor(const Scene& scene, const std::vector<std::uint8_t>& levels, const Camera& camera,
                             int size) {
    const VolumeGeometry& g = scene.volume().geometry();
    VolPackInput in;
    in.dims = g.dims;
    in.density = levels;
    in.opacity.resize(256);
    const ValueMapping& mapping = scene.volume().valueMapping();
    for (int l = 0; l < 256; ++l) in.opacity[l] = static_cast<float>(scene.tfTable().lookup(mapping.apply(l), 0).a);
    // VolPack's object space from index space: largest dimension spans 1, voxel centres about the origin.
    const int maxDim = std::max({g.dims.x, g.dims.y, g.dims.z});
    glm::dmat4 indexFromObject{static_cast<double>(maxDim)};
    indexFromObject[3] = glm::dvec4(0.5 * (glm::dvec3(g.dims) - 1.0), 1.0);
    const glm::dvec2 half = camera.halfExtent(1.0);
    glm::dmat4 eyeFromView(1.0);
    // VolPack's viewer looks along +z of its eye space (measured: with our -z it composites from behind), so z
    // flips; x and y, and so the image, are ours.
    eyeFromView[0][0] = eyeFromView[1][1] = 0.5 / half.y;
    eyeFromView[2][2] = -0.5 / half.y;
    eyeFromView[3][2] = -0.5 / half.y * camera.distance;
    in.eyeFromObject = eyeFromView * camera.viewFromWorld() * g.worldFromIndex() * indexFromObject;
    in.material = scene.material;
    in.lightDirection = glm::dvec3(0.0, 0.0, 1.0);
    in.width = in.height = size;
    return in;
}

}  // namespace volscope::bench
