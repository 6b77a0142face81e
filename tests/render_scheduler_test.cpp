// The viewer's render scheduler (app/render_scheduler.h) without a window, on the CPU reference renderer and an
// explicit clock: previews while interacting at 1/kPreviewDownscale the size and kPreviewStepFactor times the step,
// nothing until the mouse has rested kRefineDelaySeconds, then one refined render bit for bit what the renderer makes
// offline; replays refine on release without the clock; an unknown renderer falls back to the reference and says
// so; the error against the reference is computed on a worker thread, not the caller's.
#include <atomic>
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

Image renderOffline(const SchedulerScene& s, const RenderSettings& settings) {
    RenderStats stats;
    return makeRenderer("reference", s.options)->render(s.scene, s.camera, settings, stats);
}

TEST(RenderScheduler, PreviewsWhileInteractingThenARefinedRenderOnceRested) {
    const SchedulerScene s;
    int afterRenderThread = 0;
    RenderScheduler scheduler({[&] { ++afterRenderThread; }, {}, {}});
    std::string renderer = "reference";

    // A drag: two frames that move the view, each a preview.
    for (double now : {0.0, 0.1}) {
        scheduler.invalidate();
        const auto image = scheduler.update(s.request(), renderer, at(now, true, true));
        ASSERT_TRUE(image) << "a preview at t = " << now;
        EXPECT_EQ(image->width, s.settings.width / app::kPreviewDownscale);
        EXPECT_EQ(image->height, s.settings.height / app::kPreviewDownscale);
        EXPECT_TRUE(scheduler.previewShown());
        EXPECT_FALSE(scheduler.refined());
    }
    // Released, not yet rested: nothing new, but work pending.
    EXPECT_FALSE(scheduler.update(s.request(), renderer, at(0.1 + 0.5 * app::kRefineDelaySeconds, false, false)));
    EXPECT_TRUE(scheduler.busy());
    EXPECT_EQ(scheduler.refinedRevision(), 0u);
    // Rested: one refined render, the renderer's offline image bit for bit.
    const auto refined = scheduler.update(s.request(), renderer, at(0.1 + 1.5 * app::kRefineDelaySeconds, false, false));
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
    EXPECT_DOUBLE_EQ(log[0].settings.stepVoxels, s.settings.stepVoxels * app::kPreviewStepFactor);
    EXPECT_EQ(log[2].quality, ViewRender::Quality::Refined);
    EXPECT_EQ(log[2].settings.width, s.settings.width);
    EXPECT_DOUBLE_EQ(log[2].settings.stepVoxels, s.settings.stepVoxels);
    EXPECT_EQ(scheduler.frameMs().count("reference"), 1u);
    EXPECT_GE(afterRenderThread, 4) << "the owner hears after making the renderer and after each render";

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
    RenderScheduler scheduler({{}, {}, [&](const std::string& m) { reports.push_back(m); }});
    std::string renderer = "no-such-renderer";
    const auto image = scheduler.update(s.request(), renderer, at(0.0, false, false));
    ASSERT_TRUE(image);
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
    RenderScheduler scheduler({{}, [&] { woken = std::this_thread::get_id(); }, {}});
    std::string renderer = "reference";
    ASSERT_TRUE(scheduler.update(s.request(), renderer, at(0.0, false, false)));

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

}  // namespace
}  // namespace volscope
