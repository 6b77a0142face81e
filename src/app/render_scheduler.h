// The viewer's 3D renders, apart from its window: the thread every renderer lives on, the decision between a preview
// and a refined render, and the background error of the shown image against the reference. It knows no GLFW and no
// ImGui, so a test drives it with a CPU renderer and an explicit clock.
//
// Renders never block the caller: update() hands a render to the render thread and returns; a later update() shows
// the finished image (the window keeps drawing, and input goes where the pointer is, meanwhile). One render is in
// flight at a time; what changes during it is drawn next, at once. Replays wait for each render, so they are
// deterministic.
//
// Cancelling: a new camera, TF or setting while a refined render is in flight sets its RenderSettings::cancel. The
// reference stops between tiles and splatting between bands (RenderCancelled: not shown, not an error); shear-warp
// and Fourier finish their frame (under a second at clinical sizes here), and the GL renderers too (one draw per
// frame, or one pass over the bricks, that a context cannot interrupt): their image is shown and the new view is
// drawn next, at once. Previews are not cancelled.
//
// Previews (issue 31, "fast by default"; issue 29: draft while dragging): while something is being dragged the view
// is drawn at the draft quality level's per-frame knobs (quality_levels.h: the ray renderers' one-voxel step and
// early termination; knobs that would make a second renderer, such as splatting's kernel, are left out) at 1, 1/2 or
// 1/4 the resolution, by the renderer and resolution that choosePreview() picks from the previews measured in this
// session against the frame-time target (ViewRequest::targetFrameMs, the option interactive-frame-ms): the view's own
// renderer at the finest resolution that meets it, else shear-warp when it measures faster. The view refines (the
// caller's settings, at the session's quality) once the mouse is up and has rested for kRefineDelaySeconds; replays
// refine on release, without the clock. The very first image is a preview too.
//
// Warming (RenderSchedulerHooks::warmFastPreview): the first preview by shear-warp would pay its classification
// (about a second at clinical sizes) in the middle of the drag. So once a view has refined, is at rest and its own
// renderer's measured preview misses the target, an unseen preview by the fast renderer is drawn in the background:
// the classification is done before the mouse moves, and choosePreview() has that renderer's time. Not while
// replaying, so that replays draw only what they ask for.
//
// Renderers are made on the render thread as part of the first render that needs them (a GL context, an upload, a
// classification: seconds at clinical sizes), so that the window draws meanwhile; a renderer that cannot be made is
// reported and the view falls back to the reference at the next update.
//
// The error against the reference: once tracked, every refined image is compared with a ReferenceRenderer image of
// the same scene, camera and settings (core compareImages) on a worker thread; a result for an earlier view is kept
// until the current one arrives.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/scene.h"
#include "render/renderers.h"

