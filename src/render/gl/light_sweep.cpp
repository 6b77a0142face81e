#include "render/gl/light_sweep.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <glad/gl.h>

#include "core/error.h"
#include "render/gl/gl_textures.h"
#include "render/gl/volume_uniforms.h"

namespace volscope::gl {

namespace {

constexpr int kWorkGroupSize = 8;  // light_sweep.comp's local_size_x and _y

std::string dimsText(const glm::ivec3& n) {
    return std::to_string(n.x) + "x" + std::to_string(n.y) + "x" + std::to_string(n.z);
}

// An empty float texture for image stores; NEAREST without mipmaps, so that it is complete for an image unit.
Texture makeImageTexture(GLenum target, const glm::ivec3& n, GLenum internalFormat, bool linear) {
    while (glGetError() != GL_NO_ERROR) {
    }
    Texture texture = makeTexture();
    glBindTexture(target, texture.id());
    setTextureSampling(target, linear);
    if (target == GL_TEXTURE_3D)
        glTexImage3D(GL_TEXTURE_3D, 0, GLint(internalFormat), n.x, n.y, n.z, 0, GL_RGBA, GL_FLOAT, nullptr);
    else
        glTexImage2D(GL_TEXTURE_2D, 0, GLint(internalFormat), n.x, n.y, 0, GL_RGBA, GL_FLOAT, nullptr);
    checkGlError("making the " + dimsText(n) + " light volume texture");
    return texture;
}

void bindImage(GLuint unit, const Texture& texture, GLenum format) {
    glBindImageTexture(unit, texture.id(), 0, GL_TRUE, 0, GL_READ_WRITE, format);
}

void dispatchSlice(const glm::ivec2& sliceDims) {
    glDispatchCompute(GLuint((sliceDims.x + kWorkGroupSize - 1) / kWorkGroupSize),
                      GLuint((sliceDims.y + kWorkGroupSize - 1) / kWorkGroupSize), 1);
    glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT);  // the next dispatch reads what this one stored
}

}  // namespace

glm::ivec3 lightVolumeDims(const glm::ivec3& volumeDims, std::size_t maxVoxels) {
    auto count = [](const glm::ivec3& n) { return std::size_t(n.x) * std::size_t(n.y) * std::size_t(n.z); };
    if (count(volumeDims) <= maxVoxels) return volumeDims;
    double factor = std::cbrt(double(count(volumeDims)) / double(maxVoxels));
    for (;;) {
        const glm::ivec3 n = glm::max(glm::ivec3(glm::ceil(glm::dvec3(volumeDims) / factor)), glm::ivec3(1));
        if (count(n) <= maxVoxels) return n;
        factor *= 1.01;  // the rounding up took it over
    }
}

bool canSweepLightVolume(const ProgramCache& programs) { return programs.glslVersion() >= 450; }

Texture makeGradientsWithLight(const Volume& volume, const VolumeTextureFormat& format) {
    LightVolume whole;
    whole.dims = volume.dims();
    whole.transmittance.assign(std::size_t(volume.geometry().voxelCount()), 1.0f);
    return uploadGridGradientsWithLight(volume, format, whole, true);
}

