// View-aligned 3D-texture slicing (Ikits, Kniss, Lefohn, Hansen, "Volume Rendering Techniques", GPU Gems 2004,
// ch. 39): planes perpendicular to the view axis, spaced by the ray-marcher's step, cut by the volume's box into
// proxy polygons on the CPU (core/proxy_slices.h), textured from the 3D volume, classified, shaded and opacity
// corrected per fragment with the ray-marcher's shader includes and textures (shaders/slice.frag,
// volume_resources.h), and blended in plane order with premultiplied colour into a float target:
// - back to front: (ONE, ONE_MINUS_SRC_ALPHA), "over";
// - front to back: (ONE_MINUS_DST_ALPHA, ONE), "under" (Porter & Duff 1984), which allows the opacity skip.
// The polygons may instead be made by the vertex shader (SlicingOptions::proxy, Rezk-Salama & Kolb 2005).
// Options: pre-integrated classification of the segment between planes for 1D TFs (Engel, Kraus, Ertl 2001;
// core/preintegration.h), rebuilt only when the TF revision or the spacing changes; an 8-bit target (to measure
// what it costs); two skips, each switchable:
// - empty bricks: no polygon (or part of one) is made in bricks of the ray-marcher's brick grid (brick_grid.h) that
//   the TF makes invisible; polygons are cut per non-empty brick instead of over the whole box. With
//   pre-integration a segment reaches one spacing behind its plane, so the grid is dilated by one brick (and the
//   skip is off for spacings over a brick);
// - opaque image (front to back, RenderSettings::earlyTermination): planes are drawn in batches; before each batch
//   a pass marks the pixels whose accumulated opacity has reached terminationAlpha (or that the box does not
//   cover) in the depth buffer, so that later fragments there are rejected by the depth test, and an occlusion
//   query counts them: once every pixel is marked, the remaining planes are not drawn.
// Shadows (RenderSettings::shadows, one light, shaded TFs): half-angle slicing (Kniss, Premoze, Hansen & Ebert,
// "Interactive Translucent Volume Rendering and Procedural Modeling", Vis 2002; GPU Gems 2004 ch. 39.5.1): the planes
// are perpendicular to the axis halfway between the view and the light's travel (or the reversed view, when the light
// faces the eye: the eye's planes then blend back to front), spaced so that the view and light rays are sampled at the
// step; each plane is drawn into the eye's image, lit by what the light buffer (an RGBA32F target seen from the
// light, SlicingOptions::lightBufferSize) leaves of the light, then into the light buffer, a batch of planes at a time
// (SlicingOptions::shadowBatchVoxels): the batch's planes between a sample and the buffer attenuate its light through
// one sample at their middle. Under shadows the planes are the CPU's, classification is per point (no
// pre-integration) and the opacity skip is off. With translucency (Lighting::translucency > 0) the light buffer's rgb
// carries the forward-scattered light's chromatic transmittance (core/optics.h, Kniss et al. 2003), blurred over the
// forward-scattered light's cone once a batch from one light buffer into a second (shaders/slice_light_blur.frag),
// then multiplied in plane by plane (shaders/slice_light.frag).
// Composite mode only.
//
// Stats: stages "upload", "proxy" (the polygons), "slice" (drawing to glFinish), "readback"; samplesTaken
// (fragments shaded, from an occlusion query); extra: planes, polygons (the vertex proxy: planes drawn as
// instances), vertices (uploaded this frame), vertex_proxy, planes_drawn, bricks,
// bricks_empty, preintegrated, preintegration_ms (when the table was rebuilt this frame), uploaded_volume,
// uploaded_tf, hardware_filtering.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <string_view>

#include "core/proxy_slices.h"
#include "render/gl/brick_pool.h"
#include "render/gl/gl_context.h"
#include "render/renderer.h"

