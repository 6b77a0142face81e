// The interactive viewer, driven by replayed input in a hidden GLFW window (ctest runs it under xvfb-run through
// tests/viewer_xvfb.sh): events go through the same ImGui code a person's mouse does.
// - dragging a 2D widget from empty space onto the bone peak of a skull phantom makes the bone shell appear;
// - a click in the slice view probes the world point under the mouse and reports a linear field's known value and
//   gradient (and f'' = 0); a click in the 3D view probes where the ray turns opaque;
// - a saved session, loaded by a new viewer, renders the same image;
// - bad replay scripts are refused with the file and the event named.
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "app/replay.h"
#include "app/viewer.h"
#include "core/error.h"
#include "io/nrrd_writer.h"
#include "io/session_io.h"
#include "io/volume_reader.h"

namespace volscope {
namespace {

#define REQUIRE_DISPLAY()                                                                                    \
    do {                                                                                                     \
        if (!std::getenv("DISPLAY")) GTEST_SKIP() << "no DISPLAY: run through ctest, which starts xvfb-run"; \
    } while (0)

std::filesystem::path scratch(const std::string& name) {
    const auto dir = std::filesystem::temp_directory_path() / ("volscope_viewer_test_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return dir / name;
}

// A skull phantom, 1 mm voxels: air (-1000 HU) around a ball of soft tissue (40 HU) in a bone shell (1000 HU)
// between radii 9 and 12 mm. Its value histogram has three peaks; the shell's is at 1000.
std::shared_ptr<const Volume> skullPhantom(int n = 32) {
    VolumeGeometry g;
    g.dims = {n, n, n};
    std::vector<std::int16_t> v(std::size_t(n) * n * n);
    const double c = 0.5 * (n - 1);
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const double r = glm::length(glm::dvec3(i, j, k) - c);
                v[(std::size_t(k) * n + j) * n + i] = std::int16_t(r > 12.0 ? -1000 : r > 9.0 ? 1000 : 40);
            }
    auto volume = std::make_shared<Volume>(g, std::move(v));
    volume->modality = "CT";
    return volume;
}

// f = 3 x + 4 y (mm): |gradient| = 5 everywhere, f'' = 0, exactly representable by trilinear interpolation.
std::shared_ptr<const Volume> linearRamp(int n = 24) {
    VolumeGeometry g;
    g.dims = {n, n, n};
    std::vector<float> v(std::size_t(n) * n * n);
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) v[(std::size_t(k) * n + j) * n + i] = float(3 * i + 4 * j);
    return std::make_shared<Volume>(g, std::move(v));
}

app::ViewerConfig smallViewer(std::shared_ptr<const Volume> volume, TransferFunction tf) {
    app::ViewerConfig config;
    config.volume = std::move(volume);
    config.session.volumePath = "phantom";
    config.session.preset = Preset{std::move(tf), Material{}, "test"};
    config.session.renderer = "auto";
    config.session.render.stepVoxels = 0.5;  // small images and a coarse step keep the test fast
    config.windowWidth = 720;
    config.windowHeight = 480;
    config.visible = false;
    return config;
}

double opaqueFraction(const Image& image) {
    long long opaque = 0;
    for (const glm::dvec4& p : image.pixels) opaque += p.a > 0.5;
    return double(opaque) / double(image.pixels.size());
}

TEST(Viewer, DraggingAWidgetOverTheBonePeakMakesBoneAppear) {
    REQUIRE_DISPLAY();
    auto volume = skullPhantom();
    const double gMax = volume->stats().maxGradientMagnitude;
    // One rectangle over values no voxel has (-700 +- 50: between air and the tissue, where only the shell's
    // outermost partial-volume samples fall), covering every gradient.
    TransferFunction tf;
    tf.name = "one rectangle";
    TfWidget w;
    w.shape = TfWidget::Shape::Rectangle;
    w.center = -700;
    w.width = 100;
    w.gradientMin = 0;
    w.height = gMax;
    w.rgb = {1.0, 0.95, 0.85};
    // Half opacity per mm: a lone partial-volume sample in the widget's range (0.5 mm step) stays below alpha 0.5,
    // while the shell's 3 mm of bone make a pixel opaque.
    w.opacity = 0.5;
    tf.widgets = {w};
    app::Viewer viewer(smallViewer(volume, tf));
    viewer.settle();
    const double before = opaqueFraction(viewer.volumeImage());
    EXPECT_LT(before, 0.01) << "nothing should be opaque before the drag";

    // Drag the widget's body from its centre to the bone peak, halfway up the gradient axis.
    viewer.replay(app::parseReplay(
        nlohmann::json::parse(R"({"events": [{"drag": [[-700, )" + std::to_string(0.5 * gMax) + R"(], [1000, )" +
                              std::to_string(0.5 * gMax) + R"(]], "in": "tf2d", "steps": 6}]})"),
        "test"));
    const TfWidget& moved = viewer.scene().transferFunction().widgets.at(0);
    // ImGui rounds the mouse to whole pixels; the canvas is about 270 pixels over 2000 HU (7.4 HU a pixel), so the
    // drag lands within two pixels of where it aimed.
    EXPECT_NEAR(moved.center, 1000.0, 15.0);
    EXPECT_DOUBLE_EQ(moved.width, 100.0);  // moving does not resize
    EXPECT_NEAR(moved.height - moved.gradientMin, gMax, 1e-9);
    const double after = opaqueFraction(viewer.volumeImage());
    // The shell's silhouette (radius 12 of a 32-voxel box, framed with margins) covers a good part of the view.
    EXPECT_GT(after, 0.15) << "the bone shell should be opaque after the drag";
}

TEST(Viewer, SliceProbeReportsTheKnownValueAndGradient) {
    REQUIRE_DISPLAY();
    auto volume = linearRamp();
    TransferFunction tf;
    tf.opacityPoints = {{0.0, 0.0}, {99.0, 0.0}, {100.0, 1.0}, {300.0, 1.0}};
    tf.colorPoints = {{0.0, {1.0, 1.0, 1.0}}};
    app::Viewer viewer(smallViewer(volume, tf));
    // Axial slice 5 (z = 5 mm): radiological, so image right is the patient's left (+x) and down is posterior (+y);
    // pixel (u, v) is world (u, v, 5) for this volume with unit spacing and identity direction.
    viewer.replay(app::parseReplay(nlohmann::json::parse(R"({"events": [
        {"action": "slice", "axis": "axial", "index": 5},
        {"click": [10, 7], "in": "slice"}]})"),
                                   "test"));
    ASSERT_TRUE(viewer.probe().has_value());
    const ProbeSample& p = *viewer.probe();
    EXPECT_NEAR(p.world.x, 10.0, 1e-3);
    EXPECT_NEAR(p.world.y, 7.0, 1e-3);
    EXPECT_NEAR(p.world.z, 5.0, 1e-9);
    EXPECT_NEAR(p.value, 3.0 * p.world.x + 4.0 * p.world.y, 1e-4);
    EXPECT_NEAR(p.value, 58.0, 0.02);
    EXPECT_NEAR(p.gradientMagnitude, 5.0, 1e-5);
    EXPECT_NEAR(p.secondDerivative, 0.0, 1e-6);
    // The TF editor shows it as its marker.
    ASSERT_TRUE(viewer.editorState().marker.has_value());
    EXPECT_DOUBLE_EQ(viewer.editorState().marker->value, p.value);
    EXPECT_DOUBLE_EQ(viewer.editorState().marker->gradientMagnitude, p.gradientMagnitude);

    // In the 3D view from the anterior (looking along +y), the ray turns opaque where 3x + 4y first passes 100.
    viewer.settle();
    const glm::dvec2 centre = glm::dvec2(viewer.volumeImage().width, viewer.volumeImage().height) * 0.5 - 0.5;
    viewer.replay({[&] {
        app::ReplayEvent click;
        click.kind = app::ReplayEvent::Kind::Click;
        click.region = "3d";
        click.at = centre;
        return click;
    }()});
    ASSERT_TRUE(viewer.probe().has_value());
    EXPECT_NEAR(viewer.probe()->gradientMagnitude, 5.0, 1e-5);
    // Opacity 1 per unit distance from value 100: the threshold falls within a step (0.5 mm, 2 HU along +y) of it.
    EXPECT_GT(viewer.probe()->value, 99.0);
    EXPECT_LT(viewer.probe()->value, 104.0);

    // "Place widget here" puts a boundary widget at the probed value.
    viewer.command("place-widget", nlohmann::json::object());
    ASSERT_EQ(viewer.scene().transferFunction().widgets.size(), 1u);
    EXPECT_DOUBLE_EQ(viewer.scene().transferFunction().widgets[0].center, viewer.probe()->value);
}