namespace volscope::app {

// The resolution divisors choosePreview() tries, finest first: a quarter of the resolution is a sixteenth of the
// rays, below which the image no longer reads. Before a renderer's first preview has been measured it previews at the
// coarsest, so that a large volume's first image comes soonest (issue 26: within 5 s at 512x512x864).
inline constexpr int kPreviewDownscales[] = {1, 2, 4};
inline constexpr int kPreviewDownscale = 4;
inline constexpr int kCoarsestPreviewDownscale = kPreviewDownscales[std::size(kPreviewDownscales) - 1];
// How long the mouse must rest before a coarse view is refined: long enough not to refine between the frames of
// one drag (GLFW delivers motion at display rate, 16 ms), short enough to feel immediate.
inline constexpr double kRefineDelaySeconds = 0.25;
// The renderer that previews when the view's own is slower than the target at its coarsest: its camera moves cost
// the intermediate image, not the volume (Lacroute & Levoy 1994).
inline constexpr const char* kFastPreviewRenderer = "shearwarp";

// A preview's measured frame time (without its preparation: classification, upload, which a camera move does not
// repeat), per renderer and resolution divisor, the last of each.
using PreviewTimes = std::map<std::string, std::map<int, double>>;

struct PreviewPlan {
    std::string renderer;
    int downscale = kPreviewDownscale;
    bool operator==(const PreviewPlan&) const = default;
};

// The preview's renderer and resolution for a frame-time target, from what was measured: the view's renderer at the
// finest divisor whose time (measured, or scaled from another divisor's by the pixel count) meets the target; when
// none does, the fast renderer (when available) at its finest that does, or at its coarsest when that is faster than
// the view's coarsest; otherwise the view's renderer at its coarsest. A renderer not yet measured is tried at
// kPreviewDownscale; the fast one only when the view's coarsest takes more than kUntriedFastFactor times the target,
// since its first preview pays its preparation (a classification: seconds at clinical sizes) in the middle of a drag.
inline constexpr double kUntriedFastFactor = 2.0;
PreviewPlan choosePreview(const std::string& viewRenderer, const PreviewTimes& measured, double targetMs,
                          bool fastAvailable);
// A renderer's preview time at divisor d: measured, or the nearest measured divisor's scaled by the pixel count (the
// preview's rays, or its warp's pixels, dominate once the preparation is left out); nothing when none is measured.
std::optional<double> estimatePreviewMs(const PreviewTimes& measured, const std::string& renderer, int d);

// The settings a preview renders with: the refined ones at 1/downscale the size, with the draft level's per-frame
// knobs for this renderer (its name as Renderer::name() gives it); never a finer step or a later termination than
// the refined view's.
RenderSettings previewSettings(std::string_view renderer, const RenderSettings& refined, int downscale);

// One render of the 3D view, as the render thread was asked for it.
struct ViewRender {
    enum class Quality { Preview, Refined, Warmup };  // Warmup: a preview not shown (RenderSchedulerHooks)
    Quality quality = Quality::Refined;
    std::string renderer;
    RenderSettings settings;   // what the renderer got: the image size and step among them
    std::uint64_t serial = 0;  // 1 for the first render, then one more for each
    int downscale = 1;         // a preview's resolution divisor
};

// The background error of the shown 3D image against the reference.
struct ErrorReadout {
    bool tracking = false;   // requested: recomputed for every refined view until turned off
    bool computing = false;  // a job is on the worker
    std::optional<ImageDifference> difference;  // the last result (none yet, or tracking off)...
    std::string renderer;                        // ...for this renderer's image...
    std::uint64_t viewRevision = 0;              // ...of this refined view (RenderScheduler::refinedRevision())...
    std::thread::id worker;                      // ...computed on this thread
};

// The thread every renderer lives on. A thread has one current context per API vendor under glvnd: with the
// window's GLX context current, eglMakeCurrent fails with EGL_BAD_ACCESS, and OSMesa's dispatch would replace
// GLX's. So the renderers (and the EGL or OSMesa contexts they make) are created, used and destroyed here, and
// the window's context never leaves the main thread (glad's GL table is per thread, third_party/README.md). Tasks
// run in the order given: post() returns at once, call() waits for its task (and the ones before it).
class RenderThread {
public:
    RenderThread();
    ~RenderThread();  // after the tasks given so far
    RenderThread(const RenderThread&) = delete;
    RenderThread& operator=(const RenderThread&) = delete;
    void post(std::function<void()> task);  // must not throw
    void call(const std::function<void()>& task);  // rethrows what the task threw
    std::thread::id id() const { return thread_.get_id(); }

private:
    void loop();
    std::mutex mutex_;
    std::condition_variable wake_;
    std::deque<std::function<void()>> tasks_;
    bool stop_ = false;
    std::thread thread_;
};

// What the scheduler tells its owner, or asks of it.
struct RenderSchedulerHooks {
    // From the render thread or the error worker, when a render or an error result is ready (wake the event loop).
    std::function<void()> wake;
    std::function<void(const std::string&)> report;  // a failure for the status line
    // Makes a renderer by name (default: makeRenderer); a test gives its own.
    std::function<std::unique_ptr<Renderer>(const std::string&, const RendererOptions&)> makeRenderer;
    // Warm the fast preview renderer once a view has refined and its own renderer misses the preview target (see
    // RenderScheduler::update); the viewer asks for it, tests that count renders leave it off.
    bool warmFastPreview = false;
};

// The view as the owner has it now.
struct ViewRequest {
    const Scene& scene;
    const Camera& camera;
    RenderSettings settings;  // the refined view's, at the panel's size
    const RendererOptions& options;
    double targetFrameMs = 100.0;  // the preview's frame-time target (the option interactive-frame-ms)
};

// This frame's input, as far as the preview/refine decision needs it.
struct FrameInput {
    double now = 0.0;           // seconds, any steady origin
    bool interacting = false;   // something was dragged this frame
    bool mouseHeld = false;     // a button is down
    bool replaying = false;     // refine on release, without the clock...
    bool settling = false;      // ...and whatever the buttons while settling
};

class RenderScheduler {
public:
    explicit RenderScheduler(RenderSchedulerHooks hooks = {});
    ~RenderScheduler();  // shutdown()
    RenderScheduler(const RenderScheduler&) = delete;
    RenderScheduler& operator=(const RenderScheduler&) = delete;
    // Waits for the error job and destroys the renderers on their thread (before the owner's window goes).
    void shutdown();

