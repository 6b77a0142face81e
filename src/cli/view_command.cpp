// `volscope view`: the interactive viewer (src/app/viewer.h) over the scene `render` would draw; with --replay it
// plays recorded input in a hidden window and with --screenshot saves what the window shows.
#include <filesystem>
#include <sstream>

#include <CLI/CLI.hpp>

#include "app/replay.h"
#include "app/viewer.h"
#include "cli/commands.h"
#include "core/error.h"
#include "io/atomic_write.h"
#include "io/image_io.h"

namespace volscope::cli {

CLI::App* addViewCommand(CLI::App& app, ViewOptions& o, std::string& gl) {
    CLI::App* cmd = app.add_subcommand("view", "Open the interactive viewer: 3D view, transfer-function editor, slice view");
    cmd->add_option("FILE", o.scene.input.path, "Volume file or a folder of DICOM files");
    addSceneOptions(*cmd, o.scene, gl);
    cmd->add_option("--replay", o.replay, "Play recorded input (events.json) in a hidden window, then exit");
    cmd->add_option("--screenshot", o.screenshot,
                    "Save what the window shows (.png or .exr) after the replay, or after the first settled frame, then exit");
    cmd->add_option("--window-size", o.windowSize, "Window size WxH")->capture_default_str();
    return cmd;
}

void runView(const ViewOptions& o) {
    int width = 0, height = 0;
    {
        char x = 0;
        std::istringstream in(o.windowSize);
        if (!(in >> width >> x >> height) || (x != 'x' && x != 'X') || !in.eof() || width < 320 || height < 240 ||
            width > 8192 || height > 8192)
            throw UsageError("--window-size must be WxH with W 320..8192 and H 240..8192, got '" + o.windowSize + "'");
    }
    std::vector<app::ReplayEvent> events;
    if (o.replay) events = app::readReplay(*o.replay);
    if (o.screenshot) checkWritableDestination(*o.screenshot);

    // The window opens at once; the volume is read on the viewer's worker, which shows the progress.
    app::ViewerConfig config;
    config.session = prepareSession(o.scene, "view");
    std::error_code ec;  // a missing file is said before any window (the rest of the read's checks come with it)
    if (!std::filesystem::exists(config.session.volumePath, ec)) throw FileError(config.session.volumePath, "no such file");
    config.load = [&o, session = config.session](const std::function<void(double)>& progress) mutable {
        ReadOptions read = o.scene.input.read;
        read.progress = progress;
        auto volume = std::make_shared<const Volume>(readVolume(session.volumePath, read));
        const Camera camera = frameCamera(o.scene, session, volume->geometry());
        return std::pair<std::shared_ptr<const Volume>, Camera>(std::move(volume), camera);
    };
    config.session.render.options.gl = o.scene.gl;
    config.session.render.options.verbose = o.scene.verbose;
    config.windowWidth = width;
    config.windowHeight = height;
    // A scripted or screenshot run needs no person: the window stays hidden.
    config.visible = !o.replay && !o.screenshot;
    app::Viewer viewer(std::move(config));
    if (o.replay) viewer.replay(events);
    else if (o.screenshot) viewer.settle();
    else viewer.run();
    if (o.screenshot) writeImage(viewer.windowImage(), *o.screenshot);
}

}  // namespace volscope::cli
