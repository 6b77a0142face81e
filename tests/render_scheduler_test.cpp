// The viewer's render scheduler (app/render_scheduler.h) without a window, on the CPU reference renderer and an
// explicit clock: previews while interacting at the draft level's knobs and the resolution choosePreview() picks from
// the measured times (tested alone with injected times), nothing until the mouse has rested kRefineDelaySeconds, then one refined render bit for bit what the renderer makes
// offline; replays refine on release without the clock; an unknown renderer falls back to the reference and says
// so; the error against the reference is computed on a worker thread, not the caller's. With renderers of its own:
// a render runs on the render thread while the caller goes on, and what changed meanwhile is drawn next; a slow
// renderer's previews go to shear-warp.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>

#include "app/render_scheduler.h"
#include "core/error.h"
#include "test_scenes.h"

namespace volscope {
namespace {

using app::FrameInput;
using app::RenderScheduler;
using app::ViewRender;

struct SchedulerScene {
    std::shared_ptr<const Volume> volume = test::makeMarschnerLobbVolume(20);
    Scene scene{volume, test::greyRampTf(0.0, 1.0)};
    Camera camera = test::orbitCamera(volume->geometry(), 30.0, 20.0);
    RenderSettings settings = [] {
        RenderSettings s;
        s.width = 40;
        s.height = 32;
        s.stepVoxels = 1.0;
        return s;
    }();
    RendererOptions options;
    app::ViewRequest request() const { return {scene, camera, settings, options}; }
};

FrameInput at(double now, bool interacting, bool mouseHeld, bool replaying = false) {
    FrameInput f;
    f.now = now;
    f.interacting = interacting;
    f.mouseHeld = mouseHeld;
    f.replaying = replaying;
    return f;
}

// One pass of the viewer's loop that waits for the render it starts (the window would keep drawing meanwhile).
std::optional<Image> updateAndWait(RenderScheduler& scheduler, const app::ViewRequest& request, std::string& renderer,
                                   const FrameInput& frame) {
    std::optional<Image> image = scheduler.update(request, renderer, frame);
    if (image || !scheduler.rendering()) return image;
    scheduler.waitForRender();
    return scheduler.update(request, renderer, frame);
}

Image renderOffline(const SchedulerScene& s, const RenderSettings& settings) {
    RenderStats stats;
    return makeRenderer("reference", s.options)->render(s.scene, s.camera, settings, stats);
}

TEST(RenderScheduler, PreviewsWhileInteractingThenARefinedRenderOnceRested) {
    SchedulerScene s;
    s.settings.stepVoxels = 0.25;  // finer than draft's half voxel, so that the preview's step shows the level
    RenderScheduler scheduler;
    std::string renderer = "reference";

    // A drag: two frames that move the view, each a preview.
    for (double now : {0.0, 0.1}) {
        scheduler.invalidate();
        const auto image = updateAndWait(scheduler, s.request(), renderer, at(now, true, true));
        ASSERT_TRUE(image) << "a preview at t = " << now;
        const int downscale = scheduler.renderLog().back().downscale;
        EXPECT_EQ(scheduler.shownDownscale(), downscale);
        EXPECT_EQ(image->width, s.settings.width / downscale);
        EXPECT_EQ(image->height, s.settings.height / downscale);
        EXPECT_TRUE(scheduler.previewShown());
        EXPECT_FALSE(scheduler.refined());
    }
    // Released, not yet rested: nothing new, but work pending.
    EXPECT_FALSE(scheduler.update(s.request(), renderer, at(0.1 + 0.5 * app::kRefineDelaySeconds, false, false)));
    EXPECT_TRUE(scheduler.busy());
    EXPECT_EQ(scheduler.refinedRevision(), 0u);
    // Rested: one refined render, the renderer's offline image bit for bit.
    const auto refined = updateAndWait(scheduler, s.request(), renderer, at(0.1 + 1.5 * app::kRefineDelaySeconds, false, false));
    ASSERT_TRUE(refined);
    EXPECT_TRUE(scheduler.refined());
    EXPECT_TRUE(scheduler.current());
    EXPECT_EQ(scheduler.refinedRevision(), 1u);
    EXPECT_TRUE(test::identical(*refined, renderOffline(s, s.settings)));
    EXPECT_TRUE(test::identical(scheduler.refinedImage(), *refined));
    long long drawn = 0;
    for (const glm::dvec4& p : refined->pixels) drawn += p.a > 0.5;
    EXPECT_GT(drawn, (long long)(refined->pixels.size() / 10)) << "the volume is in view";
    EXPECT_FALSE(scheduler.busy());
    EXPECT_FALSE(scheduler.update(s.request(), renderer, at(5.0, false, false))) << "nothing changed: no render";

    const std::vector<ViewRender>& log = scheduler.renderLog();
    ASSERT_EQ(log.size(), 3u);
    for (std::size_t i = 0; i < log.size(); ++i) {
        EXPECT_EQ(log[i].serial, i + 1);
        EXPECT_EQ(log[i].renderer, "reference");
    }
    EXPECT_EQ(log[0].quality, ViewRender::Quality::Preview);
    EXPECT_EQ(log[0].downscale, app::kPreviewDownscale) << "nothing measured yet";
    for (int i : {0, 1}) {  // draft (quality_levels.cpp): one-voxel steps, early termination at 0.95
        EXPECT_DOUBLE_EQ(log[i].settings.stepVoxels, 1.0);
        EXPECT_TRUE(log[i].settings.earlyTermination);
        EXPECT_DOUBLE_EQ(log[i].settings.terminationAlpha, 0.95);
    }
    EXPECT_EQ(log[2].quality, ViewRender::Quality::Refined);
    EXPECT_EQ(log[2].downscale, 1);
    EXPECT_FALSE(log[2].settings.earlyTermination) << "the refined view keeps the caller's settings";
    EXPECT_EQ(log[2].settings.width, s.settings.width);
    EXPECT_DOUBLE_EQ(log[2].settings.stepVoxels, s.settings.stepVoxels);
    EXPECT_EQ(scheduler.frameMs().count("reference"), 1u);
    EXPECT_EQ(scheduler.shownRenderer(), "reference");

    // A replay refines on release without waiting for the clock.
    scheduler.invalidate();
    ASSERT_TRUE(scheduler.update(s.request(), renderer, at(5.0, true, true, true)));
    EXPECT_TRUE(scheduler.previewShown());
    ASSERT_TRUE(scheduler.update(s.request(), renderer, at(5.0, false, false, true)));
    EXPECT_TRUE(scheduler.refined());
    EXPECT_EQ(scheduler.refinedRevision(), 2u);

    // Too small a panel is not rendered.
    SchedulerScene tiny;
    tiny.settings.width = 4;
    scheduler.invalidate();
    EXPECT_FALSE(scheduler.update(tiny.request(), renderer, at(9.0, false, false)));
    EXPECT_TRUE(scheduler.dirty());
}

TEST(RenderScheduler, AnUnavailableRendererFallsBackToTheReference) {
    const SchedulerScene s;
    std::vector<std::string> reports;
    RenderScheduler scheduler({{}, [&](const std::string& m) { reports.push_back(m); }, {}});
    std::string renderer = "no-such-renderer";
    // The renderer is made on the render thread: its failure comes back with the render, and the update that takes
    // it in draws with the reference at once.
    EXPECT_FALSE(updateAndWait(scheduler, s.request(), renderer, at(0.0, false, false)));
    EXPECT_TRUE(scheduler.unavailable("no-such-renderer"));
    EXPECT_TRUE(scheduler.rendering());
    EXPECT_EQ(renderer, "reference");
    const auto first = updateAndWait(scheduler, s.request(), renderer, at(0.0, false, false));
    ASSERT_TRUE(first);
    EXPECT_TRUE(scheduler.previewShown()) << "the first image is a preview";
    const auto image = updateAndWait(scheduler, s.request(), renderer, at(0.0, false, false));
    ASSERT_TRUE(image);
    EXPECT_TRUE(scheduler.current());
    EXPECT_EQ(renderer, "reference");
    EXPECT_TRUE(scheduler.unavailable("no-such-renderer"));
    EXPECT_EQ(scheduler.made("no-such-renderer"), nullptr);
    ASSERT_NE(scheduler.made("reference"), nullptr);
    ASSERT_EQ(reports.size(), 1u);
    EXPECT_NE(reports[0].find("no-such-renderer"), std::string::npos) << reports[0];
    EXPECT_TRUE(test::identical(*image, renderOffline(s, s.settings)));
    scheduler.forgetRenderers();
    EXPECT_FALSE(scheduler.unavailable("no-such-renderer"));
    EXPECT_EQ(scheduler.made("reference"), nullptr);
}

TEST(RenderScheduler, TheErrorJobRunsOnAWorkerNotTheCallersThread) {
    const SchedulerScene s;
    std::atomic<std::thread::id> woken{};
    RenderScheduler scheduler({[&] { woken = std::this_thread::get_id(); }, {}, {}});
    std::string renderer = "reference";
    ASSERT_TRUE(updateAndWait(scheduler, s.request(), renderer, at(0.0, false, false)));  // the first preview
    ASSERT_TRUE(updateAndWait(scheduler, s.request(), renderer, at(0.0, false, false)));
    ASSERT_TRUE(scheduler.current());
    scheduler.onRenderThread([] {});  // after the render's task, which ends by waking the owner too
    EXPECT_NE(woken.load(), std::thread::id{}) << "a finished render wakes the owner";
    woken = std::thread::id{};

    scheduler.startErrorJob(s.scene, s.camera, renderer);
    EXPECT_FALSE(scheduler.errorJobRunning()) << "not tracked: no job";
    scheduler.trackError(true);
    scheduler.startErrorJob(s.scene, s.camera, renderer);
    EXPECT_TRUE(scheduler.errorJobRunning());
    EXPECT_TRUE(scheduler.errorReadout().computing);
    EXPECT_TRUE(scheduler.busy());
    scheduler.waitForErrorJob();
    scheduler.pollErrorJob();
    const app::ErrorReadout r = scheduler.errorReadout();
    EXPECT_FALSE(r.computing);
    ASSERT_TRUE(r.difference);
    EXPECT_EQ(r.difference->maxAbs, 0.0) << "the reference against itself";
    EXPECT_EQ(r.renderer, "reference");
    EXPECT_EQ(r.viewRevision, scheduler.refinedRevision());
    EXPECT_NE(r.worker, std::thread::id{});
    EXPECT_NE(r.worker, std::this_thread::get_id()) << "computed on the caller's thread";
    EXPECT_EQ(woken.load(), r.worker) << "the worker wakes the owner when its result is ready";
    EXPECT_FALSE(scheduler.busy());
    scheduler.startErrorJob(s.scene, s.camera, renderer);
    EXPECT_FALSE(scheduler.errorJobRunning()) << "this view has its result already";

    scheduler.trackError(false);
    EXPECT_FALSE(scheduler.errorReadout().difference);
}

// A renderer the test holds: each render waits until the test lets it go, and paints the camera's azimuth.
struct GatedRenderer : Renderer {
    std::mutex mutex;
    std::condition_variable changed;
    int allowed = 0, started = 0;
    std::thread::id thread;
    std::function<void()> onDestroy;
    ~GatedRenderer() override {
        if (onDestroy) onDestroy();
    }
    std::string_view name() const override { return "gated"; }
    Image render(const Scene&, const Camera& camera, const RenderSettings& settings, RenderStats&) override {
        std::unique_lock lock(mutex);
        ++started;
        thread = std::this_thread::get_id();
        changed.notify_all();
        changed.wait(lock, [&] { return allowed > 0; });
        --allowed;
        return Image(settings.width, settings.height, glm::dvec4(camera.azimuthDegrees, 0.0, 0.0, 1.0));
    }
    void allowOne() {
        std::lock_guard lock(mutex);
        ++allowed;
        changed.notify_all();
    }
    void waitUntilStarted(int n) {
        std::unique_lock lock(mutex);
        changed.wait(lock, [&] { return started >= n; });
    }
};

TEST(RenderScheduler, RendersOnTheRenderThreadWhileTheCallerGoesOnAndDrawsWhatChangedNext) {
    SchedulerScene s;
    std::atomic<GatedRenderer*> made{nullptr};
    std::atomic<std::thread::id> makerThread{};
    RenderScheduler scheduler({{}, {}, [&](const std::string&, const RendererOptions&) {
                                   auto r = std::make_unique<GatedRenderer>();
                                   made = r.get();
                                   makerThread = std::this_thread::get_id();
                                   return std::unique_ptr<Renderer>(std::move(r));
                               }});
    std::string renderer = "gated";
    s.camera.azimuthDegrees = 10.0;
    // The first image (a preview) and its refinement, then a view to work on. The renderer is made on the render
    // thread, with the first render: update() returns before it is there.
    EXPECT_FALSE(scheduler.update(s.request(), renderer, at(0.0, false, false)));
    EXPECT_EQ(scheduler.made("gated"), nullptr) << "not adopted before its render has finished";
    while (!made.load()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    GatedRenderer* gated = made.load();
    gated->waitUntilStarted(1);
    EXPECT_EQ(makerThread.load(), gated->thread) << "made on the thread it renders on";
    EXPECT_NE(makerThread.load(), std::this_thread::get_id());
    EXPECT_EQ(scheduler.making(), "gated") << "the status line says what is being prepared";
    gated->allowOne();
    scheduler.waitForRender();
    ASSERT_TRUE(scheduler.update(s.request(), renderer, at(0.0, false, false)));
    EXPECT_TRUE(scheduler.previewShown());
    EXPECT_TRUE(scheduler.rendering()) << "the refinement follows";
    gated->allowOne();
    scheduler.waitForRender();
    ASSERT_TRUE(scheduler.update(s.request(), renderer, at(0.0, false, false)));
    ASSERT_TRUE(scheduler.current());
    {
        std::lock_guard lock(gated->mutex);
        gated->started = 0;
    }
    scheduler.invalidate();
    EXPECT_FALSE(scheduler.update(s.request(), renderer, at(0.0, false, false))) << "returns before the render ends";
    gated->waitUntilStarted(1);
    EXPECT_TRUE(scheduler.rendering());
    EXPECT_TRUE(scheduler.busy());
    EXPECT_FALSE(scheduler.current());
    EXPECT_NE(gated->thread, std::this_thread::get_id());

    // The caller goes on: frames pass, the camera moves; nothing new starts while one render is in flight.
    s.camera.azimuthDegrees = 20.0;
    scheduler.invalidate();
    for (double now : {0.05, 0.1}) EXPECT_FALSE(scheduler.update(s.request(), renderer, at(now, false, false)));
    EXPECT_EQ(scheduler.renderLog().size(), 3u);

    // The first render ends: it is shown, and the camera as it is now is drawn next, at once.
    gated->allowOne();
    scheduler.waitForRender();
    auto image = scheduler.update(s.request(), renderer, at(1.0, false, false));
    ASSERT_TRUE(image);
    EXPECT_EQ(image->pixels[0].r, 10.0) << "the view that render was asked for";
    EXPECT_TRUE(scheduler.rendering()) << "the view changed meanwhile: drawn again";
    EXPECT_FALSE(scheduler.current());
    gated->allowOne();
    scheduler.waitForRender();
    image = scheduler.update(s.request(), renderer, at(1.1, false, false));
    ASSERT_TRUE(image);
    EXPECT_EQ(image->pixels[0].r, 20.0);
    EXPECT_TRUE(scheduler.current());
    EXPECT_FALSE(scheduler.busy());
    EXPECT_EQ(scheduler.refinedRevision(), 3u);

    // New options while a render is in flight: the renderers are dropped without waiting for it (the window would
    // freeze), and destroyed on their thread once it ends.
    scheduler.invalidate();
    EXPECT_FALSE(scheduler.update(s.request(), renderer, at(2.0, false, false)));
    gated->waitUntilStarted(3);
    std::atomic<bool> destroyed{false};
    gated->onDestroy = [&] { destroyed = true; };
    scheduler.forgetRenderers();  // (a hang here: it waited for the gated render)
    EXPECT_EQ(scheduler.made("gated"), nullptr);
    EXPECT_FALSE(destroyed) << "destroyed while its render was in flight";
    gated->allowOne();
    scheduler.waitForRender();
    scheduler.onRenderThread([] {});
    EXPECT_TRUE(destroyed);
}

// A new view while a refined render is in flight stops it: the reference renderer checks RenderSettings::cancel
// between tiles and throws RenderCancelled; the scheduler drops it (not shown, not an error) and draws the new view.
TEST(RenderScheduler, ANewViewCancelsTheRefinedRenderInFlight) {
    SchedulerScene s;
    {
        std::atomic<bool> cancel{true};
        RenderSettings settings = s.settings;
        settings.cancel = &cancel;
        RenderStats stats;
        EXPECT_THROW(makeRenderer("reference")->render(s.scene, s.camera, settings, stats), RenderCancelled);
    }
    RenderScheduler scheduler;
    std::string renderer = "reference";
    updateAndWait(scheduler, s.request(), renderer, at(0.0, false, false));  // the first image, a preview
    updateAndWait(scheduler, s.request(), renderer, at(0.0, false, false));  // refined
    ASSERT_TRUE(scheduler.current());

    scheduler.holdRenders(true);  // the next render stays in flight until released
    s.camera.azimuthDegrees += 40.0;
    scheduler.invalidate();
    EXPECT_FALSE(scheduler.update(s.request(), renderer, at(1.0, false, false)));
    EXPECT_TRUE(scheduler.renderingRefined());
    s.camera.azimuthDegrees += 40.0;
    scheduler.invalidate();
    EXPECT_FALSE(scheduler.update(s.request(), renderer, at(1.1, false, false)));
    scheduler.holdRenders(false);
    scheduler.waitForRender();
    EXPECT_FALSE(scheduler.update(s.request(), renderer, at(1.2, false, false))) << "a cancelled render is not shown";
    EXPECT_EQ(scheduler.cancelledRenders(), 1u);
    EXPECT_TRUE(scheduler.renderingRefined()) << "the new view is drawn at once";
    scheduler.waitForRender();
    const auto image = scheduler.update(s.request(), renderer, at(1.3, false, false));
    ASSERT_TRUE(image);
    EXPECT_TRUE(scheduler.current());
    EXPECT_EQ(compareImages(*image, renderOffline(s, s.settings)).maxAbs, 0.0) << "the camera as it is now";
}

// Renders a flat image after sleeping: a renderer whose frame time the scheduler measures as at least `sleepMs`.
struct TimedRenderer : Renderer {
    std::string label;
    double sleepMs = 0.0;
    int renders = 0;
    std::string_view name() const override { return label; }
    Image render(const Scene&, const Camera&, const RenderSettings& settings, RenderStats&) override {
        ++renders;
        std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(sleepMs));
        return Image(settings.width, settings.height, glm::dvec4(1.0));
    }
};

TEST(RenderScheduler, PreviewsWithShearWarpWhenTheViewsRendererIsSlowerThanTheTarget) {
    const SchedulerScene s;
    constexpr double kTargetMs = 100.0;
    std::map<std::string, TimedRenderer*> made;
    RenderScheduler scheduler({{}, {}, [&](const std::string& name, const RendererOptions&) {
                                   auto r = std::make_unique<TimedRenderer>();
                                   r->label = name;
                                   // Whatever the size: the scaled estimate at a coarser resolution is tried, and
                                   // measured no faster.
                                   r->sleepMs = name == "slow" ? 2.0 * kTargetMs : 0.0;
                                   made[name] = r.get();
                                   return std::unique_ptr<Renderer>(std::move(r));
                               }});
    std::string renderer = "slow";
    app::ViewRequest request = s.request();
    request.targetFrameMs = kTargetMs;
    std::vector<app::PreviewPlan> previews;
    for (double now : {0.0, 0.1, 0.2, 0.3, 0.4}) {
        scheduler.invalidate();
        ASSERT_TRUE(updateAndWait(scheduler, request, renderer, at(now, true, true)));
        previews.push_back({scheduler.shownRenderer(), scheduler.shownDownscale()});
    }
    const std::string fast = app::kFastPreviewRenderer;
    EXPECT_EQ(previews, (std::vector<app::PreviewPlan>{{"slow", 4}, {fast, 4}, {fast, 1}, {fast, 1}, {fast, 1}}))
        << "measured over the target at its coarsest; then the fast renderer, at full resolution once it measures "
           "under the target (its estimate scaled by the pixels)";
    ASSERT_TRUE(updateAndWait(scheduler, request, renderer, at(5.0, false, false)));
    EXPECT_EQ(scheduler.shownRenderer(), "slow") << "the refined image is the view's renderer's";
    EXPECT_EQ(renderer, "slow");
    EXPECT_TRUE(scheduler.current());
    EXPECT_EQ(scheduler.previewTimes().at("slow").count(app::kPreviewDownscale), 1u);
}

// Warming (RenderSchedulerHooks::warmFastPreview): once a slow renderer's view has refined and rests, the fast
// renderer draws one unseen preview, so that the first drag does not pay its preparation; the shown image stays.
// The view misses the target by less than kUntriedFastFactor, where a drag would not try the fast renderer unmeasured.
TEST(RenderScheduler, WarmsTheFastPreviewRendererOnceASlowViewHasRefined) {
    const SchedulerScene s;
    constexpr double kTargetMs = 100.0;
    static_assert(1.5 < app::kUntriedFastFactor);
    for (bool warm : {false, true}) {
        SCOPED_TRACE(warm ? "warming" : "not warming");
        std::vector<std::string> made;
        RenderScheduler scheduler({{}, {}, [&](const std::string& name, const RendererOptions&) {
                                       auto r = std::make_unique<TimedRenderer>();
                                       r->label = name;
                                       r->sleepMs = name == "slow" ? 1.5 * kTargetMs : 0.0;
                                       made.push_back(name);
                                       return std::unique_ptr<Renderer>(std::move(r));
                                   },
                                   warm});
        std::string renderer = "slow";
        app::ViewRequest request = s.request();
        request.targetFrameMs = kTargetMs;
        ASSERT_TRUE(updateAndWait(scheduler, request, renderer, at(0.0, false, false)));  // the first preview
        ASSERT_TRUE(updateAndWait(scheduler, request, renderer, at(1.0, false, false)));  // refined
        const Image shown = scheduler.refinedImage();
        EXPECT_EQ(scheduler.rendering(), warm) << "the warm-up starts as the refined image is shown";
        scheduler.waitForRender();
        EXPECT_FALSE(scheduler.update(request, renderer, at(2.0, false, false))) << "a warm-up is not shown";
        EXPECT_FALSE(scheduler.update(request, renderer, at(3.0, false, false)));
        EXPECT_FALSE(scheduler.rendering()) << "warmed once";
        EXPECT_TRUE(scheduler.current());
        EXPECT_EQ(scheduler.refinedRevision(), 1u);
        EXPECT_EQ(scheduler.shownRenderer(), "slow");
        EXPECT_TRUE(test::identical(scheduler.refinedImage(), shown));
        const std::string fast = app::kFastPreviewRenderer;
        EXPECT_EQ(scheduler.previewTimes().count(fast), warm ? 1u : 0u);
        const std::vector<std::string> expected = warm ? std::vector<std::string>{"slow", fast}
                                                       : std::vector<std::string>{"slow"};
        EXPECT_EQ(made, expected);
        EXPECT_EQ(scheduler.renderLog().back().quality,
                  warm ? ViewRender::Quality::Warmup : ViewRender::Quality::Refined);
        // Replays draw only what they ask for.
        EXPECT_FALSE(scheduler.update(request, renderer, at(4.0, false, false, true)));
        EXPECT_FALSE(scheduler.rendering());
    }
}

// choosePreview from injected times (ms per renderer and divisor): the target and the measurements decide.
TEST(RenderScheduler, ThePreviewIsChosenFromTheMeasuredTimesAndTheTarget) {
    using app::choosePreview;
    using app::PreviewPlan;
    const std::string fast = app::kFastPreviewRenderer;
    EXPECT_EQ(choosePreview("raymarch", {}, 100.0, true), (PreviewPlan{"raymarch", app::kPreviewDownscale}))
        << "nothing measured";
    // Half resolution measured at 20 ms: full resolution scales to 80 ms.
    EXPECT_EQ(choosePreview("raymarch", {{"raymarch", {{2, 20.0}}}}, 100.0, true), (PreviewPlan{"raymarch", 1}));
    // At 300 ms: a quarter scales to 75 ms at a 100 ms target, half meets 400 ms, full (1200 ms) 1500 ms.
    const app::PreviewTimes slow{{"raymarch", {{2, 300.0}}}};
    EXPECT_EQ(choosePreview("raymarch", slow, 100.0, true), (PreviewPlan{"raymarch", 4}));
    EXPECT_EQ(choosePreview("raymarch", slow, 400.0, true), (PreviewPlan{"raymarch", 2}));
    EXPECT_EQ(choosePreview("raymarch", slow, 1500.0, true), (PreviewPlan{"raymarch", 1}));
    // A measurement beats a scaled estimate: a quarter measured at 400 ms misses the target.
    app::PreviewTimes t{{"raymarch", {{2, 1600.0}, {4, 400.0}}}};
    EXPECT_EQ(choosePreview("raymarch", t, 100.0, true), (PreviewPlan{fast, app::kPreviewDownscale}))
        << "the fast renderer is tried";
    EXPECT_EQ(choosePreview("raymarch", t, 100.0, false), (PreviewPlan{"raymarch", 4})) << "no fast renderer here";
    // Over the target by less than kUntriedFastFactor: the untried fast renderer's first preview would pay its
    // preparation mid-drag, so the view's own coarsest stays (a warm-up at rest measures the fast one first).
    EXPECT_EQ(choosePreview("raymarch", {{"raymarch", {{4, 150.0}}}}, 100.0, true), (PreviewPlan{"raymarch", 4}));
    EXPECT_EQ(choosePreview("raymarch", {{"raymarch", {{4, 201.0}}}}, 100.0, true),
              (PreviewPlan{fast, app::kPreviewDownscale}));
    EXPECT_EQ(choosePreview("raymarch", {{"raymarch", {{4, 150.0}}}, {fast, {{4, 20.0}}}}, 100.0, true),
              (PreviewPlan{fast, 2}))
        << "measured, the fast renderer takes over from any miss";
    t[fast] = {{2, 30.0}};  // full resolution would be 120 ms
    EXPECT_EQ(choosePreview("raymarch", t, 100.0, true), (PreviewPlan{fast, 2}));
    t[fast] = {{2, 500.0}};  // a quarter scales to 125 ms: over the target, but faster than the view's 400
    EXPECT_EQ(choosePreview("raymarch", t, 100.0, true), (PreviewPlan{fast, 4}));
    t[fast] = {{2, 5000.0}};  // slower than the view's own coarsest
    EXPECT_EQ(choosePreview("raymarch", t, 100.0, true), (PreviewPlan{"raymarch", 4}));
    EXPECT_EQ(choosePreview(fast, {{fast, {{2, 5000.0}}}}, 100.0, false), (PreviewPlan{fast, 4}));
}

// A preview renders with the draft level's per-frame knobs (quality_levels.cpp), never finer than the refined view.
TEST(RenderScheduler, PreviewSettingsAreTheDraftLevelsPerFrameKnobs) {
    RenderSettings refined;
    refined.width = 101;
    refined.height = 60;
    refined.stepVoxels = 0.125;
    RenderSettings p = app::previewSettings("reference", refined, 2);
    EXPECT_EQ(p.width, 50);
    EXPECT_EQ(p.height, 30);
    EXPECT_DOUBLE_EQ(p.stepVoxels, 1.0);
    EXPECT_TRUE(p.earlyTermination);
    EXPECT_DOUBLE_EQ(p.terminationAlpha, 0.95);
    refined.stepVoxels = 2.0;
    refined.earlyTermination = true;
    refined.terminationAlpha = 0.9;
    p = app::previewSettings("raymarch", refined, 4);
    EXPECT_DOUBLE_EQ(p.stepVoxels, 2.0) << "a coarser refined step stays";
    EXPECT_DOUBLE_EQ(p.terminationAlpha, 0.9) << "an earlier termination stays";
    EXPECT_EQ(p.width, 25);
    EXPECT_EQ(p.height, 15);
    EXPECT_EQ(app::previewSettings("raymarch", refined, 16).height, 8) << "never under 8 pixels";
    // Splatting's draft knobs make a second renderer (kernel radius, sheets): the preview keeps the refined knobs.
    refined = RenderSettings{};
    p = app::previewSettings("splat", refined, 1);
    EXPECT_DOUBLE_EQ(p.stepVoxels, refined.stepVoxels);
    EXPECT_EQ(p.earlyTermination, refined.earlyTermination);
    p = app::previewSettings("shearwarp", refined, 1);
    EXPECT_TRUE(p.earlyTermination);
    EXPECT_DOUBLE_EQ(p.terminationAlpha, 0.95);
}

TEST(RenderScheduler, SaysWhenTheShownImageIsOfACoarserLevel) {
    const SchedulerScene s;
    struct Reduced : Renderer {
        std::string_view name() const override { return "reduced"; }
        Image render(const Scene&, const Camera&, const RenderSettings& settings, RenderStats& stats) override {
            stats.extra["reduced_resolution"] = 2;  // as the GL renderers report a level of the pyramid
            return Image(settings.width, settings.height, glm::dvec4(1.0));
        }
    };
    RenderScheduler scheduler({{}, {}, [](const std::string& name, const RendererOptions& options) {
                                   return name == "reduced" ? std::unique_ptr<Renderer>(std::make_unique<Reduced>())
                                                            : makeRenderer(name, options);
                               }});
    std::string renderer = "reference";
    ASSERT_TRUE(updateAndWait(scheduler, s.request(), renderer, at(0.0, false, false)));
    EXPECT_EQ(scheduler.shownReducedResolution(), 0);
    renderer = "reduced";
    scheduler.invalidate();
    for (int i = 0; i < 4 && !(scheduler.current() && scheduler.shownRenderer() == "reduced"); ++i)
        updateAndWait(scheduler, s.request(), renderer, at(1.0, false, false));
    ASSERT_EQ(scheduler.shownRenderer(), "reduced");
    EXPECT_EQ(scheduler.shownReducedResolution(), 2);
}

}  // namespace
}  // namespace volscope