    // ---- renderers ----
    // The renderer of this name, made with these options on first use; null when it cannot be made (the failure is
    // reported once and remembered until forgetRenderers()).
    Renderer* renderer(const std::string& name, const RendererOptions& options);
    const Renderer* made(const std::string& name) const;  // made already, or null
    bool unavailable(const std::string& name) const { return failures_.count(name) > 0; }
    // Renderers made with other options are made again on next use.
    void forgetRenderers();
    // Memory: each render keeps only the view's renderer and its preview's; the others (a GL context and its
    // textures, shear-warp's run-length volumes, splat lists) are destroyed once the render in flight has ended.
    void releaseRenderersBut(const std::set<std::string>& keep);
    // Runs a task on the render thread and waits for it (a renderer may only be used there).
    void onRenderThread(const std::function<void()>& task);
    // The same without waiting (a turntable's frames): after the render in flight, before the next.
    void postToRenderThread(std::function<void()> task) { thread_.post(std::move(task)); }
    const std::map<std::string, double>& frameMs() const { return frameMs_; }  // last refined frame per renderer
    const PreviewTimes& previewTimes() const { return previewTimes_; }

    // ---- the view ----
    // The scene, camera or settings changed: the next update() renders.
    void invalidate() { dirty_ = true; }
    bool dirty() const { return dirty_; }
    bool refined() const { return refined_; }  // the last image shown was refined
    bool previewShown() const { return previewShown_; }
    int shownDownscale() const { return shownDownscale_; }  // the shown preview's resolution divisor (1: refined)
    // Shows a finished render and starts the next if the view needs it: a preview while interacting, refined once
    // rested. Returns the image to show when one finished (replaying: waits for it). renderer falls back to
    // "reference" (always there) when it cannot be made. Panels under 8 pixels are not rendered.
    std::optional<Image> update(const ViewRequest& view, std::string& renderer, const FrameInput& frame);
    bool rendering() const { return job_ != nullptr; }  // a render is in flight
    std::string making() const;    // the renderer being made and prepared by the render in flight (empty: none)
    double renderSeconds() const;  // since the render in flight was handed over
    bool renderingRefined() const;                      // ...and it is a refined one
    // Refined renders stopped because the view changed while they were in flight (update() cancels them).
    std::uint64_t cancelledRenders() const { return cancelledRenders_; }
    // For replays and tests: while held, a render handed to the render thread waits there before it starts (and
    // update() does not wait for it), so that input can be made while a render is in flight, deterministically.
    void holdRenders(bool on);
    bool held() const;
    void waitForRender();                                // until it has finished (update() then shows it)
    // A refined image of the scene and camera as they are now is shown.
    bool current() const { return refined_ && !dirty_ && !failed_ && !job_ && !refinedImage_.empty(); }
    // The renderer that drew the shown image, by its own name (what "auto" chose), and its figures.
    const std::string& shownRenderer() const { return shownRenderer_; }
    const RenderStats& shownStats() const { return shownStats_; }
    // The pyramid level the shown image was drawn from, when the GL renderers' bricks did not fit (0: full).
    int shownReducedResolution() const;
    const Image& refinedImage() const { return refinedImage_; }  // the last full-quality render
    std::uint64_t refinedRevision() const { return refinedRevision_; }
    double lastFrameMs() const { return lastFrameMs_; }
    const std::vector<ViewRender>& renderLog() const { return renderLog_; }  // the last few hundred, oldest first