// Window/level by drag in the slice view, as on a reading workstation: right widens the window, up raises the level,
// by a thousandth of the volume's range per window pixel; a preset sets the usual CT values; a drag is not a probe.
TEST(Viewer, DraggingInTheSliceViewAdjustsWindowAndLevel) {
    REQUIRE_DISPLAY();
    auto volume = skullPhantom(24);
    TransferFunction tf;
    tf.opacityPoints = {{-1000, 0}, {1000, 0}};
    app::Viewer viewer(smallViewer(volume, tf));
    viewer.replay(app::parseReplay(nlohmann::json::parse(R"({"events": [{"action": "slice", "axis": "axial"}]})"), "test"));
    viewer.settle();
    const WindowLevel start = viewer.sliceView().windowLevel;
    const std::uint64_t revision = viewer.sliceView().revision;
    viewer.replay(app::parseReplay(
        nlohmann::json::parse(R"({"events": [{"drag": [[4, 12], [16, 12]], "in": "slice", "steps": 6}]})"), "test"));
    const WindowLevel wider = viewer.sliceView().windowLevel;
    EXPECT_GT(wider.window, start.window + 10.0) << "a drag to the right widens the window";
    EXPECT_DOUBLE_EQ(wider.level, start.level) << "a horizontal drag keeps the level";
    EXPECT_FALSE(viewer.probe().has_value()) << "a drag is not a click";
    viewer.replay(app::parseReplay(
        nlohmann::json::parse(R"({"events": [{"drag": [[12, 16], [12, 4]], "in": "slice", "steps": 6}]})"), "test"));
    const WindowLevel raised = viewer.sliceView().windowLevel;
    EXPECT_GT(raised.level, wider.level + 10.0) << "a drag upward raises the level";
    EXPECT_DOUBLE_EQ(raised.window, wider.window) << "a vertical drag keeps the window";
    viewer.settle();
    EXPECT_GT(viewer.sliceView().revision, revision) << "the slice image is redrawn with the new window";
}

