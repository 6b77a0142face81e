#include "app/render_scheduler.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "core/error.h"
#include "render/reference/reference_renderer.h"

namespace volscope::app {

namespace {
// Renders kept in the log: a long drag's previews, without growing for the whole session.
constexpr std::size_t kRenderLogSize = 512;
}  // namespace

// ---- RenderThread ---------------------------------------------------------------------------------------------------

RenderThread::RenderThread() : thread_([this] { loop(); }) {}

RenderThread::~RenderThread() {
    {
        std::lock_guard lock(mutex_);
        stop_ = true;
    }
    wake_.notify_all();
    thread_.join();
}

void RenderThread::call(const std::function<void()>& task) {
    std::exception_ptr failure;
    {
        std::unique_lock lock(mutex_);
        task_ = [&] {
            try {
                task();
            } catch (...) {
                failure = std::current_exception();
            }
        };
        wake_.notify_all();
        done_.wait(lock, [&] { return !task_; });
    }
    if (failure) std::rethrow_exception(failure);
}

void RenderThread::loop() {
    std::unique_lock lock(mutex_);
    for (;;) {
        wake_.wait(lock, [&] { return stop_ || bool(task_); });
        if (stop_) return;
        task_();
        task_ = nullptr;
        done_.notify_all();
    }
}

// ---- RenderScheduler ------------------------------------------------------------------------------------------------

RenderScheduler::RenderScheduler(RenderSchedulerHooks hooks) : hooks_(std::move(hooks)) {}

RenderScheduler::~RenderScheduler() { shutdown(); }

void RenderScheduler::shutdown() {
    waitForErrorJob();
    if (!renderers_.empty()) onRenderThread([&] { renderers_.clear(); });  // GL renderers free their objects there
}

void RenderScheduler::onRenderThread(const std::function<void()>& task) {
    struct After {
        const std::function<void()>& hook;
        ~After() {
            if (hook) hook();
        }
    } after{hooks_.afterRenderThread};
    thread_.call(task);
}

Renderer* RenderScheduler::renderer(const std::string& name, const RendererOptions& options) {
    auto it = renderers_.find(name);
    if (it != renderers_.end()) return it->second.get();
    if (failures_.count(name)) return nullptr;
    try {
        Renderer* raw = nullptr;
        onRenderThread([&] {
            auto r = makeRenderer(name, options);
            raw = r.get();
            renderers_[name] = std::move(r);
        });
        return raw;
    } catch (const Error& e) {
        failures_[name] = e.what();
        if (options.verbose) std::fprintf(stderr, "volscope: renderer %s: %s\n", name.c_str(), e.what());
        if (hooks_.report) hooks_.report(e.what());
        return nullptr;
    }
}

const Renderer* RenderScheduler::made(const std::string& name) const {
    auto it = renderers_.find(name);
    return it == renderers_.end() ? nullptr : it->second.get();
}

void RenderScheduler::forgetRenderers() {
    onRenderThread([&] { renderers_.clear(); });
    failures_.clear();
}

std::optional<Image> RenderScheduler::update(const ViewRequest& view, std::string& renderer, const FrameInput& frame) {
    if (frame.interacting) lastInteraction_ = frame.now;
    const bool rested = frame.replaying ? !frame.mouseHeld || frame.settling
                                        : !frame.mouseHeld && frame.now - lastInteraction_ >= kRefineDelaySeconds;
    std::optional<Image> shown;
    if (dirty_) render(view, renderer, frame.interacting, shown);
    else if (!refined_ && rested) render(view, renderer, false, shown);
    return shown;
}

void RenderScheduler::render(const ViewRequest& view, std::string& rendererName, bool preview,
                             std::optional<Image>& shown) {
    const int width = view.settings.width, height = view.settings.height;
    if (width < 8 || height < 8) return;
    Renderer* r = renderer(rendererName, view.options);
    if (!r) {
        if (rendererName == "reference") return;
        rendererName = "reference";  // always there
        r = renderer(rendererName, view.options);
    }
    RenderSettings s = view.settings;
    if (preview) {
        s.width = std::max(8, width / kPreviewDownscale);
        s.height = std::max(8, height / kPreviewDownscale);
        s.stepVoxels *= kPreviewStepFactor;
    }
    if (renderLog_.size() >= kRenderLogSize) renderLog_.erase(renderLog_.begin(), renderLog_.begin() + kRenderLogSize / 2);
    renderLog_.push_back({preview ? ViewRender::Quality::Preview : ViewRender::Quality::Refined, rendererName, s,
                          ++renderSerial_});
    const Scene& scene = view.scene;
    Camera c = view.camera;
    RenderStats stats;
    const auto start = std::chrono::steady_clock::now();
    Image image;
    try {
        onRenderThread([&] { image = r->render(scene, c, s, stats); });
    } catch (const Error& e) {
        if (hooks_.report) hooks_.report(rendererName + ": " + e.what());
        dirty_ = false;
        failed_ = true;
        return;
    }
    failed_ = false;
    lastFrameMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (!preview) {
        refinedImage_ = image;
        ++refinedRevision_;
        frameMs_[rendererName] = lastFrameMs_;
    }
    refined_ = !preview;
    previewShown_ = preview;
    dirty_ = false;
    shown = std::move(image);
}

void RenderScheduler::trackError(bool on) {
    errorReadout_.tracking = on;
    if (!on) errorReadout_.difference.reset();
}

void RenderScheduler::startErrorJob(const Scene& scene, const Camera& camera, const std::string& renderer) {
    if (!errorReadout_.tracking || errorJob_.valid() || !current()) return;
    if (errorReadout_.difference && errorReadout_.viewRevision == refinedRevision_) return;
    // Copies: the worker must not see later edits. The volume is shared and immutable. The settings are the
    // refined render's own (the last log entry, as the render thread got them).
    VS_CHECK(!renderLog_.empty() && renderLog_.back().quality == ViewRender::Quality::Refined);
    Scene copy = scene;
    const RenderSettings s = renderLog_.back().settings;
    VS_CHECK_EQ(s.width, refinedImage_.width);
    VS_CHECK_EQ(s.height, refinedImage_.height);
    errorJobRenderer_ = renderer;
    errorJobRevision_ = refinedRevision_;
    errorJob_ = std::async(std::launch::async,
                           [copy = std::move(copy), c = camera, s, shown = refinedImage_, wake = hooks_.wake] {
                               ReferenceRenderer reference;
                               RenderStats stats;
                               const Image ref = reference.render(copy, c, s, stats);
                               ErrorResult result{compareImages(shown, ref), std::this_thread::get_id()};
                               if (wake) wake();  // the event loop shows the result
                               return result;
                           });
}

void RenderScheduler::pollErrorJob() {
    if (!errorJob_.valid() || errorJob_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return;
    try {
        const ErrorResult result = errorJob_.get();
        if (!errorReadout_.tracking) return;  // turned off while the worker was busy
        // Kept even when the view has changed since: it is shown as an earlier view's until the next arrives.
        errorReadout_.difference = result.difference;
        errorReadout_.worker = result.worker;
        errorReadout_.renderer = errorJobRenderer_;
        errorReadout_.viewRevision = errorJobRevision_;
    } catch (const std::exception& e) {
        if (hooks_.report) hooks_.report(std::string("error against the reference: ") + e.what());
        errorReadout_.tracking = false;  // the same failure would repeat for every view
    }
}

void RenderScheduler::waitForErrorJob() {
    if (errorJob_.valid()) errorJob_.wait();
}

ErrorReadout RenderScheduler::errorReadout() const {
    ErrorReadout r = errorReadout_;
    r.computing = errorJob_.valid();
    return r;
}

bool RenderScheduler::busy() const {
    return dirty_ || !refined_ || errorJob_.valid() ||
           (errorReadout_.tracking && current() && errorReadout_.viewRevision != refinedRevision_);
}

}  // namespace volscope::app