    // ---- the error against the reference ----
    void trackError(bool on);
    // Starts the worker on the current refined view when tracking asks for it and the worker is free; a view that
    // changes meanwhile gets its own job when this one ends (one at a time, so a drag does not queue renders).
    void startErrorJob(const Scene& scene, const Camera& camera, const std::string& renderer);
    void pollErrorJob();  // takes a finished job's result
    void waitForErrorJob();
    bool errorJobRunning() const { return errorJob_.valid(); }
    ErrorReadout errorReadout() const;

    // Work pending that needs another update without new input.
    bool busy() const;

private:
    struct Job;
    enum class JobKind { Refined, Preview, Warmup };
    void submit(const ViewRequest& view, std::string& renderer, JobKind kind);
    bool wantsWarmup(const ViewRequest& view, const std::string& renderer) const;
    void collect(std::optional<Image>& shown);
    PreviewPlan previewPlan(const std::string& viewRenderer, double targetMs) const;
    void adopt(Job& job);

    RenderSchedulerHooks hooks_;
    std::chrono::steady_clock::time_point created_;
    RenderThread thread_;
    std::map<std::string, std::unique_ptr<Renderer>> renderers_;  // made, used and destroyed on thread_
    std::map<std::string, std::string> failures_;
    std::map<std::string, double> frameMs_;
    PreviewTimes previewTimes_;  // keyed by the name the view asked for ("auto" among them)
    std::uint64_t rendererGeneration_ = 0;  // one more at each forgetRenderers(): a renderer made before is stale
    std::set<std::string> warmed_;          // renderers warmed in this generation (at most once each)

    struct Hold {
        mutable std::mutex mutex;
        std::condition_variable released;
        bool held = false;
    };
    std::shared_ptr<Hold> hold_ = std::make_shared<Hold>();
    std::uint64_t cancelledRenders_ = 0;
    bool verbose_ = false;
    std::shared_ptr<Job> job_;      // the render in flight
    std::chrono::steady_clock::time_point jobSubmitted_;
    std::optional<Scene> scene_;    // the scene as renders see it: the owner's, copied when no render is in flight
    std::string shownRenderer_;
    RenderStats shownStats_;
    Image refinedImage_;
    std::uint64_t refinedRevision_ = 0;
    bool dirty_ = true;
    bool refined_ = false;
    bool previewShown_ = false;
    int shownDownscale_ = 1;
    bool failed_ = false;  // the last render threw: refinedImage_ is not of the current scene and camera
    std::vector<ViewRender> renderLog_;
    std::uint64_t renderSerial_ = 0;
    double lastInteraction_ = -1e9;
    double lastFrameMs_ = 0.0;

    struct ErrorResult {
        ImageDifference difference;
        std::thread::id worker;
    };
    std::future<ErrorResult> errorJob_;
    std::string errorJobRenderer_;
    std::uint64_t errorJobRevision_ = 0;
    ErrorReadout errorReadout_;
};

}  // namespace volscope::app