TEST(Viewer, ASavedSessionReloadsToTheSameImage) {
    REQUIRE_DISPLAY();
    auto volume = skullPhantom(24);
    const auto volumePath = scratch("phantom.nrrd");
    writeNrrd(*volume, volumePath, true);
    const auto sessionPath = scratch("session.json");
    TransferFunction tf;
    tf.opacityPoints = {{-1000, 0}, {500, 0}, {1000, 0.6}};
    tf.colorPoints = {{-1000, {0.2, 0.2, 0.2}}, {1000, {1.0, 0.9, 0.8}}};
    Image first;
    {
        app::ViewerConfig config = smallViewer(std::make_shared<Volume>(readVolume(volumePath)), tf);
        config.session.volumePath = volumePath;
        app::Viewer viewer(std::move(config));
        viewer.replay(app::parseReplay(nlohmann::json::parse(R"({"events": [
            {"drag": [[40, 40], [70, 55]], "in": "3d"},
            {"action": "add-widget", "shape": "gaussian", "value": 40, "gradient": 0, "opacity": 0.3,
             "color": [0.9, 0.3, 0.2]},
            {"action": "save-session", "path": ")" + sessionPath.string() + R"("}]})"),
                                       "test"));
        first = viewer.volumeImage();
        EXPECT_NE(viewer.camera().azimuthDegrees, 0.0) << "the drag should have orbited the camera";
    }
    ASSERT_FALSE(first.empty());
    Session session = readSession(sessionPath);
    EXPECT_EQ(session.preset->transferFunction.widgets.size(), 1u);
    app::ViewerConfig config = smallViewer(std::make_shared<Volume>(readVolume(session.volumePath)), TransferFunction{});
    config.session = session;
    app::Viewer again(std::move(config));
    again.settle();
    const ImageDifference d = compareImages(first, again.volumeImage());
    EXPECT_EQ(d.maxAbs, 0.0) << "rmse " << d.rmse;
    EXPECT_GT(opaqueFraction(first), 0.05) << "something was drawn";
}

TEST(Viewer, BadReplayScriptsNameTheFileAndTheEvent) {
    const auto path = scratch("bad.json");
    auto refused = [&](const std::string& text, const std::string& expected) {
        std::ofstream(path) << text;
        try {
            app::readReplay(path);
            ADD_FAILURE() << "accepted: " << text;
        } catch (const FileError& e) {
            EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
        }
    };
    refused("{\"events\": [", "not valid JSON");
    refused("{\"nothing\": 1}", "\"events\"");
    refused("{\"events\": [{\"click\": [1, 2]}, {\"key\": \"NOSUCHKEY\"}]}", "event 1");
    refused("{\"events\": [{\"drag\": [[0, 0]]}]}", "event 0");
    refused("{\"events\": [{\"click\": [1, 2], \"in\": \"elsewhere\"}]}", "unknown region");
    EXPECT_THROW(app::readReplay(scratch("missing.json")), FileError);
    EXPECT_EQ(app::parseReplay(nlohmann::json::parse(R"({"events": [{"settle": true}, {"key": "DELETE"}]})"), "x").size(),
              2u);
}

}  // namespace
}  // namespace volscope
