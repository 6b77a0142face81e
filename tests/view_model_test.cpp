// The viewer's model (app/view_model.h) without a window: what a session makes of it, the edits that tell the owner
// the 3D image is out of date or that renderers must be made again, and a session saved from one model and loaded
// into another.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "app/view_model.h"
#include "core/error.h"
#include "io/preset_io.h"
#include "test_scenes.h"

namespace volscope {
namespace {

using app::ViewModel;

std::string lookOf(const Scene& scene) { return presetToJson({scene.transferFunction(), scene.material, ""}).dump(); }

struct Counts {
    int viewChanged = 0, renderersStale = 0;
    app::ViewModelHooks hooks() {
        return {[this] { ++viewChanged; }, [this] { ++renderersStale; }};
    }
};

Session ballSession() {
    Session s;
    s.volumePath = "ball.nrrd";
    return s;
}

TEST(ViewModel, ASessionWithoutRendererOrPresetOrCameraGetsTheDefaults) {
    auto volume = test::makeMarschnerLobbVolume(16);
    const ViewModel model(ballSession(), volume);
    EXPECT_EQ(model.rendererName, "auto");
    const Preset bone = findPreset("ct-bone");
    EXPECT_EQ(lookOf(model.scene), presetToJson({bone.transferFunction, bone.material, ""}).dump());
    EXPECT_EQ(model.presetDescription, bone.description);
    EXPECT_EQ(model.camera.zoom, model.initialCamera.zoom);
    EXPECT_EQ(model.camera.target, model.initialCamera.target);
    EXPECT_EQ(&model.volume(), volume.get());

    Session unknown = ballSession();
    unknown.renderer = "no-such";
    try {
        ViewModel m(unknown, volume);
        ADD_FAILURE() << "accepted an unknown renderer";
    } catch (const UsageError& e) {
        EXPECT_NE(std::string(e.what()).find("known: "), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("reference"), std::string::npos) << e.what();
    }
}

TEST(ViewModel, EditsSayWhatTheyMakeStale) {
    Counts counts;
    ViewModel model(ballSession(), test::makeMarschnerLobbVolume(16), counts.hooks());
    const int atStart = counts.viewChanged;

    model.editor.selectedWidgets = {0};
    model.editor.selectedOpacityPoint = 2;
    model.applyPreset(findPreset("ct-skin"));
    EXPECT_GT(counts.viewChanged, atStart);
    EXPECT_TRUE(model.editor.selectedWidgets.empty()) << "the selection indexed the old transfer function";
    EXPECT_EQ(model.editor.selectedOpacityPoint, -1);

    int before = counts.viewChanged;
    model.selectRenderer("reference");
    EXPECT_GT(counts.viewChanged, before);
    EXPECT_THROW(model.selectRenderer("no-such"), UsageError);
    EXPECT_EQ(model.rendererName, "reference");

    // An option renderers are made with remakes them; one they read per frame does not.
    const RenderOption* remaking = nullptr;
    const RenderOption* perFrame = nullptr;
    for (const RenderOption& o : renderOptions()) {
        if (o.type != OptionType::Flag || o.experimental) continue;
        if (o.remakesRenderer && !remaking) remaking = &o;
        if (!o.remakesRenderer && !perFrame) perFrame = &o;
    }
    ASSERT_TRUE(remaking && perFrame) << "the option table has a remaking and a per-frame flag";
    for (const auto& [option, remakes] : {std::pair{remaking, 1}, std::pair{perFrame, 0}}) {
        RenderConfig render = model.renderConfig();
        option->set(render, !std::get<bool>(option->get(render)));
        render.options.gl = GlBackend::OsMesa;
        before = counts.viewChanged;
        const int staleBefore = counts.renderersStale;
        model.setRenderConfig(render);
        EXPECT_EQ(counts.renderersStale - staleBefore, remakes) << option->name;
        EXPECT_GT(counts.viewChanged, before) << option->name;
        EXPECT_EQ(option->get(model.renderConfig()), option->get(render)) << option->name;
        EXPECT_EQ(model.rendererOptions.gl, GlBackend::Auto) << "the GL backend stays the command line's";
    }
    RenderConfig tooFine = model.renderConfig();
    tooFine.settings.stepVoxels = 1e-12;
    EXPECT_THROW(model.setRenderConfig(tooFine), UsageError);
}

// Undo and redo of transfer-function edits: a preset, a widget dragged over several frames (one step), a point
// edit; undo walks back through them to the session's TF, redo forward again, and a new edit drops the redo steps.
TEST(ViewModel, UndoAndRedoWalkTheTransferFunctionEditsADragBeingOneStep) {
    ViewModel model(ballSession(), test::makeMarschnerLobbVolume(16));
    EXPECT_FALSE(model.undo()) << "nothing to undo in a new model";
    const std::string start = lookOf(model.scene);
    model.applyPreset(findPreset("ct-skin"));
    const std::string skin = lookOf(model.scene);
    TransferFunction tf = model.scene.transferFunction();
    tf.widgets.push_back(TfWidget{});
    for (int frame = 0; frame < 5; ++frame) {  // a drag: the first edit adds, the others move it
        tf.widgets.back().center = 0.1 * frame;
        model.setTransferFunction(tf, true);
    }
    const std::string dragged = lookOf(model.scene);
    tf.opacityPoints.front().y = 0.5;
    model.setTransferFunction(tf);
    const std::string edited = lookOf(model.scene);
    EXPECT_EQ(model.undoSteps(), 3u) << "preset, drag, point";

    ASSERT_TRUE(model.undo());
    EXPECT_EQ(lookOf(model.scene), dragged);
    ASSERT_TRUE(model.undo());
    EXPECT_EQ(lookOf(model.scene), skin) << "the whole drag is one step";
    ASSERT_TRUE(model.undo());
    EXPECT_EQ(lookOf(model.scene), start);
    EXPECT_EQ(model.scene.material.specular, findPreset("ct-bone").material.specular) << "the material comes back too";
    EXPECT_FALSE(model.undo());
    ASSERT_TRUE(model.redo());
    ASSERT_TRUE(model.redo());
    EXPECT_EQ(lookOf(model.scene), dragged);
    ASSERT_TRUE(model.redo());
    EXPECT_EQ(lookOf(model.scene), edited);
    EXPECT_FALSE(model.redo());

    ASSERT_TRUE(model.undo());
    model.applyPreset(findPreset("ct-bone"));
    EXPECT_EQ(model.redoSteps(), 0u) << "a new edit drops the redo steps";
    ASSERT_TRUE(model.undo());
    EXPECT_EQ(lookOf(model.scene), dragged);
}

TEST(ViewModel, ASavedSessionLoadsIntoAnotherModel) {
    auto volume = test::makeMarschnerLobbVolume(16);
    Session first = ballSession();
    first.renderer = "reference";
    first.preset = findPreset("ct-skin");
    first.background = {0.2, 0.1, 0.0};
    ViewModel a(first, volume);
    a.camera.azimuthDegrees = 77;
    a.settings.stepVoxels = 0.75;
    const Session saved = a.currentSession({64, 48});
    EXPECT_EQ(saved.render.settings.width, 64);
    EXPECT_EQ(saved.render.settings.height, 48);
    EXPECT_EQ(saved.volumePath, std::filesystem::absolute("ball.nrrd"));

    Counts counts;
    ViewModel b(ballSession(), volume, counts.hooks());
    b.settings.width = 300;
    EXPECT_EQ(b.loadSession(saved), "") << "the same volume";
    EXPECT_EQ(lookOf(b.scene), lookOf(a.scene));
    EXPECT_EQ(b.scene.background, a.scene.background);
    EXPECT_EQ(b.camera.azimuthDegrees, 77);
    EXPECT_EQ(b.rendererName, "reference");
    EXPECT_EQ(b.settings.stepVoxels, 0.75);
    EXPECT_EQ(b.settings.width, 300) << "the panel's size is kept";
    EXPECT_EQ(b.presetDescription, a.presetDescription);
    EXPECT_GT(counts.viewChanged, 0);

    Session elsewhere = saved;
    elsewhere.volumePath = "/somewhere/else.nrrd";
    EXPECT_NE(b.loadSession(elsewhere).find("names another volume"), std::string::npos);
}

}  // namespace
}  // namespace volscope