namespace volscope {

struct SlicingOptions {
    enum class BlendOrder { FrontToBack, BackToFront };
    BlendOrder blendOrder = BlendOrder::FrontToBack;
    bool emptySpaceSkipping = true;
    // Where the proxy polygons are made: on the CPU per frame (core/proxy_slices.h; per non-empty brick with the
    // empty-brick skip), or in the vertex shader (shaders/slice_proxy.vert, Rezk-Salama & Kolb 2005: one static
    // buffer, one instance per plane; with the empty-brick skip it cuts the bounding box of the non-empty bricks).
    // The CPU is the default, measured faster: on llvmpipe (CT head, ct-bone, 256^2, opaque skip on; EGL; medians
    // of 3 frames, the two alternating) the vertex proxy's frame took 1.32x the CPU's at 0.5 voxel with the brick
    // skip (1.35x at 0.25, 1.85x at 1): the non-empty bricks' bounding box is the whole head's box, so it shades
    // 5.16M fragments where the CPU's per-brick polygons shade 1.93M, and the 77 ms of CPU polygons per frame
    // saved do not make up for that. Without the brick skip the two are even (0.99-1.02x; the CPU's one box costs
    // under 2 ms). docs/BENCHMARKS.md, "Slicing".
    SliceProxy proxy = SliceProxy::Cpu;
    // 16, not the ray-marcher's 8: every non-empty brick is a polygon per plane, and on llvmpipe (CT head, 256^2,
    // step 0.5) 8^3 bricks made 139k polygons and a slower frame than 16^3 bricks' 44k (docs/BENCHMARKS.md).
    int brickSize = 16;
    bool preintegration = false;
    int preintegrationSize = 256;  // entries per axis of the table
    bool floatTarget = true;       // false: RGBA8, only to measure its error (thin opacities round to 0 below 1/510)
    int planesPerBatch = 16;       // planes between two opacity checks (early termination)
    // As RaymarchOptions::filtering: the texture unit's filtering where it measures exact, else texelFetch.
    bool hardwareFilteringWhereExact = true;
    gl::BrickingOptions bricking;  // as RaymarchOptions::bricking
    // Half-angle slicing's light buffer (RenderSettings::shadows): texels on the longer side of the box's shadow.
    // 384, not 512: the light pass shades a texel per plane, and the error 384 adds is a small part of the method's
    // (docs/BENCHMARKS.md, "The slicer's shadow cost: batches of planes", sweeps it).
    int lightBufferSize = 384;
    // Half-angle slicing's planes are drawn into the eye's image in batches this long along the light (voxels, at
    // least one plane) before the light buffer takes them in; each sample attenuates the light over the batch's planes
    // before it through one sample at their middle. 0: every plane, the exact method (docs/BENCHMARKS.md, "The
    // slicer's shadow cost: batches of planes", measures the error and the time).
    double shadowBatchVoxels = 0.5;
};

class SlicingRenderer final : public Renderer {
public:
    explicit SlicingRenderer(std::unique_ptr<gl::GlContext> context, SlicingOptions options = {});
    ~SlicingRenderer() override;

    std::string_view name() const override { return "slice"; }
    // Throws UsageError for a mode other than composite; gl::GlResourceError as the ray-marcher does.
    Image render(const Scene& scene, const Camera& camera, const RenderSettings& settings, RenderStats& stats) override;

    const gl::GlContextInfo& contextInfo() const;
    std::string describe() const override { return "slice on " + contextInfo().describe(); }
    SlicingOptions& options() { return options_; }
    const SlicingOptions& options() const { return options_; }

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    SlicingOptions options_;
};

std::unique_ptr<SlicingRenderer> makeSlicingRenderer(gl::GlBackend backend = gl::GlBackend::Auto,
                                                     SlicingOptions options = {},
                                                     const gl::GlContextOptions& contextOptions = {});

// Internal, for tests: the vertices one range of the CPU proxy's planes may hold (default 1 Mi), so that a small
// volume is drawn in many ranges; 0 restores the default.
namespace slicing::testing {
void setProxyRangeVertices(std::size_t vertices);
}  // namespace slicing::testing

}  // namespace volscope