void sweepLightVolume(ProgramCache& programs, const VolumeResources& resources, const Scene& scene,
                      const glm::dvec3& toLight, const glm::ivec3& dims, bool inGradient, bool translucent,
                      bool secondDerivative, bool hardwareFiltering, LightVolumeTextures& light) {
    VS_CHECK(canSweepLightVolume(programs));
    const Volume& volume = scene.volume();
    const VolumeGeometry& g = volume.geometry();
    VS_CHECK(!inGradient || (dims == g.dims && !resources.bricked() && light.transmittance));
    light.dims = dims;
    light.indirect = {};
    if (!inGradient) light.transmittance = makeImageTexture(GL_TEXTURE_3D, dims, GL_R32F, true);
    if (translucent) light.indirect = makeImageTexture(GL_TEXTURE_3D, dims, GL_RGBA32F, true);

    // computeLightVolume's geometry, in the light grid's index units (lightScale volume voxels per light voxel).
    const glm::dvec3 lightScale = glm::dvec3(g.dims) / glm::dvec3(dims);
    const LightSweepAxes axes =
        lightSweepAxes((glm::dmat3(g.indexFromWorld()) * -glm::normalize(toLight)) / lightScale);
    const int a = axes.a, u = axes.u, v = axes.v;
    const glm::dvec3 back = axes.back;
    const double segmentMm = axes.segmentMm;
    const bool increasing = axes.increasing;
    const glm::ivec2 sliceDims(dims[u], dims[v]);
    auto unit = [](int axis) {
        glm::ivec3 e(0);
        e[axis] = 1;
        return e;
    };

    std::vector<std::string> defines = {"VS_MAX_LIGHTS 1"};
    const TfTable& table = scene.tfTable();
    if (table.gradientCount > 1) defines.push_back("VS_TF_USES_GRADIENT");
    if (secondDerivative) defines.push_back("VS_TF_USES_SECOND_DERIVATIVE");
    if (resources.bricked()) defines.push_back("VS_BRICKED");
    if (hardwareFiltering) defines.push_back("VS_HARDWARE_FILTERING");
    if (inGradient) defines.push_back("VS_LIGHT_IN_GRADIENT");
    if (translucent) defines.push_back("VS_TRANSLUCENCY");
    const GLuint sweep = programs.getCompute("light_sweep.comp", defines).id();
    const GLuint blur = translucent ? programs.getCompute("light_sweep.comp", {"VS_LIGHT_SWEEP_BLUR"}).id() : 0;

    glUseProgram(sweep);
    setVolumeUniforms(sweep, volume, resources.format());
    setTfUniforms(sweep, table, resources.format());
    setClipPlaneUniforms(sweep, scene);
    if (resources.bricked()) resources.setBrickUniforms(sweep);
    resources.bindSamplers(sweep, {.secondDerivative = secondDerivative});
    const Uniforms s(sweep);
    const RayRegion region = scene.rayRegion();
    s.setVec3("boxMin", region.boxMin);
    s.setVec3("boxMax", region.boxMax);
    s.setFloat("unitDistance", scene.unitDistance());
    s.setIvec3("axisA", unit(a));
    s.setIvec3("axisU", unit(u));
    s.setIvec3("axisV", unit(v));
    glUniform2i(glGetUniformLocation(sweep, "sliceDims"), sliceDims.x, sliceDims.y);
    s.setVec3("back", back);
    s.setFloat("segmentMm", segmentMm);
    s.setVec3("lightScale", lightScale);
    const GLint sliceAt = glGetUniformLocation(sweep, "slice"), previousAt = glGetUniformLocation(sweep, "previousSlice"),
                stepAt = glGetUniformLocation(sweep, "sweepStep");

    Texture current, scratch, blurred;  // the forward-scattered light of one slice, dims[u] x dims[v]
    GLint blurStepAt = -1, blurH0At = -1, blurFAt = -1, blurWAt = -1;
    if (translucent) {
        const glm::ivec3 n(sliceDims, 1);
        current = makeImageTexture(GL_TEXTURE_2D, n, GL_RGBA32F, false);
        scratch = makeImageTexture(GL_TEXTURE_2D, n, GL_RGBA32F, false);
        blurred = makeImageTexture(GL_TEXTURE_2D, n, GL_RGBA32F, false);
        glUseProgram(blur);
        glUniform2i(glGetUniformLocation(blur, "sliceDims"), sliceDims.x, sliceDims.y);
        blurStepAt = glGetUniformLocation(blur, "blurStep");
        blurH0At = glGetUniformLocation(blur, "blurH0");
        blurFAt = glGetUniformLocation(blur, "blurF");
        blurWAt = glGetUniformLocation(blur, "blurW");
    }
    const GLenum transmittanceFormat = inGradient ? GL_RGBA32F : GL_R32F;
    const glm::dvec3 lightSpacing = g.spacing * lightScale;
    const int n = dims[a];
    for (int step = 0; step < n; ++step) {
        const int slice = increasing ? step : n - 1 - step;
        glUseProgram(sweep);
        glUniform1i(sliceAt, slice);
        glUniform1i(previousAt, increasing ? slice - 1 : slice + 1);
        glUniform1i(stepAt, step);
        bindImage(0, light.transmittance, transmittanceFormat);
        if (translucent) {
            bindImage(1, light.indirect, GL_RGBA32F);
            bindImage(2, current, GL_RGBA32F);
            bindImage(3, blurred, GL_RGBA32F);
        }
        dispatchSlice(sliceDims);
        if (!translucent) continue;
        // The CPU sweep's blur for the cone's variance at the next slice (core/light_volume.h), along u then v.
        const double variance = coneBlurVarianceMm2(step, segmentMm);
        glUseProgram(blur);
        for (int pass = 0; pass < 2; ++pass) {
            const double spacing = lightSpacing[pass == 0 ? u : v];
            const ConeBlurKernel kernel = coneBlurKernel(variance / (spacing * spacing));
            glUniform2i(blurStepAt, pass == 0 ? 1 : 0, pass == 0 ? 0 : 1);
            glUniform1i(blurH0At, kernel.h0);
            glUniform1f(blurFAt, float(kernel.f));
            glUniform1f(blurWAt, float(kernel.w));
            bindImage(3, pass == 0 ? current : scratch, GL_RGBA32F);
            bindImage(4, pass == 0 ? scratch : blurred, GL_RGBA32F);
            dispatchSlice(sliceDims);
        }
    }
    glMemoryBarrier(GL_TEXTURE_FETCH_BARRIER_BIT | GL_TEXTURE_UPDATE_BARRIER_BIT);  // the ray-marcher samples them
    for (GLuint i = 0; i < 5; ++i) glBindImageTexture(i, 0, 0, GL_FALSE, 0, GL_READ_ONLY, GL_R32F);
    checkGlError("sweeping the " + dimsText(dims) + " light volume");
}

LightVolume readLightVolume(const LightVolumeTextures& light, bool inGradient) {
    const glm::ivec3 n = light.dims;
    const std::size_t count = std::size_t(n.x) * n.y * n.z;
    LightVolume out;
    out.dims = n;
    std::vector<float> rgba(4 * count);
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    glBindTexture(GL_TEXTURE_3D, light.transmittance.id());
    if (inGradient) {
        glGetTexImage(GL_TEXTURE_3D, 0, GL_RGBA, GL_FLOAT, rgba.data());
        out.transmittance.resize(count);
        for (std::size_t i = 0; i < count; ++i) out.transmittance[i] = rgba[4 * i + 3];
    } else {
        out.transmittance.resize(count);
        glGetTexImage(GL_TEXTURE_3D, 0, GL_RED, GL_FLOAT, out.transmittance.data());
    }
    if (light.indirect) {
        glBindTexture(GL_TEXTURE_3D, light.indirect.id());
        glGetTexImage(GL_TEXTURE_3D, 0, GL_RGBA, GL_FLOAT, rgba.data());
        out.indirect.resize(count);
        for (std::size_t i = 0; i < count; ++i) out.indirect[i] = glm::vec3(rgba[4 * i], rgba[4 * i + 1], rgba[4 * i + 2]);
    }
    checkGlError("reading the light volume back");
    return out;
}

}  // namespace volscope::gl
