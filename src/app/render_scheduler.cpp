#include "app/render_scheduler.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>

#include <malloc.h>

#include "core/error.h"
#include "render/quality_levels.h"
#include "render/reference/reference_renderer.h"
#include "render/render_options.h"

namespace volscope::app {

namespace {
// Renders kept in the log: a long drag's previews, without growing for the whole session.
constexpr std::size_t kRenderLogSize = 512;

// glibc keeps what a released renderer freed in its heaps (blocks under its mmap threshold, which it raises up to
// 32 MiB after a large free), so the memory would stay the process's; malloc_trim hands the free pages back.
void releaseFreedMemory() { malloc_trim(0); }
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

void RenderThread::post(std::function<void()> task) {
    {
        std::lock_guard lock(mutex_);
        tasks_.push_back(std::move(task));
    }
    wake_.notify_all();
}

void RenderThread::call(const std::function<void()>& task) {
    std::promise<void> done;
    std::future<void> result = done.get_future();
    post([&] {
        try {
            task();
            done.set_value();
        } catch (...) {
            done.set_exception(std::current_exception());
        }
    });
    result.get();
}

void RenderThread::loop() {
    std::unique_lock lock(mutex_);
    for (;;) {
        wake_.wait(lock, [&] { return stop_ || !tasks_.empty(); });
        if (tasks_.empty()) return;  // stopping, and nothing left to run
        std::function<void()> task = std::move(tasks_.front());
        tasks_.pop_front();
        lock.unlock();
        task();
        lock.lock();
    }
}

// ---- RenderScheduler ------------------------------------------------------------------------------------------------

// A render handed to the render thread: what it was asked, and what it gave (written there, read after `finished`).
struct RenderScheduler::Job {
    bool preview = false;  // a preview or a warm-up (drawn with the draft knobs at 1/downscale)
    bool warmup = false;   // not shown: only its renderer and its time are kept
    int downscale = 1;
    std::string renderer;
    Renderer* r = nullptr;
    // When the renderer is not made yet: made on the render thread before the render (r then points into `made`,
    // which collect() hands to renderers_), or why it could not be.
    std::function<std::unique_ptr<Renderer>()> make;
    std::unique_ptr<Renderer> made;
    std::string makeError;
    double makeMs = 0.0;
    std::uint64_t generation = 0;
    std::uint64_t serial = 0;
    Camera camera;
    RenderSettings settings;
    Image image;
    RenderStats stats;
    std::string error;
    double ms = 0.0;
    bool cancelled = false;     // stopped by cancelRefinement() (written on the render thread, read after `finished`)
    std::atomic<bool> cancel{false};  // settings.cancel points here
    bool verbose = false;  // say on stderr what was drawn
    std::promise<void> done;
    std::shared_future<void> finished = done.get_future().share();
};

RenderScheduler::RenderScheduler(RenderSchedulerHooks hooks)
    : hooks_(std::move(hooks)), created_(std::chrono::steady_clock::now()) {
    if (!hooks_.makeRenderer)
        hooks_.makeRenderer = [](const std::string& name, const RendererOptions& options) {
            return makeRenderer(name, options);
        };
}

RenderScheduler::~RenderScheduler() { shutdown(); }

void RenderScheduler::shutdown() {
    if (job_) job_->cancel = true;  // the window is going: its last frame is not wanted
    holdRenders(false);
    waitForRender();
    if (job_) adopt(*job_);
    job_.reset();
    waitForErrorJob();
    if (!renderers_.empty()) onRenderThread([&] { renderers_.clear(); });  // GL renderers free their objects there
}

void RenderScheduler::onRenderThread(const std::function<void()>& task) { thread_.call(task); }

Renderer* RenderScheduler::renderer(const std::string& name, const RendererOptions& options) {
    auto it = renderers_.find(name);
    if (it != renderers_.end()) return it->second.get();
    if (failures_.count(name)) return nullptr;
    try {
        Renderer* raw = nullptr;
        const auto start = std::chrono::steady_clock::now();
        onRenderThread([&] {
            auto r = hooks_.makeRenderer(name, options);
            raw = r.get();
            renderers_[name] = std::move(r);
        });
        if (options.verbose)
            std::fprintf(stderr, "volscope: view: renderer %s made in %.0f ms\n", name.c_str(),
                         std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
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

void RenderScheduler::releaseRenderersBut(const std::set<std::string>& keep) {
    auto old = std::make_shared<decltype(renderers_)>();
    for (auto it = renderers_.begin(); it != renderers_.end();)
        if (keep.count(it->first)) ++it;
        else {
            old->insert(renderers_.extract(it++));
        }
    if (old->empty()) return;
    if (verbose_) {
        std::string names;
        for (const auto& [n, r] : *old) names += " " + n;
        std::fprintf(stderr, "volscope: view: released the renderers not in use:%s\n", names.c_str());
    }
    thread_.post([old] {  // after the render in flight, on the thread that made them
        old->clear();
        releaseFreedMemory();
    });
}

void RenderScheduler::forgetRenderers() {
    // Destroyed on their thread after the render in flight (which uses one), without waiting for it.
    auto old = std::make_shared<decltype(renderers_)>(std::move(renderers_));
    renderers_.clear();
    thread_.post([old] {
        old->clear();
        releaseFreedMemory();
    });
    failures_.clear();
    previewTimes_.clear();
    warmed_.clear();
    ++rendererGeneration_;
}

std::optional<Image> RenderScheduler::update(const ViewRequest& view, std::string& renderer, const FrameInput& frame) {
    if (frame.interacting) lastInteraction_ = frame.now;
    std::optional<Image> shown;
    // A new camera or TF makes the refined frame in flight worthless: stop it (CPU renderers stop between tiles) and
    // draw the new view as soon as it has. Previews are short and are not stopped.
    if (job_ && dirty_ && !job_->preview) job_->cancel = true;
    if (job_ && frame.replaying && !held()) waitForRender();
    collect(shown);
    if (job_) return shown;  // still drawing: the window shows the last image meanwhile
    const bool rested = frame.replaying ? !frame.mouseHeld || frame.settling
                                        : !frame.mouseHeld && frame.now - lastInteraction_ >= kRefineDelaySeconds;
    // The first image of a view is a preview, so that a large volume shows something soon; it refines next.
    const bool nothingShown = refinedImage_.empty() && !previewShown_;
    if (dirty_) submit(view, renderer, frame.interacting || nothingShown ? JobKind::Preview : JobKind::Refined);
    else if (!refined_ && rested) submit(view, renderer, JobKind::Refined);
    else if (!frame.replaying && rested && wantsWarmup(view, renderer)) submit(view, renderer, JobKind::Warmup);
    if (job_ && frame.replaying && !held()) {
        waitForRender();
        collect(shown);
    }
    return shown;
}

void RenderScheduler::waitForRender() {
    if (job_) job_->finished.wait();
}

std::optional<double> estimatePreviewMs(const PreviewTimes& measured, const std::string& renderer, int d) {
    const auto it = measured.find(renderer);
    if (it == measured.end() || it->second.empty()) return std::nullopt;
    if (const auto at = it->second.find(d); at != it->second.end()) return at->second;
    std::optional<double> best;
    int bestGap = 0;
    for (const auto& [other, ms] : it->second) {
        const int gap = std::abs(other - d);
        if (!best || gap < bestGap) {
            best = ms * double(other * other) / double(d * d);
            bestGap = gap;
        }
    }
    return best;
}

PreviewPlan choosePreview(const std::string& viewRenderer, const PreviewTimes& measured, double targetMs,
                          bool fastAvailable) {
    auto estimate = [&](const std::string& name, int d) { return estimatePreviewMs(measured, name, d); };
    auto finest = [&](const std::string& name) -> std::optional<int> {
        for (int d : kPreviewDownscales)
            if (const auto ms = estimate(name, d); ms && *ms <= targetMs) return d;
        return std::nullopt;
    };
    if (!estimate(viewRenderer, kPreviewDownscale)) return {viewRenderer, kPreviewDownscale};
    if (const auto d = finest(viewRenderer)) return {viewRenderer, *d};
    if (fastAvailable && viewRenderer != kFastPreviewRenderer) {
        if (!estimate(kFastPreviewRenderer, kPreviewDownscale)) {
            if (*estimate(viewRenderer, kCoarsestPreviewDownscale) > kUntriedFastFactor * targetMs)
                return {kFastPreviewRenderer, kPreviewDownscale};
            return {viewRenderer, kCoarsestPreviewDownscale};
        }
        if (const auto d = finest(kFastPreviewRenderer)) return {kFastPreviewRenderer, *d};
        if (*estimate(kFastPreviewRenderer, kCoarsestPreviewDownscale) <
            *estimate(viewRenderer, kCoarsestPreviewDownscale))
            return {kFastPreviewRenderer, kCoarsestPreviewDownscale};
    }
    return {viewRenderer, kCoarsestPreviewDownscale};
}

RenderSettings previewSettings(std::string_view renderer, const RenderSettings& refined, int downscale) {
    RenderConfig config;
    config.settings = refined;
    if (const QualityEntry* draft = findQualityEntry(renderer, QualityLevel::Draft))
        for (const QualityKnob& k : draft->knobs) {
            const RenderOption* o = findRenderOption(k.option);
            VS_CHECK(o != nullptr && "a quality level names an option the table does not have");
            if (!o->remakesRenderer) setOption(config, *o, k.value);  // a second renderer would double its memory
        }
    RenderSettings s = config.settings;
    s.stepVoxels = std::max(s.stepVoxels, refined.stepVoxels);
    if (refined.earlyTermination) s.terminationAlpha = std::min(s.terminationAlpha, refined.terminationAlpha);
    s.preview = true;
    s.width = std::max(8, refined.width / downscale);
    s.height = std::max(8, refined.height / downscale);
    return s;
}

PreviewPlan RenderScheduler::previewPlan(const std::string& viewRenderer, double targetMs) const {
    // The view's renderer by its own name decides whether it is the fast one ("auto" may be shear-warp's peer).
    const Renderer* r = made(viewRenderer);
    if (viewRenderer == kFastPreviewRenderer || (r && r->name() == kFastPreviewRenderer))
        return choosePreview(viewRenderer, previewTimes_, targetMs, false);
    return choosePreview(viewRenderer, previewTimes_, targetMs, !unavailable(kFastPreviewRenderer));
}

bool RenderScheduler::wantsWarmup(const ViewRequest& view, const std::string& renderer) const {
    if (!hooks_.warmFastPreview || !current() || !previewTimes_.count(renderer)) return false;
    const Renderer* r = made(renderer);
    if (renderer == kFastPreviewRenderer || (r && r->name() == kFastPreviewRenderer)) return false;
    // The view's renderer misses the target at its coarsest: a drag would want the fast one, whose first preview
    // (choosePreview tries it mid-drag only when far over) is better paid now.
    const std::optional<double> own = estimatePreviewMs(previewTimes_, renderer, kCoarsestPreviewDownscale);
    return own && *own > view.targetFrameMs && !previewTimes_.count(kFastPreviewRenderer) &&
           !warmed_.count(kFastPreviewRenderer) && !unavailable(kFastPreviewRenderer);
}

void RenderScheduler::submit(const ViewRequest& view, std::string& rendererName, JobKind kind) {
    const int width = view.settings.width, height = view.settings.height;
    if (width < 8 || height < 8) return;
    const bool preview = kind != JobKind::Refined;
    // A warm-up is the fast renderer's first preview (wantsWarmup), which a drag would take at kPreviewDownscale.
    const PreviewPlan plan = kind == JobKind::Warmup ? PreviewPlan{kFastPreviewRenderer, kPreviewDownscale}
                                                     : previewPlan(rendererName, view.targetFrameMs);
    std::string name = preview ? plan.renderer : rendererName;
    if (kind == JobKind::Warmup) warmed_.insert(name);
    if (unavailable(name)) name = rendererName;
    if (unavailable(name)) {
        if (rendererName == "reference") return;
        rendererName = name = "reference";  // always there
    }
    releaseRenderersBut({rendererName, name, plan.renderer});
    auto job = std::make_shared<Job>();
    job->preview = preview;
    job->warmup = kind == JobKind::Warmup;
    job->downscale = preview ? plan.downscale : 1;
    job->renderer = name;
    if (auto it = renderers_.find(name); it != renderers_.end()) job->r = it->second.get();
    else
        job->make = [make = hooks_.makeRenderer, name, options = view.options] { return make(name, options); };
    job->generation = rendererGeneration_;
    job->camera = view.camera;
    job->settings = view.settings;
    job->verbose = view.options.verbose;
    verbose_ = view.options.verbose;
    job->settings.cancel = &job->cancel;
    if (renderLog_.size() >= kRenderLogSize) renderLog_.erase(renderLog_.begin(), renderLog_.begin() + kRenderLogSize / 2);
    // The log outlives the job: its settings must not point at the job's cancel flag (the error job and tests render
    // with them after the job is gone).
    RenderSettings logged = job->settings;
    logged.cancel = nullptr;
    const ViewRender::Quality quality = kind == JobKind::Warmup    ? ViewRender::Quality::Warmup
                                        : kind == JobKind::Preview ? ViewRender::Quality::Preview
                                                                   : ViewRender::Quality::Refined;
    renderLog_.push_back({quality, name, logged, ++renderSerial_, job->downscale});
    job->serial = renderSerial_;
    // No render is in flight, so the render thread is not reading scene_. A new volume or table makes a new copy
    // (renderers then upload or classify again); otherwise only what is cheap to copy is.
    const Scene& scene = view.scene;
    if (!scene_ || scene_->sharedVolume() != scene.sharedVolume() ||
        scene_->transferFunctionRevision() != scene.transferFunctionRevision()) {
        scene_.emplace(scene);
    } else {
        scene_->material = scene.material;
        scene_->lights = scene.lights;
        scene_->background = scene.background;
        scene_->crop = scene.crop;
        scene_->clipPlanes = scene.clipPlanes;
    }
    if (!job->warmup) dirty_ = false;  // what changes from now on is drawn by the next render
    job_ = job;
    jobSubmitted_ = std::chrono::steady_clock::now();
    thread_.post([job, scene = &*scene_, wake = hooks_.wake, hold = hold_] {
        {  // a replay's holdRenders(true): the render stays in flight until released
            std::unique_lock lock(hold->mutex);
            hold->released.wait(lock, [&] { return !hold->held; });
        }
        if (job->make) {
            const auto made = std::chrono::steady_clock::now();
            try {
                job->made = job->make();
                job->r = job->made.get();
            } catch (const std::exception& e) {
                job->makeError = e.what();
            }
            job->makeMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - made).count();
            if (!job->r) {
                job->done.set_value();
                if (wake) wake();
                return;
            }
        }
        // A preview's draft knobs are the renderer's own (what "auto" made is known only now).
        if (job->preview) {
            const std::atomic<bool>* cancel = job->settings.cancel;
            job->settings = previewSettings(job->r->name(), job->settings, job->downscale);
            job->settings.cancel = cancel;
        }
        const auto start = std::chrono::steady_clock::now();
        try {
            job->settings.throwIfCancelled();
            job->image = job->r->render(*scene, job->camera, job->settings, job->stats);
        } catch (const RenderCancelled&) {
            job->cancelled = true;
        } catch (const std::exception& e) {
            job->error = e.what();
        }
        job->ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
        job->done.set_value();
        if (wake) wake();
    });
}

void RenderScheduler::collect(std::optional<Image>& shown) {
    if (!job_ || job_->finished.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return;
    const std::shared_ptr<Job> job = std::move(job_);
    job_.reset();
    adopt(*job);
    if (!job->makeError.empty()) {
        failures_[job->renderer] = job->makeError;
        if (job->verbose) std::fprintf(stderr, "volscope: renderer %s: %s\n", job->renderer.c_str(), job->makeError.c_str());
        if (hooks_.report) hooks_.report(job->makeError);
        dirty_ = true;  // the next update() draws with the fallback
        return;
    }
    if (job->make && job->verbose)
        std::fprintf(stderr, "volscope: view: renderer %s made in %.0f ms (on the render thread)\n",
                     job->renderer.c_str(), job->makeMs);
    // The log says what the render thread rendered with (a preview's knobs are settled there).
    for (auto it = renderLog_.rbegin(); it != renderLog_.rend(); ++it)
        if (it->serial == job->serial) {
            it->settings = job->settings;
            it->settings.cancel = nullptr;
            break;
        }
    if (job->cancelled) {
        ++cancelledRenders_;
        if (job->verbose)
            std::fprintf(stderr, "volscope: view: refined %s cancelled after %.0f ms (the view changed)\n",
                         std::string(job->r->name()).c_str(), job->ms);
        // Whatever made it stale set dirty_ (or the window is closing): the next update() draws the view anew.
        return;
    }
    if (!job->error.empty()) {
        if (hooks_.report) hooks_.report(job->renderer + ": " + job->error);
        if (!job->warmup) failed_ = true;  // a warm-up's failure leaves the shown image as it is
        return;
    }
    if (!job->warmup) {
        failed_ = false;
        lastFrameMs_ = job->ms;
    }
    if (job->verbose)
        std::fprintf(stderr, "volscope: view: %s %s %dx%d, step %g: %.0f ms, %s %.1f s after the viewer started\n",
                     job->warmup ? "warm-up" : job->preview ? "preview" : "refined", std::string(job->r->name()).c_str(), job->settings.width,
                     job->settings.height, job->settings.stepVoxels, job->ms, job->warmup ? "done" : "shown",
                     std::chrono::duration<double>(std::chrono::steady_clock::now() - created_).count());
    if (job->preview) {
        double preparation = 0.0;
        for (const auto& [stage, ms] : job->stats.stageMilliseconds)
            if (isPreparationStage(stage)) preparation += ms;
        previewTimes_[job->renderer][job->downscale] = std::max(0.0, job->ms - preparation);
        if (job->warmup) return;  // not shown
    } else {
        refinedImage_ = job->image;
        ++refinedRevision_;
        frameMs_[job->renderer] = lastFrameMs_;
    }
    refined_ = !job->preview;
    previewShown_ = job->preview;
    shownDownscale_ = job->downscale;
    shownRenderer_ = job->r->name();
    shownStats_ = std::move(job->stats);
    shown = std::move(job->image);
}

// A renderer the job made joins the others, unless forgetRenderers() has made it stale since (it was made with the
// options of before): then it is destroyed on its thread.
void RenderScheduler::adopt(Job& job) {
    if (!job.made) return;
    if (job.generation == rendererGeneration_ && !renderers_.count(job.renderer)) {
        renderers_[job.renderer] = std::move(job.made);
        return;
    }
    std::shared_ptr<Renderer> stale(std::move(job.made));
    thread_.post([stale]() mutable { stale.reset(); });
}

void RenderScheduler::holdRenders(bool on) {
    {
        std::lock_guard lock(hold_->mutex);
        hold_->held = on;
    }
    hold_->released.notify_all();
}

bool RenderScheduler::held() const {
    std::lock_guard lock(hold_->mutex);
    return hold_->held;
}

int RenderScheduler::shownReducedResolution() const {
    const auto it = shownStats_.extra.find("reduced_resolution");
    return it == shownStats_.extra.end() ? 0 : int(it->second);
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

// A job that makes its renderer also does its first render's preparation (upload, classification).
std::string RenderScheduler::making() const { return job_ && job_->make ? job_->renderer : std::string(); }

double RenderScheduler::renderSeconds() const {
    return job_ ? std::chrono::duration<double>(std::chrono::steady_clock::now() - jobSubmitted_).count() : 0.0;
}

bool RenderScheduler::renderingRefined() const { return job_ && !job_->preview; }

bool RenderScheduler::busy() const {
    return dirty_ || !refined_ || job_ || errorJob_.valid() ||
           (errorReadout_.tracking && current() && errorReadout_.viewRevision != refinedRevision_);
}

}  // namespace volscope::app
