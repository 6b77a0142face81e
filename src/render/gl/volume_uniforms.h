// The uniforms of the shared shader includes (shaders/camera_ray.glsl, sampling.glsl, gradient.glsl,
// classification.glsl, shading.glsl), set once here for every GL renderer that includes them: computed in double
// as the reference computes them, in the volume texture's shader units (gl_textures.h), then rounded once to float.
// The program must be in use.
#pragma once

#include <glad/gl.h>

#include "core/camera.h"
#include "core/preintegration.h"
#include "core/scene.h"
#include "render/gl/gl_textures.h"

namespace volscope::gl {

// camera_ray.glsl: indexFromView, worldFromViewAxes, halfExtent, viewportSize, perspective.
void setCameraRayUniforms(GLuint program, const Camera& camera, const VolumeGeometry& geometry, int width, int height);
// sampling.glsl and gradient.glsl: volumeDims, valueSign, volumeSpacing, worldFromIndexAxes.
void setVolumeUniforms(GLuint program, const Volume& volume, const VolumeTextureFormat& format);
// classification.glsl: the TF table's size and value axis.
void setTfUniforms(GLuint program, const TfTable& table, const VolumeTextureFormat& format);
// classification.glsl: the pre-integration table's size and value axis.
void setPreintegrationUniforms(GLuint program, const PreintegrationTable& table, const VolumeTextureFormat& format);
// shading.glsl (VS_MAX_LIGHTS): material, lights (headlights turned into world space), minGradient.
void setShadingUniforms(GLuint program, const Scene& scene, const VolumeTextureFormat& format,
                        const glm::dmat4& worldFromView);

// The pre-integration table as a size x size RGBA32F texture, s_f fastest (NEAREST unless `linear`).
Texture uploadPreintegrationTable(const PreintegrationTable& table, bool linear);

}  // namespace volscope::gl
