// The math under the viewer's 3D-view widgets, without a window: the projection the overlays and crop handles use
// (the inverse of Camera::rayThroughPixel), the light sphere's disc-to-direction map, the crop box's face moves, and
// the help's lines made from the key and command tables.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "app/clip_plane_widget.h"
#include "app/crop_box_widget.h"
#include "app/help_overlay.h"
#include "app/light_widget.h"
#include "app/view_overlay.h"
#include "app/viewer.h"
#include "core/camera.h"

namespace volscope {
namespace {

// A point along the ray through a pixel's centre projects back to that centre, in both projections and at any depth.
TEST(ViewOverlay, ImageFromWorldInvertsTheRayThroughAPixel) {
    for (Projection projection : {Projection::Orthographic, Projection::Perspective}) {
        Camera camera;
        camera.projection = projection;
        camera.azimuthDegrees = 30;
        camera.elevationDegrees = -20;
        camera.rollDegrees = 10;
        camera.zoom = 1.7;
        camera.target = {5, -3, 8};
        const glm::ivec2 size(160, 90);
        for (const glm::dvec2 pixel : {glm::dvec2(0, 0), glm::dvec2(159, 89), glm::dvec2(37, 61)}) {
            const Ray ray = camera.rayThroughPixel(pixel.x, pixel.y, size.x, size.y);
            for (double t : {100.0, 480.0, 700.0}) {
                const auto p = app::imageFromWorld(camera, size, ray.origin + t * ray.direction);
                ASSERT_TRUE(p);
                EXPECT_NEAR(p->x, pixel.x + 0.5, 1e-9);
                EXPECT_NEAR(p->y, pixel.y + 0.5, 1e-9);
            }
        }
        if (projection == Projection::Perspective) {
            EXPECT_FALSE(app::imageFromWorld(camera, size, camera.eye() + (camera.eye() - camera.target)));
        }
    }
}

// The disc's centre is the eye's direction; its rim the view's sides; a point at radius r lies at asin(r) from the
// view axis. In world space a headlight follows the camera, a fixed light does not.
// Translucency's control beside the shadows switch: offered with shadows by the renderers that draw it, and where it is
// not, it says why (MIP, MinIP and average ignore it as they ignore shadows).
TEST(LightWidget, TranslucencyControlSaysWhereItDoesNotApply) {
    RenderSettings s;
    s.shadows = true;
    EXPECT_TRUE(app::translucencyControl(s, "slice").applies);
    EXPECT_TRUE(app::translucencyControl(s, "reference").applies);
    EXPECT_EQ(app::translucencyControl(s, "slice").label, "translucency");
    EXPECT_FALSE(app::translucencyControl(s, "shearwarp").applies);
    EXPECT_EQ(app::translucencyControl(s, "shearwarp").label, "translucency: not in shearwarp");
    for (CompositeMode mode : {CompositeMode::Mip, CompositeMode::MinIp, CompositeMode::Average}) {
        s.mode = mode;
        const app::TranslucencyControl t = app::translucencyControl(s, "reference");
        EXPECT_FALSE(t.applies);
        EXPECT_EQ(t.label, "translucency: not in " + compositeModeName(mode));
    }
    s.mode = CompositeMode::Composite;
    s.shadows = false;
    EXPECT_EQ(app::translucencyControl(s, "slice").label, "translucency: with shadows");
}

TEST(LightWidget, DiscPointsAreDirectionsOnTheFrontHemisphere) {
    EXPECT_EQ(app::viewDirectionOnDisc({0, 0}), glm::dvec3(0, 0, 1));
    EXPECT_EQ(app::viewDirectionOnDisc({2, 0}), glm::dvec3(1, 0, 0));  // outside: on the rim
    const glm::dvec3 d = app::viewDirectionOnDisc({0.3, -0.4});
    EXPECT_NEAR(glm::length(d), 1.0, 1e-12);
    EXPECT_NEAR(std::acos(d.z), std::asin(0.5), 1e-12);
    EXPECT_DOUBLE_EQ(d.x / d.y, 0.3 / -0.4);

    Camera camera;  // from the anterior: view +x is the patient's left (+x LPS), view +z the anterior (-y LPS)
    const glm::dvec3 w = app::worldDirection(Light{}, camera);
    EXPECT_NEAR(w.y, -1.0, 1e-12);
    camera.azimuthDegrees = 90;  // from the patient's left
    EXPECT_NEAR(app::worldDirection(Light{}, camera).x, 1.0, 1e-12);
    const Light fixed{{0, 0, 2}, glm::dvec3(1), false};
    EXPECT_EQ(app::worldDirection(fixed, camera), glm::dvec3(0, 0, 1));
}

TEST(CropBoxWidget, FacesStayInsideTheVolumeAndApart) {
    VolumeGeometry g;
    g.dims = {10, 20, 5};
    const CropBox whole = app::cropOrVolume(std::nullopt, g);
    EXPECT_EQ(whole.minIndex, glm::dvec3(-0.5));
    EXPECT_EQ(whole.maxIndex, glm::dvec3(9.5, 19.5, 4.5));
    CropBox b = app::moveCropFace(whole, g, 0, 1, 6.25);
    EXPECT_EQ(b.maxIndex.x, 6.25);
    b = app::moveCropFace(b, g, 0, 0, 100.0);  // the min face stops a voxel short of the max face
    EXPECT_EQ(b.minIndex.x, 5.25);
    b = app::moveCropFace(b, g, 2, 0, -7.0);  // and at the volume's box
    EXPECT_EQ(b.minIndex.z, -0.5);
    b = app::moveCropFace(b, g, 1, 1, 40.0);
    EXPECT_EQ(b.maxIndex.y, 19.5);
    const CropBox clipped = app::cropOrVolume(CropBox{{-5, 2, 1}, {50, 3, 2}}, g);
    EXPECT_EQ(clipped.minIndex, glm::dvec3(-0.5, 2, 1));
    EXPECT_EQ(clipped.maxIndex, glm::dvec3(9.5, 3, 2));
    EXPECT_EQ(app::cropHandleName(1, 1), "crop j+");
}

// Every command of the viewer's table is in the help, with its required arguments marked, and every key line names
// the command it runs.
TEST(HelpOverlay, ListsEveryCommandAndKey) {
    const auto commands = app::Viewer::commands();
    const std::vector<app::KeyHelp> keys = {{"F1", "this help", "help"}, {"R", "reset the camera", "reset-camera"}};
    const auto lines = app::helpLines(keys, commands);
    auto has = [&](const std::string& text) {
        for (const std::string& l : lines)
            if (l.find(text) != std::string::npos) return true;
        return false;
    };
    for (const app::CommandInfo& c : commands) EXPECT_TRUE(has("  " + c.name)) << c.name;
    EXPECT_TRUE(has("  preset name*"));
    EXPECT_TRUE(has("  F1    this help  (help)"));
    EXPECT_TRUE(has("(reset-camera)"));
    for (const char* name : {"light", "crop", "help"})
        EXPECT_TRUE(std::any_of(commands.begin(), commands.end(), [&](const app::CommandInfo& c) { return c.name == name; }))
            << name;
}

// The clip-plane control's plane: through the centre or the crosshair, along an LPS axis or the view, flipped and
// offset along its normal; the half it keeps is the one the normal points into.
TEST(ClipPlaneWidget, ThePlaneFollowsTheControls) {
    using namespace app;
    const glm::dvec3 centre(10.0, 20.0, 30.0), crosshair(1.0, 2.0, 3.0);
    ClipPlaneWidget w;
    w.normal = ClipNormal::LeftRight;
    EXPECT_EQ(clipPlaneFor(w, centre, crosshair), (ClipPlane{centre, {1.0, 0.0, 0.0}}));
    w.anchor = ClipAnchor::Crosshair;
    EXPECT_EQ(clipPlaneFor(w, centre, crosshair).point, crosshair);
    EXPECT_EQ(clipPlaneFor(w, centre, std::nullopt).point, centre) << "no crosshair yet: the centre";
    w.normal = ClipNormal::InferiorSuperior;
    w.flip = true;
    w.offsetMm = 5.0;
    EXPECT_EQ(clipPlaneFor(w, centre, crosshair), (ClipPlane{{1.0, 2.0, -2.0}, {0.0, 0.0, -1.0}}));
    w = ClipPlaneWidget{};
    w.viewDirection = {0.0, 3.0, -4.0};
    const ClipPlane along = clipPlaneFor(w, centre, crosshair);
    EXPECT_NEAR(glm::distance(along.normal, glm::dvec3(0.0, 0.6, -0.8)), 0.0, 1e-15) << "the far half is kept";
}

// The widget edits its own plane only: planes from --clip-plane or a session stay, and a seventh is refused.
TEST(ClipPlaneWidget, ReplacesOnlyItsOwnPlane) {
    using namespace app;
    const ClipPlane given{{0.0, 0.0, 0.0}, {1.0, 0.0, 0.0}}, a{{1.0, 2.0, 3.0}, {0.0, 0.0, 1.0}},
        b{{1.0, 2.0, 4.0}, {0.0, 0.0, 1.0}};
    std::vector<ClipPlane> planes{given};
    std::optional<ClipPlane> own;
    ASSERT_TRUE(replaceWidgetPlane(planes, own, a));
    EXPECT_EQ(planes, (std::vector<ClipPlane>{given, a}));
    ASSERT_TRUE(replaceWidgetPlane(planes, own, b));
    EXPECT_EQ(planes, (std::vector<ClipPlane>{given, b})) << "moved, not added";
    ASSERT_TRUE(replaceWidgetPlane(planes, own, std::nullopt));
    EXPECT_EQ(planes, std::vector<ClipPlane>{given}) << "unticked: the given plane stays";
    EXPECT_FALSE(own.has_value());
    std::vector<ClipPlane> full(kMaxClipPlanes, given);
    EXPECT_FALSE(replaceWidgetPlane(full, own, a));
    EXPECT_EQ(full.size(), std::size_t(kMaxClipPlanes));
    EXPECT_FALSE(own.has_value());
}

// The widget follows the scene's list: a list replaced without its plane (a replay's set-option clip-plane, a
// session) unticks it; a list that still holds it leaves it as it is.
TEST(ClipPlaneWidget, IsUntickedWhenTheScenesPlanesNoLongerHoldItsOwn) {
    using namespace app;
    const ClipPlane given{{0.0, 0.0, 0.0}, {1.0, 0.0, 0.0}}, mine{{1.0, 2.0, 3.0}, {0.0, 1.0, 0.0}};
    ClipPlaneWidget widget;
    widget.enabled = true;
    std::vector<ClipPlane> planes{given};
    ASSERT_TRUE(replaceWidgetPlane(planes, widget.own, mine));
    followScenePlanes(widget, planes);
    EXPECT_TRUE(widget.enabled);
    EXPECT_EQ(widget.own, mine);
    planes = {given};  // replaced from outside
    followScenePlanes(widget, planes);
    EXPECT_FALSE(widget.enabled);
    EXPECT_FALSE(widget.own.has_value());
    ASSERT_TRUE(replaceWidgetPlane(planes, widget.own, std::nullopt));
    EXPECT_EQ(planes, std::vector<ClipPlane>{given}) << "unticking then removes nothing of the scene's";
}

}  // namespace
}  // namespace volscope
