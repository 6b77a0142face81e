// The knob sweep of each renderer: one entry per renderer. To add a renderer, add an entry with its makeRenderer()
// name and its variants; each variant starts from the default RenderSettings and RendererOptions (image size set)
// and changes what it names. Mark the variants --quick runs, the ones every view runs (allViews: the renderer's
// usual configuration), and for the skip table one SkipsOn variant plus one SkipOff variant per skip.
#include "bench/bench.h"

namespace volscope::bench {

namespace {

// Shear-warp's opaque-pixel links skip intermediate pixels whose opacity reached the threshold (0.999 by default,
// RenderSettings::terminationAlpha when early termination is asked for). Accumulated opacity never exceeds 1, so a
// threshold of 2 turns the skip off without another option.
constexpr double kNeverOpaque = 2.0;

// Shear-warp deluxe's knobs (ShearWarpOptions): k samples per voxel slice, matched sampling (0: off), and an
// opaque-pixel threshold (0: the renderer's own).
std::function<void(Knobs&)> deluxe(int samplesPerSlice, double matchedSampling = 0.0, double opaqueAlpha = 0.0) {
    return [=](Knobs& k) {
        k.options.shearWarp.postClassified = true;
        k.options.shearWarp.intermediateSlices = samplesPerSlice;
        k.options.shearWarp.matchedSampling = matchedSampling;
        if (opaqueAlpha > 0.0) {
            k.settings.earlyTermination = true;
            k.settings.terminationAlpha = opaqueAlpha;
        }
    };
}

}  // namespace

const std::vector<RendererSweep>& rendererSweeps() {
    static const std::vector<RendererSweep> sweeps = [] {
    std::vector<RendererSweep> sweeps = {
        {"raymarch",
         {
             // The usual configuration: half-voxel steps (the VTK peer's sample distance), every skip on.
             {"step=0.5 ess=on et=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
              }, true, true, SkipRole::SkipsOn},
             {"step=0.5 ess=off et=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
                  k.options.raymarch.emptySpaceSkipping = false;
              }, true, false, SkipRole::SkipOff, "empty-space skipping"},
             {"step=0.5 ess=on et=off", [](Knobs& k) { k.settings.stepVoxels = 0.5; }, true, false, SkipRole::SkipOff,
              "early termination"},
             {"step=0.5 ess=off et=off", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.options.raymarch.emptySpaceSkipping = false;
              }},
             {"step=0.5 ess=on et=0.95", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
                  k.settings.terminationAlpha = 0.95;
              }},
             {"step=0.5 ess=on et=0.99 jitter", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
                  k.options.raymarch.jitter = true;
              }},
             // Exact trilinear filtering in the shader (texelFetch) where the hardware's would be used.
             {"step=0.5 ess=on et=0.99 filter=exact", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
                  k.options.raymarch.filtering = RaymarchOptions::Filtering::Exact;
              }},
             {"step=0.125 ess=on et=0.99", [](Knobs& k) { k.settings.earlyTermination = true; }},
             {"step=0.25 ess=on et=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 0.25;
                  k.settings.earlyTermination = true;
              }},
             {"step=1 ess=on et=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 1.0;
                  k.settings.earlyTermination = true;
              }, true},
             {"step=2 ess=on et=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 2.0;
                  k.settings.earlyTermination = true;
              }},
         },
         {}},
        {"shearwarp",
         {
             // The sampling is one sample per slice whatever the step: threads and the opaque-pixel threshold are
             // its knobs.
             {"threads=all opaque=0.999", [](Knobs&) {}, true, true, SkipRole::SkipsOn},
             {"threads=all opaque=off", [](Knobs& k) {
                  k.settings.earlyTermination = true;
                  k.settings.terminationAlpha = kNeverOpaque;
              }, true, false, SkipRole::SkipOff, "opaque-pixel links"},
             {"threads=1 opaque=0.999", [](Knobs& k) { k.settings.threads = 1; }, true},
             {"threads=all opaque=0.99", [](Knobs& k) {
                  k.settings.earlyTermination = true;
                  k.settings.terminationAlpha = 0.99;
              }},
             {"threads=all opaque=0.95", [](Knobs& k) {
                  k.settings.earlyTermination = true;
                  k.settings.terminationAlpha = 0.95;
              }},
             // Shear-warp deluxe (shearwarp/post_classified.h), each part on its own: post-classified samples, then
             // k samples per voxel slice.
             {"post-classified k=1", deluxe(1), true},
             {"post-classified k=2", deluxe(2), true},
             {"post-classified k=4", deluxe(4)},
             // And matched sampling on zoom (an intermediate image at the final one's resolution, or twice it), on
             // every view.
             {"post-classified k=2 matched=1", deluxe(2, 1.0), true, true},
             {"post-classified k=2 matched=1.5", deluxe(2, 1.5), false, true},
             // Between the two (a grid off the final pixels'), and the opaque-pixel threshold of the fast path's
             // sweep at matched=1: issue 29's target against VTK's fixed-point caster at 0.01 RMSE is a matter
             // of samples taken (docs/BENCHMARKS.md, "Shear-warp deluxe on the final image's pixels").
             {"post-classified k=2 matched=1.25", deluxe(2, 1.25), false, true},
             {"post-classified k=2 matched=1 opaque=0.99", deluxe(2, 1.0, 0.99), false, true},
             {"post-classified k=2 matched=1 opaque=0.97", deluxe(2, 1.0, 0.97), false, true},
             {"post-classified k=2 matched=1 opaque=0.95", deluxe(2, 1.0, 0.95), false, true},
             {"post-classified k=4 matched=1 opaque=0.99", deluxe(4, 1.0, 0.99), false, true},
             {"post-classified k=2 matched=2", deluxe(2, 2.0), false, true},
             {"post-classified k=1 matched=2", deluxe(1, 2.0), false, true},
         },
         {"run-length encoding of transparent voxels (the method's data structure, always on)"}},
        {"slice",
         {
             // Plane spacing is the step; front to back so that the opaque-image skip can work.
             {"spacing=0.5 bricks=on opaque=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
              }, true, true, SkipRole::SkipsOn},
             {"spacing=0.5 bricks=off opaque=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
                  k.options.slicing.emptySpaceSkipping = false;
              }, true, false, SkipRole::SkipOff, "empty-brick polygons"},
             {"spacing=0.5 bricks=on opaque=off", [](Knobs& k) { k.settings.stepVoxels = 0.5; }, true, false,
              SkipRole::SkipOff, "opaque-image skip"},
             {"spacing=0.5 preint", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
                  k.options.slicing.preintegration = true;
              }},
             // The proxy polygons in the vertex shader (the non-empty bricks' bounding box) instead of the default
             // CPU polygons per non-empty brick (SlicingOptions::proxy: the faster on llvmpipe).
             {"spacing=0.5 proxy=vertex", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
                  k.options.slicing.proxy = SliceProxy::VertexShader;
              }},
             {"spacing=0.5 back-to-front", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.options.slicing.blendOrder = SlicingOptions::BlendOrder::BackToFront;
              }},
             {"spacing=0.5 rgba8", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
                  k.options.slicing.floatTarget = false;
              }},
             {"spacing=0.25 bricks=on opaque=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 0.25;
                  k.settings.earlyTermination = true;
              }},
             {"spacing=1 bricks=on opaque=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 1.0;
                  k.settings.earlyTermination = true;
              }},
             {"spacing=2 bricks=on opaque=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 2.0;
                  k.settings.earlyTermination = true;
              }},
             {"spacing=2 preint", [](Knobs& k) {
                  k.settings.stepVoxels = 2.0;
                  k.settings.earlyTermination = true;
                  k.options.slicing.preintegration = true;
              }},
         },
         {}},
        {"splat",
         {
             // The defaults (radius 1.3, sigma 0.5, sheet 0.5) had the least error of the kernels measured.
             {"radius=1.3 sigma=0.5 sheet=0.5", [](Knobs&) {}, true, true},
             {"radius=1.6 sigma=0.6 sheet=0.5", [](Knobs& k) {
                  k.options.splat.radius = 1.6;
                  k.options.splat.sigma = 0.6;
              }},
             {"radius=2 sigma=0.7 sheet=0.5", [](Knobs& k) {
                  k.options.splat.radius = 2.0;
                  k.options.splat.sigma = 0.7;
              }},
             {"radius=1.3 sigma=0.5 sheet=1", [](Knobs& k) { k.options.splat.sheetVoxels = 1.0; }},
             {"radius=1.3 sigma=0.5 sheet=0.25", [](Knobs& k) { k.options.splat.sheetVoxels = 0.25; }},
         },
         {"contributing-voxel list (rebuilt on a TF change only; always on)",
          "occluded voxels behind opaque sheet tiles (always on)"}},
        {"fourier",
         {
             {"lanczos3 padding=1.5", [](Knobs&) {}, true, true},
             {"keys padding=1.5", [](Knobs& k) { k.options.fourier.filter = SpectrumFilter::Keys; }},
             {"linear padding=1.5", [](Knobs& k) { k.options.fourier.filter = SpectrumFilter::Linear; }, true},
             {"lanczos3 padding=2", [](Knobs& k) { k.options.fourier.padding = 2.0; }},
             {"lanczos3 padding=1.25", [](Knobs& k) { k.options.fourier.padding = 1.25; }},
         },
         {},
         CompositeMode::Average},
        {"reference",
         {
             // Ground truth is this renderer at BenchConfig::referenceStep; coarser steps show its own trade-off.
             {"step=0.5 et=off", [](Knobs& k) { k.settings.stepVoxels = 0.5; }, true, true, SkipRole::SkipOff,
              "early termination"},
             {"step=0.5 et=0.99", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.earlyTermination = true;
              }, true, false, SkipRole::SkipsOn},
             {"step=1 et=off", [](Knobs& k) { k.settings.stepVoxels = 1.0; }},
             {"step=0.5 et=off threads=1", [](Knobs& k) {
                  k.settings.stepVoxels = 0.5;
                  k.settings.threads = 1;
              }},
         },
         {}},
    };
    addQualityVariants(sweeps);
    return sweeps;
    }();
    return sweeps;
}

}  // namespace volscope::bench
