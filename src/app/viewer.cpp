#include "app/viewer.h"
#include "app/viewer_impl.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <future>
#include <fstream>
#include <map>
#include <thread>

#include <glad/gl.h>
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_stdlib.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include <nlohmann/json.hpp>

#include "app/crop_box_widget.h"
#include "app/file_dialog.h"
#include "app/help_overlay.h"
#include "app/light_widget.h"
#include "app/view_model.h"
#include "app/view_overlay.h"
#include "core/error.h"
#include "io/volume_reader.h"
#include "core/optics.h"
#include "core/legend.h"
#include "core/orientation_marker.h"
#include "core/sampling.h"
#include "core/voxel_grid.h"
#include "io/image_io.h"
#include "io/preset_io.h"
#include "render/gl/gl_objects.h"
#include "render/gl/gl_textures.h"
#include "render/gl/glfw_context.h"
#include "render/gl/render_target.h"
#include "render/render_options.h"

namespace volscope::app {

namespace {

// Long enough to read a line twice, short enough that an old message is not taken for news.
constexpr double kMessageSeconds = 8.0;

// A renderer's error says what to do in the command line's words ("use --mode average"); the window has the same
// option as a control of the Scene panel, by the same name (the options table feeds both).
// Scanned by hand: GCC 12's <regex> trips -Wmaybe-uninitialized in the sanitizer build.
std::string inWindowWords(const std::string& message) {
    const auto isName = [](char c) { return (c >= 'a' && c <= 'z') || c == '-'; };
    const auto isValue = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == ','; };
    std::string out;
    std::size_t at = 0;
    for (std::size_t use; (use = message.find("use --", at)) != std::string::npos;) {
        std::size_t name = use + 6, nameEnd = name;
        while (nameEnd < message.size() && isName(message[nameEnd])) ++nameEnd;
        std::size_t valueEnd = nameEnd + 1;
        while (valueEnd < message.size() && isValue(message[valueEnd])) ++valueEnd;
        const bool flag = nameEnd > name && message[name] != '-' && nameEnd < message.size() &&
                          message[nameEnd] == ' ' && valueEnd > nameEnd + 1;
        if (!flag) {
            out += message.substr(at, name - at);
            at = name;
            continue;
        }
        out += message.substr(at, use - at) + "set " + message.substr(name, nameEnd - name) + " to " +
               message.substr(nameEnd + 1, valueEnd - nameEnd - 1) + " in the Scene panel";
        at = valueEnd;
    }
    return out + message.substr(at);
}

double nowSeconds() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// Image (double RGBA, row 0 at the top) to 8-bit RGBA rows in the same order: texture row 0 is then v = 0,
// which ImGui draws at the top.
std::vector<unsigned char> toRgba8(const Image& image) {
    std::vector<unsigned char> bytes(std::size_t(image.width) * image.height * 4);
    for (std::size_t i = 0; i < image.pixels.size(); ++i)
        for (int c = 0; c < 4; ++c)
            bytes[4 * i + c] = static_cast<unsigned char>(std::lround(std::clamp(image.pixels[i][c], 0.0, 1.0) * 255.0));
    return bytes;
}

void* textureId(const gl::Texture& t) { return reinterpret_cast<void*>(static_cast<std::intptr_t>(t.id())); }

}  // namespace

Viewer::Impl::Impl(ViewerConfig c)
    : config(std::move(c)),
      scheduler({[] { glfwPostEmptyEvent(); }, [this](const std::string& m) { message = inWindowWords(m); },
                 config.makeRenderer, /*warmFastPreview=*/true}) {}

void Viewer::Impl::noteControl(const std::string& name) {
    if (!ImGui::IsItemVisible()) return;  // scrolled out of its panel: a click there would hit something else
    const ImVec2 lo = ImGui::GetItemRectMin(), hi = ImGui::GetItemRectMax();
    controlsDrawn[name] = {{lo.x, lo.y}, {hi.x, hi.y}};
}

void Viewer::Impl::open() {
    VS_CHECK(config.volume != nullptr || config.load);
    Session& s = config.session;
    // An unknown renderer is a UsageError, before any window.
    if (config.volume) openScene(config.session, config.volume);
    else ViewModel::checkRenderer(s.renderer);

    gl::WindowOptions w;
    w.width = config.windowWidth;
    w.height = config.windowHeight;
    w.visible = config.visible;
    w.title = "volscope - " + s.volumePath.filename().string();
    window = gl::createWindow(w);
    window->makeCurrent();
    glfwSwapInterval(1);
    // The last pointer motion the event loop has taken in, for run()'s frame reports (ImGui 1.86's GLFW backend
    // polls the cursor and installs no callback of its own here).
    glfwSetWindowUserPointer(window->window(), this);
    glfwSetCursorPosCallback(window->window(), [](GLFWwindow* w, double x, double y) {
        static_cast<Impl*>(glfwGetWindowUserPointer(w))->lastMotion = {x, y};
    });

    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGuiIO& io = ImGui::GetIO();
    io.IniFilename = nullptr;  // the layout is fixed; nothing to remember between runs
    ImGui::StyleColorsDark();
    ImGui_ImplGlfw_InitForOpenGL(window->window(), true);
    ImGui_ImplOpenGL3_Init("#version 330");
    imguiReady = true;

    volumeTexture = gl::makeTexture();
    sliceTexture = gl::makeTexture();
    valueHistogramTexture = gl::makeTexture();
    jointHistogramTexture = gl::makeTexture();
    for (gl::Texture& t : mprTextures) t = gl::makeTexture();
    if (!model) startLoad(config.load);
}

void Viewer::Impl::openScene(const Session& session, std::shared_ptr<const Volume> volume) {
    model.emplace(session, std::move(volume),
                  ViewModelHooks{[this] { scheduler.invalidate(); }, [this] { scheduler.forgetRenderers(); }});
    slice.windowLevel = defaultWindowLevel(this->volume());
    mpr = {};
    resetMprViews(mpr, this->volume(), slice.windowLevel);
    applyViewerSession(session);
}

void Viewer::Impl::applyViewerSession(const Session& s) {
    if (!s.viewerLayout.empty()) viewLayout = parseViewLayout(s.viewerLayout).value_or(viewLayout);
    if (s.crosshair) setCrosshair(mpr, *s.crosshair);
}

Session Viewer::Impl::viewerSession() const {
    Session s = model->currentSession(viewSize);
    s.viewerLayout = viewLayoutName(viewLayout);
    s.crosshair = mpr.crosshair;
    return s;
}

void Viewer::Impl::startLoad(VolumeRead read) {
    load = std::make_unique<Load>();
    Load* l = load.get();
    l->result = std::async(std::launch::async, [read = std::move(read), l] {
        auto loaded = read([l](double fraction) {
            if (l->cancel) throw LoadCancelled{};
            l->fraction = fraction;
            glfwPostEmptyEvent();  // the window draws the new fraction
        });
        // The largest gradient magnitude (a gradient pass over every voxel: seconds at clinical sizes) here too,
        // not on the window's thread: shading needs it for the first render. The histograms (a second such pass)
        // wait for the first image (startHistograms).
        l->fraction = 1.0;
        glfwPostEmptyEvent();
        if (loaded.first) loaded.first->maxGradientMagnitude();
        return loaded;
    });
}

bool Viewer::Impl::finishLoad() {
    if (model) return true;
    if (!load || load->result.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return false;
    auto [volume, camera] = load->result.get();
    const auto read = std::chrono::steady_clock::now();
    const bool verbose = config.session.render.options.verbose;
    if (verbose)
        std::fprintf(stderr, "volscope: view: %s read, with its largest gradient, in %.2f s\n",
                     config.session.volumePath.string().c_str(),
                     std::chrono::duration<double>(read - load->start).count());
    load.reset();
    config.session.camera = camera;
    openScene(config.session, std::move(volume));
    if (verbose)
        std::fprintf(stderr, "volscope: view: scene in %.2f s\n",
                     std::chrono::duration<double>(std::chrono::steady_clock::now() - read).count());
    return true;
}

void Viewer::Impl::startOpen(const std::filesystem::path& path) {
    if (load) throw UsageError("open: " + (opening.empty() ? config.session.volumePath : opening).string() +
                               " is being read: wait for it");
    opening = path;
    startLoad([path](const std::function<void(double)>& progress) {
        ReadOptions read;
        read.progress = progress;
        auto volume = std::make_shared<const Volume>(readVolume(path, read));
        Camera camera = frameVolume(volume->geometry());
        fitToVolume(camera, volume->geometry(), 1.0);
        return std::pair<std::shared_ptr<const Volume>, Camera>(std::move(volume), camera);
    });
    message = "opening " + path.string() + "...";
}

void Viewer::Impl::pollOpen() {
    if (!model || !load) return;
    if (replaying) load->result.wait();  // replays stay deterministic
    if (load->result.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return;
    // The old volume's histograms cannot be cancelled and replaceVolume waits for them: poll until they are done
    // rather than block the window on them (seconds at clinical sizes).
    if (!replaying && histograms.valid() && histograms.wait_for(std::chrono::seconds(0)) != std::future_status::ready)
        return;
    const std::filesystem::path path = std::exchange(opening, {});
    std::pair<std::shared_ptr<const Volume>, Camera> loaded;
    try {
        loaded = load->result.get();
    } catch (const std::exception& e) {
        load.reset();
        message = std::string(e.what()) + " (kept " + config.session.volumePath.filename().string() + ")";
        return;
    }
    load.reset();
    config.session.volumePath = path;
    replaceVolume(std::move(loaded.first), loaded.second);
}

namespace {
// Whether a TF shows anything in a volume's range: an opaque point or a widget inside it.
bool showsSomethingIn(const TransferFunction& tf, const ValueRange& range) {
    const auto inside = [&](double v) { return v >= range.min && v <= range.max; };
    for (const ScalarPoint& p : tf.opacityPoints)
        if (p.y > 0.0 && inside(p.x)) return true;
    for (const TfWidget& w : tf.widgets)
        if (w.opacity > 0.0 && inside(w.center)) return true;
    return false;
}
}  // namespace

void Viewer::Impl::replaceVolume(std::shared_ptr<const Volume> volume, const Camera& camera) {
    cancelTurntable();
    if (histograms.valid()) histograms.wait();
    histograms = {};
    histogramsShown = false;
    pendingSuggestion.reset();  // the old volume's
    Session s = viewerSession();
    s.volumePath = config.session.volumePath;
    s.camera = camera;
    s.crop.reset();  // in the old volume's index space
    s.crosshair.reset();
    const bool keepTf = showsSomethingIn(model->scene.transferFunction(), volume->range());
    if (!keepTf) s.preset = config.session.preset;
    // The old volume's renderers go now (on their thread, after the render in flight); the scheduler's copy of the
    // old scene with the next render.
    scheduler.forgetRenderers();
    scheduler.invalidate();
    config.volume.reset();  // the caller's first volume, when it gave one
    probe.reset();
    slice = SliceViewState{};
    openScene(s, std::move(volume));
    glfwSetWindowTitle(window->window(), ("volscope - " + s.volumePath.filename().string()).c_str());
    message = "opened " + s.volumePath.string() +
              (keepTf ? "" : " (the transfer function showed nothing in its range: the session's preset instead)");
}

void Viewer::Impl::startHistograms() {
    if (histogramsShown || histograms.valid() || (!scheduler.previewShown() && scheduler.refinedRevision() == 0))
        return;
    histograms = std::async(std::launch::async, [volume = model->scene.sharedVolume()] {
        volume->stats();
        glfwPostEmptyEvent();  // the window uploads them
    });
}

void Viewer::Impl::pollHistograms() {
    if (histogramsShown || !histograms.valid() ||
        (!replaying && histograms.wait_for(std::chrono::seconds(0)) != std::future_status::ready))
        return;
    histograms.get();
    uploadHistograms();
    histogramsShown = true;
    if (const auto options = std::exchange(pendingSuggestion, std::nullopt)) {
        try {
            suggestWith(*options);
        } catch (const Error& e) {
            message = e.what();
        }
    }
}

const VolumeStats& Viewer::Impl::editorStats() {
    if (histogramsShown) return volume().stats();
    pendingStats.maxGradientMagnitude = volume().maxGradientMagnitude();
    return pendingStats;
}

void Viewer::Impl::cancelLoad() {
    if (!load) return;
    load->cancel = true;
    try {
        load->result.wait();
        if (load->result.valid()) load->result.get();
    } catch (...) {
    }
    load.reset();
}

void Viewer::Impl::uploadHistograms() {
    const VolumeStats& stats = volume().stats();
    const auto valueImage = logHistogramImage(stats.valueHistogram, VolumeStats::kValueBins, 1);
    gl::uploadDisplayTexture(valueHistogramTexture, VolumeStats::kValueBins, 1, GL_RED, valueImage.data());
    const auto jointImage = logHistogramImage(stats.jointHistogram, VolumeStats::kValueBins, VolumeStats::kGradientBins);
    gl::uploadDisplayTexture(jointHistogramTexture, VolumeStats::kValueBins, VolumeStats::kGradientBins, GL_RED,
                  jointImage.data());
    model->editor.valueHistogramTexture = textureId(valueHistogramTexture);
    model->editor.jointHistogramTexture = textureId(jointHistogramTexture);
}

void Viewer::Impl::close() {
    cancelLoad();
    cancelTurntable();
    if (histograms.valid()) histograms.wait();
    scheduler.shutdown();
    if (!window) return;
    window->makeCurrent();
    volumeTexture = {};
    sliceTexture = {};
    valueHistogramTexture = {};
    jointHistogramTexture = {};
    for (gl::Texture& t : mprTextures) t = {};
    frameTarget = {};
    if (imguiReady) {
        ImGui_ImplOpenGL3_Shutdown();
        ImGui_ImplGlfw_Shutdown();
        ImGui::DestroyContext();
    }
    window.reset();
}

RenderSettings Viewer::Impl::viewSettings() const {
    RenderSettings s = model->settings;
    s.width = viewSize.x;
    s.height = viewSize.y;
    return s;
}

void Viewer::Impl::update3D(bool interacting) {
    FrameInput input;
    input.now = nowSeconds();
    input.interacting = interacting;
    input.mouseHeld = ImGui::IsAnyMouseDown();
    input.replaying = replaying;
    input.settling = settling;
    std::optional<Image> image =
        scheduler.update({model->scene, model->camera, viewSettings(), model->rendererOptions,
                          model->interactiveFrameMs},
                         model->rendererName, input);
    if (image) {
        if (orientationMarker) drawOrientationMarker(*image, model->camera);
        if (model->settings.legend) drawLegend(*image, model->scene, model->camera);
        const auto bytes = toRgba8(*image);
        gl::uploadDisplayTexture(volumeTexture, image->width, image->height, GL_RGBA, bytes.data());
    }
    scheduler.startErrorJob(model->scene, model->camera, model->rendererName);
}

void Viewer::Impl::trackError(bool on) {
    scheduler.trackError(on);
    scheduler.startErrorJob(model->scene, model->camera, model->rendererName);
}

void Viewer::Impl::startTurntable(int frames, const std::filesystem::path& folder) {
    if (frames < 1 || frames > 3600) throw UsageError("turntable frames must be 1..3600");
    if (turntable) throw UsageError("a turntable is being written: cancel it first");
    std::filesystem::create_directories(folder);
    if (!scheduler.renderer(model->rendererName, model->rendererOptions))
        throw UsageError("renderer " + model->rendererName + " is not available");
    turntable = std::make_unique<Turntable>(model->scene);
    turntable->frames = frames;
    turntable->folder = folder;
    turntable->renderer = model->rendererName;
    turntable->camera = model->camera;
    turntable->settings = model->settings;
    turntable->marker = orientationMarker;
    turntable->settings.width = std::max(viewSize.x, 8);
    turntable->settings.height = std::max(viewSize.y, 8);
    turntable->settings.cancel = &turntable->cancel;
    nextTurntableFrame();
}

void Viewer::Impl::nextTurntableFrame() {
    Turntable& t = *turntable;
    Renderer* r = scheduler.renderer(t.renderer, model->rendererOptions);
    if (!r) throw UsageError("renderer " + t.renderer + " is not available");
    auto done = std::make_shared<std::promise<void>>();
    t.frame = done->get_future();
    const int i = t.written;
    scheduler.postToRenderThread([&t, r, i, done] {
        try {
            Camera c = t.camera;
            c.azimuthDegrees = t.camera.azimuthDegrees + 360.0 * i / t.frames;
            RenderStats stats;
            Image image = r->render(t.scene, c, t.settings, stats);
            if (t.marker) drawOrientationMarker(image, c);
            if (t.settings.legend) drawLegend(image, t.scene, c);
            char name[32];
            std::snprintf(name, sizeof name, "frame_%04d.png", i);
            writeImage(image, t.folder / name);
            done->set_value();
        } catch (...) {
            done->set_exception(std::current_exception());
        }
        glfwPostEmptyEvent();
    });
}

void Viewer::Impl::pollTurntable() {
    if (!turntable) return;
    Turntable& t = *turntable;
    if (replaying) t.frame.wait();
    if (t.frame.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return;
    try {
        t.frame.get();
        ++t.written;
        if (t.written < t.frames && !t.cancel) {
            nextTurntableFrame();
            return;
        }
        message = (t.cancel ? "turntable cancelled: wrote " + std::to_string(t.written) + " of "
                            : "wrote ") +
                  std::to_string(t.frames) + " frames to " + t.folder.string();
    } catch (const RenderCancelled&) {
        message = "turntable cancelled: wrote " + std::to_string(t.written) + " of " + std::to_string(t.frames) +
                  " frames to " + t.folder.string();
    } catch (const std::exception& e) {
        message = std::string("turntable: ") + e.what();
    }
    turntable.reset();
}

void Viewer::Impl::cancelTurntable() {
    if (!turntable) return;
    turntable->cancel = true;
    turntable->frame.wait();
    pollTurntable();
}

void Viewer::Impl::setProbe(const ProbeSample& p) {
    probe = p;
    model->editor.marker = DomainMarker{p.value, p.gradientMagnitude, p.secondDerivative};
    slice.marker = p.world;
    slice.focus = p.world;
    // Linked views: the slice view moves to the probed point.
    int index = 0;
    slicePixelOf(slice.plane, p.world, &index);
    if (index >= 0 && index < slice.plane.sliceCount && index != slice.index) {
        slice.index = index;
        slice.dirty = true;
    }
    setCrosshair(mpr, p.world);
}

void Viewer::Impl::feedReplayInput() {
    ImGuiIO& io = ImGui::GetIO();
    int w = 0, h = 0, fw = 0, fh = 0;
    glfwGetWindowSize(window->window(), &w, &h);
    glfwGetFramebufferSize(window->window(), &fw, &fh);
    io.DisplaySize = ImVec2(float(w), float(h));
    io.DisplayFramebufferScale = ImVec2(w > 0 ? float(fw) / w : 1.0f, h > 0 ? float(fh) / h : 1.0f);
    io.DeltaTime = 1.0f / 60.0f;
    io.MousePos = ImVec2(float(input.mouse.x), float(input.mouse.y));
    for (int b = 0; b < 3; ++b) io.MouseDown[b] = input.down[b];
    io.MouseWheel = float(input.wheel);
    input.wheel = 0.0;
    std::fill(std::begin(io.KeysDown), std::end(io.KeysDown), false);
    if (input.key > 0 && input.key < int(IM_ARRAYSIZE(io.KeysDown))) io.KeysDown[input.key] = true;
    io.KeyShift = input.shift;
    io.KeyCtrl = input.ctrl;
    for (char ch : input.text) io.AddInputCharacter(static_cast<unsigned char>(ch));
    input.text.clear();
}

void Viewer::Impl::frame() {
    window->makeCurrent();
    const bool loaded = finishLoad();
    pollOpen();
    if (loaded) pollHistograms();
    scheduler.pollErrorJob();
    pollTurntable();
    ImGui_ImplOpenGL3_NewFrame();
    if (replaying) feedReplayInput();
    else ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    if (!loaded) {
        drawLoading();
        ImGui::Render();
        present();
        return;
    }

    const ImVec2 display = ImGui::GetIO().DisplaySize;
    // Layout: 3D view and slice view side by side on top, controls below them, the TF editor on the right.
    const float menu = ImGui::GetFrameHeight();
    // The 3D view's right and bottom edges and the editor's left edge are dragged to resize (layout).
    const float editorWidth = layout.editorWidth > 0.0f
                                  ? std::clamp(layout.editorWidth, 200.0f, std::max(200.0f, display.x * 0.7f))
                                  : std::clamp(display.x * 0.34f, 300.0f, 520.0f);
    const float left = display.x - editorWidth;
    const float topHeight = std::max(display.y * layout.topFraction, 200.0f);
    drawMenuAndStatus();
    bool interacting = false;
    if (viewLayout == ViewLayout::ThreeSlices) {
        // 3D Slicer's "conventional" layout: the 3D view above the axial, coronal and sagittal views.
        constexpr float k3DFraction = 0.55f;  // of the height above the Scene panel
        const float viewHeight = std::floor((topHeight - menu) * k3DFraction);
        interacting |= draw3DPanel(ImVec2(0, menu), ImVec2(left, viewHeight), false);
        drawMprViews(ImVec2(0, menu + viewHeight), ImVec2(left, topHeight - menu - viewHeight));
    } else {
        const float viewWidth = left * layout.viewFraction;
        interacting |= draw3DPanel(ImVec2(0, menu), ImVec2(viewWidth, topHeight - menu), true);
        interacting |= drawSliceView(ImVec2(viewWidth, menu), ImVec2(left - viewWidth, topHeight - menu));
    }
    drawControls(ImVec2(0, topHeight), ImVec2(left, display.y - topHeight));
    interacting |= drawEditor(ImVec2(left, menu), ImVec2(editorWidth, display.y - menu));
    if (showHelp) showHelp = drawHelpOverlay(helpText());
    handleKeys();
    ImGui::Render();
    controls = std::move(controlsDrawn);
    controlsDrawn.clear();

    // The 3D view: a preview while something is being dragged, refined once the mouse is up and has rested.
    // Replays do not wait for the clock: they refine on release, and settle() refines whatever the buttons.
    update3D(interacting);
    startHistograms();
    updateSliceImages();

    present();
}

void Viewer::Impl::present() {
    int fw = 0, fh = 0;
    glfwGetFramebufferSize(window->window(), &fw, &fh);
    fw = std::max(fw, 1);
    fh = std::max(fh, 1);
    frameTarget.ensure(fw, fh, {GL_RGBA8}, false, "RGBA8 window frame");
    frameTarget.clear(glm::vec4(0.08f, 0.08f, 0.1f, 1.0f));
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
    frameTarget.blitToWindow();
    glfwSwapBuffers(window->window());
}

glm::dvec2 Viewer::Impl::toWindow(const ReplayEvent& e, glm::dvec2 p) const {
    if (!e.control.empty()) {
        auto it = controls.find(e.control);
        if (it == controls.end()) {
            std::string known;
            for (const auto& [name, rect] : controls) known += (known.empty() ? "" : ", ") + name;
            throw UsageError("no control \"" + e.control + "\" in the last frame (there: " + known + ")");
        }
        return 0.5 * (it->second.first + it->second.second);
    }
    if (e.region == "window") return p;
    if (e.region == "tf2d" || e.region == "tf1d") {
        const DomainCanvas& c = e.region == "tf2d" ? model->editor.canvas2D : model->editor.canvas1D;
        if (!c.valid())
            throw UsageError("the " + e.region + " editor is not shown");  // replay() names the event
        return c.pixelAt(p.x, p.y);
    }
    if (const std::optional<SliceAxis> axis = parseSliceAxis(e.region)) {
        const SliceViewState& v = mpr.views[int(*axis)];
        if (viewLayout != ViewLayout::ThreeSlices || v.image.empty())
            throw UsageError("the " + e.region + " view is not shown (layout three-slices shows it)");
        return v.imageMin + (p + 0.5) * v.imageScale;
    }
    if (e.region == "3d") {
        const glm::dvec2 scale = (viewMax - viewMin) / glm::dvec2(glm::max(viewSize, glm::ivec2(1)));
        return viewMin + (p + 0.5) * scale;
    }
    // slice: image pixels to window pixels
    const glm::dvec2 scale = (slice.imageMax - slice.imageMin) /
                             glm::dvec2(std::max(slice.image.width, 1), std::max(slice.image.height, 1));
    return slice.imageMin + (p + 0.5) * scale;
}

void Viewer::Impl::play(const ReplayEvent& e) {
    auto button = [&](bool down) {
        input.down[e.button] = down;
        step();
    };
    switch (e.kind) {
        case ReplayEvent::Kind::MouseMove: input.mouse = toWindow(e, e.at); step(); break;
        case ReplayEvent::Kind::MouseDown: input.mouse = toWindow(e, e.at); button(true); break;
        case ReplayEvent::Kind::MouseUp: input.mouse = toWindow(e, e.at); button(false); break;
        case ReplayEvent::Kind::Click:
            input.mouse = toWindow(e, e.at);
            step();  // hover first, as a real pointer would
            button(true);
            button(false);
            break;
        case ReplayEvent::Kind::Drag: {
            // Both ends are mapped before the drag starts: the layout the script aimed at.
            const glm::dvec2 from = toWindow(e, e.at), to = toWindow(e, e.to);
            input.mouse = from;
            step();
            button(true);
            for (int i = 1; i <= e.steps; ++i) {
                input.mouse = from + (to - from) * (double(i) / e.steps);
                step();
            }
            button(false);
            break;
        }
        case ReplayEvent::Kind::Scroll:
            input.mouse = toWindow(e, e.at);
            step();
            input.wheel = e.scroll;
            step();
            break;
        case ReplayEvent::Kind::Key:
            input.key = e.key;
            input.shift = e.shift;
            input.ctrl = e.ctrl;
            step();
            input.key = 0;
            input.shift = input.ctrl = false;
            step();
            break;
        case ReplayEvent::Kind::Type:
            input.text = e.text;
            step();
            break;
        case ReplayEvent::Kind::Action:
            command(e.action, e.arguments);
            step();
            break;
        case ReplayEvent::Kind::Settle: settle(); break;
        case ReplayEvent::Kind::HoldRenders: scheduler.holdRenders(true); break;
        case ReplayEvent::Kind::ReleaseRenders:
            scheduler.holdRenders(false);
            step();
            break;
    }
}

void Viewer::Impl::settle() {
    // A bounded number of frames: ImGui settles in two, a refine takes one, an error job ends on its own (the
    // wait is the script's, not the window's: a person's window keeps drawing while the worker computes).
    settling = true;
    scheduler.holdRenders(false);
    if (load) load->result.wait();
    for (int i = 0; i < 1000 && (busy() || i < 2); ++i) {
        scheduler.waitForErrorJob();
        frame();
    }
    settling = false;
}

// ---- panels -------------------------------------------------------------------------------------------------------

namespace {
constexpr ImGuiWindowFlags kPanel = ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse |
                                    ImGuiWindowFlags_NoBringToFrontOnFocus | ImGuiWindowFlags_NoSavedSettings;
void placeNext(const ImVec2& pos, const ImVec2& size) {
    ImGui::SetNextWindowPos(pos);
    ImGui::SetNextWindowSize(size);
}
// A panel without Tab stops: ImGui's Tab would otherwise also focus the next field and put a slider into text entry,
// so that the next key ("1": axial) typed a number into it. Tab is the viewer's own key (next renderer).
void beginPanel(const char* name, ImGuiWindowFlags flags) {
    ImGui::Begin(name, nullptr, flags);
    ImGui::PushAllowKeyboardFocus(false);
}
void endPanel() {
    ImGui::PopAllowKeyboardFocus();
    ImGui::End();
}
}  // namespace

void Viewer::Impl::drawLoading() {
    const ImVec2 display = ImGui::GetIO().DisplaySize;
    placeNext(ImVec2(display.x * 0.25f, display.y * 0.4f), ImVec2(display.x * 0.5f, 0.0f));
    ImGui::Begin("Loading", nullptr, kPanel | ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoTitleBar);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - load->start).count();
    ImGui::Text("Loading %s (%.1f s)%s", config.session.volumePath.string().c_str(), seconds,
                load->fraction.load() >= 1.0 ? ": histograms" : "");
    ImGui::ProgressBar(float(load->fraction.load()), ImVec2(display.x * 0.5f - 20.0f, 0.0f));
    ImGui::End();
}

void Viewer::Impl::drawMenuAndStatus() {
    if (!ImGui::BeginMainMenuBar()) return;
    if (ImGui::BeginMenu("File")) {
        if (ImGui::MenuItem("Open...")) tryCommand("browse", {{"field", "volume"}});
        ImGui::EndMenu();
    }
    if (ImGui::BeginMenu("Presets")) {
        for (const std::string& name : presetNames())
            if (ImGui::MenuItem(name.c_str())) tryCommand("preset", {{"name", name}});
        if (!slicerPresets.empty() && ImGui::BeginMenu("3D Slicer")) {
            for (const Preset& p : slicerPresets)
                if (ImGui::MenuItem(p.transferFunction.name.c_str())) model->applyPreset(p);
            ImGui::EndMenu();
        }
        ImGui::EndMenu();
    }
    if (ImGui::BeginMenu("View")) {
        if (ImGui::MenuItem("3D + one slice", "L", viewLayout == ViewLayout::OneSlice))
            tryCommand("layout", {{"name", "one-slice"}});
        if (ImGui::MenuItem("3D + three slices", "L", viewLayout == ViewLayout::ThreeSlices))
            tryCommand("layout", {{"name", "three-slices"}});
        ImGui::EndMenu();
    }
    if (ImGui::BeginMenu("Renderer")) {
        for (const std::string& name : rendererNames())
            if (ImGui::MenuItem(name.c_str(), nullptr, name == model->rendererName))
                tryCommand("renderer", {{"name", name}});
        ImGui::EndMenu();
    }
    ImGui::Separator();
    if (model && load) {  // open: the new volume's read, while the old one stays shown
        ImGui::ProgressBar(float(load->fraction.load()), ImVec2(120.0f, 0.0f));
        ImGui::Separator();
    }
    // A message stays kMessageSeconds after it last changed, then goes (replays keep it: they read it back).
    const double now = nowSeconds();
    if (message != shownMessage) {
        shownMessage = message;
        messageSince = now;
    } else if (!replaying && !message.empty() && now - messageSince > kMessageSeconds) {
        message.clear();
        shownMessage.clear();
    }
    ImGui::TextUnformatted(message.c_str());
    ImGui::EndMainMenuBar();
}

bool Viewer::Impl::draw3DPanel(const ImVec2& pos, const ImVec2& size, bool resizable) {
    placeNext(pos, size);
    bool interacting = false;
    Camera& camera = model->camera;
    const std::string& rendererName = model->rendererName;
    beginPanel("3D view", resizable ? kPanel & ~ImGuiWindowFlags_NoResize : kPanel);
    // A resize (ImGui applies it within Begin) becomes the layout of the next frames. ImGui floors a size it is given,
    // so only a change of more than a pixel is a person's.
    if (const ImVec2 now = ImGui::GetWindowSize();
        resizable && (std::fabs(now.x - size.x) > 1.5f || std::fabs(now.y - size.y) > 1.5f)) {
        const float left = size.x / layout.viewFraction, height = ImGui::GetIO().DisplaySize.y;
        layout.viewFraction = std::clamp(now.x / left, 0.2f, 0.85f);
        layout.topFraction = std::clamp((pos.y + now.y) / std::max(height, 1.0f), 0.3f, 0.9f);
    }
    controlsDrawn["3D view panel"] = {{pos.x, pos.y}, {pos.x + size.x, pos.y + size.y}};
    // Status line: the renderer that drew what is shown, its frame time, its quality level (a preview: draft at its
    // resolution) with that level's error from the quality table, and a renderer being made or a render in flight.
    const double shownMs = scheduler.lastFrameMs();
    const std::string& drawn = scheduler.shownRenderer().empty() ? rendererName : scheduler.shownRenderer();
    std::string notes;
    if (const std::string making = scheduler.making(); !making.empty()) {
        char text[96];
        std::snprintf(text, sizeof text, "  (preparing %s: %.1f s)", making.c_str(), scheduler.renderSeconds());
        notes = text;
    } else if (scheduler.rendering()) {
        notes = "  (rendering...)";
    }
    if (const int level = scheduler.shownReducedResolution(); level > 0)  // the bricks did not fit --gpu-memory
        notes += "  reduced resolution (bricks down to 1/" + std::to_string(1 << level) + " per axis)";
    const QualityLevel shownLevel = scheduler.previewShown() ? QualityLevel::Draft : model->quality;
    std::string level(qualityLevelName(shownLevel));
    if (scheduler.previewShown() && scheduler.shownDownscale() > 1)
        level += " at 1/" + std::to_string(scheduler.shownDownscale()) + " resolution";
    if (const std::optional<double> rmse = typicalRmse(drawn, shownLevel)) {
        char text[48];
        std::snprintf(text, sizeof text, ", RMSE ~%.2g", *rmse);
        level += text;
    }
    if (scheduler.previewShown()) level += " (refines when the mouse rests)";
    if (scheduler.previewShown() || scheduler.refinedRevision() > 0)
        ImGui::Text("%s  %.0f ms  %s%s", drawn.c_str(), shownMs, level.c_str(), notes.c_str());
    else
        ImGui::Text("%s%s", rendererName.c_str(), notes.empty() ? "  (rendering...)" : notes.c_str());
    ImVec2 avail = ImGui::GetContentRegionAvail();
    const glm::ivec2 wanted(std::max(int(avail.x), 8), std::max(int(avail.y), 8));
    if (wanted != viewSize) {
        viewSize = wanted;
        scheduler.invalidate();
    }
    const ImVec2 origin = ImGui::GetCursorScreenPos();
    ImGui::GetWindowDrawList()->AddImage(textureId(volumeTexture), origin,
                                         ImVec2(origin.x + viewSize.x, origin.y + viewSize.y));
    // The overlays' items before the view's own: ImGui gives the pointer to the first item under it.
    interacting |= drawViewOverlays(origin);
    ImGui::SetCursorScreenPos(origin);
    ImGui::InvisibleButton("##view", ImVec2(float(viewSize.x), float(viewSize.y)),
                           ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight |
                               ImGuiButtonFlags_MouseButtonMiddle);
    viewMin = {origin.x, origin.y};
    viewMax = {origin.x + viewSize.x, origin.y + viewSize.y};
    ImGuiIO& io = ImGui::GetIO();
    glm::dvec2 delta(io.MouseDelta.x, io.MouseDelta.y);
    // The frame a drag passes the click slop, it moves by all of its way so far: the camera turns by the drag's
    // whole length, not by what is left after the slop.
    const bool dragging = ImGui::IsItemActive() && (ImGui::IsMouseDragging(ImGuiMouseButton_Left, kClickSlopPixels) ||
                                                    ImGui::IsMouseDragging(ImGuiMouseButton_Middle, 0.0f) ||
                                                    ImGui::IsMouseDragging(ImGuiMouseButton_Right, 0.0f));
    if (dragging && !viewDragging) {
        const int b = ImGui::IsMouseDown(ImGuiMouseButton_Left) ? 0 : ImGui::IsMouseDown(ImGuiMouseButton_Middle) ? 2 : 1;
        delta = {io.MousePos.x - io.MouseClickedPos[b].x, io.MousePos.y - io.MouseClickedPos[b].y};
    }
    viewDragging = dragging;
    if (ImGui::IsItemActive() && (delta.x != 0 || delta.y != 0)) {
        const double mmPerPixel = camera.projection == Projection::Orthographic
                                      ? camera.orthoHeight / camera.zoom / viewSize.y
                                      : 2.0 * camera.distance * std::tan(glm::radians(0.5 * camera.fieldOfViewDegrees)) /
                                            camera.zoom / viewSize.y;
        if (ImGui::IsMouseDragging(ImGuiMouseButton_Left, kClickSlopPixels) && !io.KeyShift) {
            // Orbit: the volume turns with the mouse, as if held (0.4 degrees per pixel).
            camera.azimuthDegrees -= 0.4 * delta.x;
            camera.elevationDegrees = std::clamp(camera.elevationDegrees + 0.4 * delta.y, -89.0, 89.0);
            interacting = true;
        } else if (ImGui::IsMouseDragging(ImGuiMouseButton_Middle, 0.0f) ||
                   (io.KeyShift && ImGui::IsMouseDragging(ImGuiMouseButton_Left, kClickSlopPixels))) {
            const glm::dmat4 worldFromView = camera.worldFromView();
            const glm::dvec3 right(worldFromView[0]), up(worldFromView[1]);
            camera.target -= (right * delta.x - up * delta.y) * mmPerPixel;
            interacting = true;
        } else if (ImGui::IsMouseDragging(ImGuiMouseButton_Right, 0.0f)) {
            camera.zoom = std::clamp(camera.zoom * std::exp(-0.01 * delta.y), 0.05, 50.0);
            interacting = true;
        }
    }
    if (ImGui::IsItemHovered() && io.MouseWheel != 0) {
        camera.zoom = std::clamp(camera.zoom * std::pow(1.1, io.MouseWheel), 0.05, 50.0);
        interacting = true;
    }
    if (interacting) scheduler.invalidate();
    if (ImGui::IsItemDeactivated() && ImGui::IsMouseReleased(ImGuiMouseButton_Left) &&
        io.MouseDragMaxDistanceSqr[0] < kClickSlopPixels * kClickSlopPixels) {
        // Along the ray through the clicked pixel (centres at +0.5) to where it turns opaque, as the reference sees it.
        const RayProbe ray =
            probeRay(model->scene, camera, viewSettings(), io.MousePos.x - origin.x - 0.5, io.MousePos.y - origin.y - 0.5);
        if (const ProbeSample* p = ray.surface()) setProbe(*p);
        else message = ray.hitVolume ? "nothing visible along that ray" : "the ray misses the volume";
    }
    endPanel();
    return interacting;
}


bool Viewer::Impl::drawSliceView(const ImVec2& pos, const ImVec2& size) {
    placeNext(pos, size);
    beginPanel("Slice", kPanel);
    const SlicePanelResult r = drawSlicePanel(slice, volume(), textureId(sliceTexture));
    if (r.probe) setProbe(probePoint(model->scene, *r.probe));
    endPanel();
    return r.interacting;
}

void Viewer::Impl::drawMprViews(const ImVec2& pos, const ImVec2& size) {
    static const char* names[3] = {"Axial", "Coronal", "Sagittal"};
    const float width = std::floor(size.x / 3.0f);
    for (int a = 0; a < 3; ++a) {
        SliceViewState& v = mpr.views[a];
        placeNext(ImVec2(pos.x + a * width, pos.y), ImVec2(a == 2 ? size.x - 2 * width : width, size.y));
        beginPanel(names[a], kPanel | ImGuiWindowFlags_NoTitleBar);
        const MprViewResult r = drawMprView(v, mpr.crosshair, textureId(mprTextures[a]));
        if (r.clicked) setProbe(probePoint(model->scene, *r.crosshair));  // probes, and moves every view there
        else if (r.crosshair) setCrosshair(mpr, *r.crosshair);
        endPanel();
    }
}

void Viewer::Impl::updateSliceImages() {
    const auto upload = [](const SliceViewState& s, gl::Texture& texture, std::uint64_t& uploaded) {
        if (s.revision == uploaded) return;
        const auto bytes = toRgba8(s.image);
        gl::uploadDisplayTexture(texture, s.image.width, s.image.height, GL_RGBA, bytes.data());
        uploaded = s.revision;
    };
    updateSliceImage(slice, volume());
    upload(slice, sliceTexture, uploadedSliceRevision);
    if (viewLayout != ViewLayout::ThreeSlices) return;
    // The MPR views window as the slice view does (its presets and its drag).
    for (int a = 0; a < 3; ++a) {
        SliceViewState& v = mpr.views[a];
        if (v.windowLevel.window != slice.windowLevel.window || v.windowLevel.level != slice.windowLevel.level) {
            v.windowLevel = slice.windowLevel;
            v.dirty = true;
        }
        updateSliceImage(v, volume());
        upload(v, mprTextures[a], uploadedMprRevision[a]);
    }
}

bool Viewer::Impl::slicesDirty() const {
    if (slice.dirty) return true;
    return viewLayout == ViewLayout::ThreeSlices &&
           std::any_of(mpr.views.begin(), mpr.views.end(), [](const SliceViewState& v) { return v.dirty; });
}

bool Viewer::Impl::drawEditor(const ImVec2& pos, const ImVec2& size) {
    placeNext(pos, size);
    // Always a scrollbar: the canvases keep their width when the selection's properties make the panel overflow.
    beginPanel("Transfer function", (kPanel & ~ImGuiWindowFlags_NoResize) | ImGuiWindowFlags_AlwaysVerticalScrollbar);
    if (const float now = ImGui::GetWindowSize().x; std::fabs(now - size.x) > 1.5f) layout.editorWidth = now;  // as above
    const std::string& tfName = model->scene.transferFunction().name;
    ImGui::TextWrapped("%s", tfName.empty() ? "(unnamed)" : tfName.c_str());
    // The editor edits a copy of the scene's TF for this frame and hands it back only when it changed, so the
    // table is rasterised (and the renderers re-upload it) only then.
    TransferFunction tf = model->scene.transferFunction();
    const TfEditorResult r = drawTransferFunctionEditor(tf, model->editor, volume().range(), editorStats());
    if (r.changed) model->setTransferFunction(std::move(tf), r.interacting);
    if (!r.message.empty()) message = r.message;
    controlsDrawn.insert(model->editor.controls.begin(), model->editor.controls.end());
    ImGui::BeginDisabled(model->undoSteps() == 0);
    if (ImGui::Button("undo")) tryCommand("undo", nlohmann::json::object());
    ImGui::EndDisabled();
    noteControl("undo");
    ImGui::SameLine();
    ImGui::BeginDisabled(model->redoSteps() == 0);
    if (ImGui::Button("redo")) tryCommand("redo", nlohmann::json::object());
    ImGui::EndDisabled();
    noteControl("redo");
    ImGui::SameLine();
    ImGui::TextDisabled("Ctrl+Z, Ctrl+Y");

    ImGui::Separator();
    if (probe) {
        for (const std::string& line : probeReadout(*probe, model->editor.valueUnit))
            ImGui::TextWrapped("%s", line.c_str());
        if (ImGui::Button("place widget here")) tryCommand("place-widget", nlohmann::json::object());
    } else {
        ImGui::TextDisabled("click in the 3D or slice view to probe");
    }
    if (ImGui::Button("suggest (Kindlmann & Durkin)")) tryCommand("suggest", nlohmann::json::object());
    endPanel();
    return r.interacting;
}

void Viewer::Impl::drawControls(const ImVec2& pos, const ImVec2& size) {
    placeNext(pos, size);
    beginPanel("Scene", kPanel);
    auto guarded = [&](const std::string& name, const nlohmann::json& args) { tryCommand(name, args); };
    // The renderer switch: buttons labelled by name only, in columns of one width (a label that grew with its frame
    // time moved the buttons after it under the pointer), wrapped into rows; each one's last refined frame time is
    // its tooltip (the shown one's is in the 3D view's status line).
    {
        const auto names = rendererNames();
        float column = 0.0f;
        for (const std::string& name : names)
            column = std::max(column, ImGui::GetFrameHeight() + ImGui::GetStyle().ItemInnerSpacing.x +
                                          ImGui::CalcTextSize(name.c_str()).x);
        column += ImGui::GetStyle().ItemSpacing.x;
        const float left = ImGui::GetCursorPosX();
        const int perRow = std::max(1, int(ImGui::GetContentRegionAvail().x / column));
        for (std::size_t i = 0; i < names.size(); ++i) {
            const std::string& name = names[i];
            if (i % perRow != 0) ImGui::SameLine(left + float(i % perRow) * column);
            ImGui::BeginDisabled(scheduler.unavailable(name));
            if (ImGui::RadioButton(name.c_str(), name == model->rendererName)) guarded("renderer", {{"name", name}});
            ImGui::EndDisabled();
            noteControl("renderer " + name);
            if (ImGui::IsItemHovered(ImGuiHoveredFlags_AllowWhenDisabled)) {
                if (scheduler.unavailable(name)) ImGui::SetTooltip("%s: could not be made here", name.c_str());
                else if (auto it = scheduler.frameMs().find(name); it != scheduler.frameMs().end())
                    ImGui::SetTooltip("%s: last refined frame %.0f ms", name.c_str(), it->second);
            }
        }
    }
    // The view's own controls before the renderer's knobs, which grow with the options table and may scroll.
    if (ImGui::Checkbox("marker", &orientationMarker)) scheduler.invalidate();
    noteControl("marker");
    ImGui::SameLine();
    if (ImGui::Button("reset camera")) guarded("reset-camera", nlohmann::json::object());
    noteControl("reset camera");
    renderOptionControls();
    {  // The clip plane (clip_plane_widget.h), through the slice view's crosshair or the volume's centre.
        const VolumeGeometry& g = volume().geometry();
        const glm::dvec3 centre(g.worldFromIndex() * glm::dvec4(0.5 * glm::dvec3(g.dims - 1), 1.0));
        const glm::dvec3 view = glm::dmat3(model->camera.worldFromView()) * glm::dvec3(0.0, 0.0, -1.0);
        followScenePlanes(clipWidget, model->scene.clipPlanes);
        const ClipPlaneEdit clip = drawClipPlaneWidget(clipWidget, centre, slice.marker, view,
                                                       0.5 * glm::length(glm::dvec3(g.dims) * g.spacing),
                                                       [this](const std::string& n) { noteControl(n); });
        if (clip.changed) {
            if (replaceWidgetPlane(model->scene.clipPlanes, clipWidget.own, clip.plane)) scheduler.invalidate();
            else message = "at most " + std::to_string(kMaxClipPlanes) + " clip planes: the scene has them all";
        }
    }

    const ErrorReadout e = scheduler.errorReadout();
    bool track = e.tracking;
    if (ImGui::Checkbox("error vs reference", &track)) guarded("compute-error", {{"track", track}});
    ImGui::SameLine();
    if (e.difference) {
        const bool current = e.viewRevision == scheduler.refinedRevision();
        const char* format = "%s vs reference: RMSE %.5f  PSNR %.1f dB  SSIM %.4f  max %.4f%s";
        const char* note = current ? "" : e.computing ? "  (an earlier view; computing)" : "  (an earlier view)";
        if (current) ImGui::Text(format, e.renderer.c_str(), e.difference->rmse, e.difference->psnr, e.difference->ssim,
                                 e.difference->maxAbs, note);
        else ImGui::TextDisabled(format, e.renderer.c_str(), e.difference->rmse, e.difference->psnr, e.difference->ssim,
                                 e.difference->maxAbs, note);
    } else {
        ImGui::TextDisabled(e.computing ? "(computing on a worker...)" : "(computed in the background on request)");
    }

    // A path field, its file browser ("...", named "browse FIELD") and the commands that take it.
    auto pathRow = [&](const char* id, std::string& path, const char* key,
                       std::initializer_list<std::pair<const char*, const char*>> buttons) {
        ImGui::SetNextItemWidth(260);
        ImGui::InputText(id, &path);
        ImGui::SameLine();
        const std::string field = id + 2;  // "##tf" -> "tf"
        if (ImGui::Button(("...##browse" + field).c_str())) guarded("browse", {{"field", field}});
        noteControl("browse " + field);
        for (const auto& [label, commandName] : buttons) {
            ImGui::SameLine();
            if (ImGui::Button(label)) guarded(commandName, {{key, path}});
            noteControl(label);
        }
    };
    pathRow("##tf", tfPath, "path", {{"load TF", "load-tf"}, {"save TF", "save-tf"}});
    pathRow("##session", sessionPath, "path", {{"load session", "load-session"}, {"save session", "save-session"}});
    pathRow("##screenshot", screenshotPath, "path", {{"screenshot (.png/.exr)", "screenshot"}});
    pathRow("##slicer", slicerPath, "file", {{"import Slicer presets.xml", "import-slicer"}});
    if (fileDialog.draw([this](const std::string& n) { noteControl(n); })) {
        message = "picked " + *browsedField;
        if (browsedField == &openPath) tryCommand("open", {{"path", openPath}});
    }
    ImGui::SetNextItemWidth(260);
    ImGui::InputText("##turn", &turntableFolder);
    ImGui::SameLine();
    ImGui::SetNextItemWidth(80);
    ImGui::InputInt("frames", &turntableFrames);
    ImGui::SameLine();
    if (turntable) {
        const Turntable& t = *turntable;
        char progress[64];
        std::snprintf(progress, sizeof progress, "frame %d of %d", t.written + 1, t.frames);
        ImGui::ProgressBar(float(t.written) / float(t.frames), ImVec2(160.0f, 0.0f), progress);
        ImGui::SameLine();
        if (ImGui::Button("cancel")) guarded("cancel-turntable", nlohmann::json::object());
        noteControl("cancel turntable");
    } else {
        if (ImGui::Button("turntable")) guarded("turntable", {{"frames", turntableFrames}, {"folder", turntableFolder}});
        noteControl("turntable");
    }
    endPanel();
}

// One control per render option the shown renderer takes, made from the option table (render/render_options.h);
// each edit goes through set-option, as a replay's would.
void Viewer::Impl::renderOptionControls() {
    constexpr float kOptionFieldWidth = 90.0f;  // pixels: a number like 0.125 or a name like lanczos3
    std::string shown = model->rendererName;
    if (const Renderer* r = scheduler.made(model->rendererName)) shown = std::string(r->name());
    const RenderConfig current = model->renderConfig();
    bool first = true;
    for (const RenderOption& o : renderOptions()) {
        // Shadows sit beside the light sphere in the 3D view (drawViewOverlays).
        // Clip planes have their own control (clip_plane_widget.h).
        if (o.experimental || o.type == OptionType::Size || o.type == OptionType::Planes || !o.appliesTo(shown) ||
            o.name == "shadows")
            continue;
        // Flow the controls into rows: on the row of the last one when this one fits after it.
        const ImGuiStyle& style = ImGui::GetStyle();
        const float label = ImGui::CalcTextSize(o.name.c_str()).x + style.ItemInnerSpacing.x;
        const float width = (o.type == OptionType::Flag ? ImGui::GetFrameHeight() : kOptionFieldWidth) + label;
        const float rowEnd = ImGui::GetWindowPos().x + ImGui::GetWindowContentRegionMax().x;
        if (!first && ImGui::GetItemRectMax().x + style.ItemSpacing.x + width <= rowEnd) ImGui::SameLine();
        first = false;
        const OptionValue value = o.get(current);
        std::optional<nlohmann::json> edited;
        if (o.type == OptionType::Flag) {
            bool on = std::get<bool>(value);
            if (ImGui::Checkbox(o.name.c_str(), &on)) edited = on;
        } else if (o.type == OptionType::Choice) {
            const std::string& now = std::get<std::string>(value);
            ImGui::SetNextItemWidth(kOptionFieldWidth);
            if (ImGui::BeginCombo(o.name.c_str(), now.c_str())) {
                for (const std::string& c : o.choices)
                    if (ImGui::Selectable(c.c_str(), c == now)) edited = c;
                ImGui::EndCombo();
            }
        } else {
            // A drag between the table's ends (an open end nudged inward), logarithmic where both are positive.
            double v = o.type == OptionType::Real ? std::get<double>(value) : double(std::get<std::int64_t>(value));
            double lo = o.minOpen ? std::max(o.min, 1e-4 * o.max) : o.min, hi = o.maxOpen ? o.max * (1 - 1e-6) : o.max;
            hi = std::min(hi, 1e9);
            const ImGuiSliderFlags flags = ImGuiSliderFlags_AlwaysClamp | (lo > 0 ? ImGuiSliderFlags_Logarithmic : 0);
            ImGui::SetNextItemWidth(kOptionFieldWidth);
            if (ImGui::DragScalar(o.name.c_str(), ImGuiDataType_Double, &v, float(std::max(std::fabs(v), 1.0) * 0.005),
                                  &lo, &hi, o.type == OptionType::Real ? "%.4g" : "%.0f", flags))
                edited = o.type == OptionType::Real ? nlohmann::json(v) : nlohmann::json(std::llround(v));
        }
        if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s. %s", o.help.c_str(), describeOption(o).c_str());
        if (edited) tryCommand("set-option", {{"name", o.name}, {"value", *edited}});
    }
}


Image Viewer::Impl::windowImage() const {
    const Impl& m = *this;
    m.window->makeCurrent();
    const int width = m.frameTarget.width(), height = m.frameTarget.height();
    Image image(width, height);
    if (!m.frameTarget) return image;
    const std::vector<std::uint8_t> bytes = m.frameTarget.readBytes(0);
    for (int y = 0; y < height; ++y)  // GL's row 0 is the bottom
        for (int x = 0; x < width; ++x) {
            const unsigned char* p = &bytes[(std::size_t(height - 1 - y) * width + x) * 4];
            image.at(x, y) = glm::dvec4(p[0], p[1], p[2], 255.0) / 255.0;
        }
    return image;
}

// ---- Viewer ---------------------------------------------------------------------------------------------------------

Viewer::Viewer(ViewerConfig config) : impl_(std::make_unique<Impl>(std::move(config))) {
    try {
        impl_->open();
    } catch (...) {
        impl_->close();
        throw;
    }
}

Viewer::~Viewer() { impl_->close(); }

void Viewer::run() {
    Impl& m = *impl_;
    m.replaying = false;
    int extraFrames = 2;
    while (!glfwWindowShouldClose(m.window->window()) && !m.quit) {
        m.frame();
        if (m.config.onFrame) {
            FrameReport report;
            report.seconds = nowSeconds();
            report.mouse = m.lastMotion;
            glfwGetWindowPos(m.window->window(), &report.windowPos.x, &report.windowPos.y);
            report.renderingRefined = m.scheduler.renderingRefined();
            report.imageShown = m.scheduler.previewShown() || m.scheduler.refinedRevision() > 0;
            report.renderer = m.model ? m.model->rendererName : m.config.session.renderer;
            if (!m.config.onFrame(report)) break;
        }
        // ImGui settles hover and focus in the frame after an event; after that the loop sleeps until the next
        // event, or until a coarse view is due to be refined.
        if (extraFrames > 0) {
            --extraFrames;
            continue;
        }
        // A load or a render in flight wakes the loop when it moves on (their wake hooks); input wakes it sooner.
        if (m.load || m.scheduler.rendering()) glfwWaitEventsTimeout(kRefineDelaySeconds);
        else if (m.scheduler.dirty() || m.slicesDirty()) continue;
        else if (!m.scheduler.refined()) glfwWaitEventsTimeout(kRefineDelaySeconds);
        else glfwWaitEvents();
        extraFrames = 2;
    }
}

void Viewer::replay(const std::vector<ReplayEvent>& events) {
    Impl& m = *impl_;
    m.replaying = true;
    m.settle();  // the first frame lays the panels out: regions exist before events aim at them
    for (const ReplayEvent& e : events) {
        try {
            m.play(e);
        } catch (const UsageError& x) {
            throw UsageError("replay event " + std::to_string(e.number) + ": " + x.what());
        }
        if (m.quit) break;
    }
    m.settle();
    if (m.config.session.render.options.verbose) {
        // What the replay leaves held, once the renderers it released are gone (their thread's tasks done): issue 31
        // measures the memory after trying every renderer so.
        m.scheduler.onRenderThread([] {});
        std::ifstream status("/proc/self/status");
        std::string line, rss = "VmRSS: ?", peak = "VmHWM: ?";
        while (std::getline(status, line)) {
            if (line.rfind("VmRSS:", 0) == 0) rss = line;
            if (line.rfind("VmHWM:", 0) == 0) peak = line;
        }
        const auto squeeze = [](std::string s) {
            s.erase(std::unique(s.begin(), s.end(), [](char a, char b) { return std::isspace(a) && std::isspace(b); }), s.end());
            std::replace(s.begin(), s.end(), '\t', ' ');
            return s;
        };
        std::fprintf(stderr, "volscope: view: after the replay: %s (peak %s)\n", squeeze(rss).c_str(), squeeze(peak).c_str());
    }
}

void Viewer::settle() {
    impl_->replaying = true;
    impl_->settle();
}

Image Viewer::windowImage() const { return impl_->windowImage(); }
const Image& Viewer::volumeImage() const { return impl_->scheduler.refinedImage(); }
const Scene& Viewer::scene() const { return impl_->model->scene; }
const Camera& Viewer::camera() const { return impl_->model->camera; }
const std::optional<ProbeSample>& Viewer::probe() const { return impl_->probe; }
const TfEditorState& Viewer::editorState() const { return impl_->model->editor; }
const SliceViewState& Viewer::sliceView() const { return impl_->slice; }
ViewLayout Viewer::layout() const { return impl_->viewLayout; }
const MprViews& Viewer::mprViews() const { return impl_->mpr; }
std::string Viewer::rendererName() const { return impl_->model->rendererName; }
std::vector<ViewRender> Viewer::renderLog() const { return impl_->scheduler.renderLog(); }
std::uint64_t Viewer::viewRevision() const { return impl_->scheduler.refinedRevision(); }
ErrorReadout Viewer::errorReadout() const { return impl_->scheduler.errorReadout(); }
bool Viewer::orientationMarker() const { return impl_->orientationMarker; }
std::uint64_t Viewer::cancelledRenders() const { return impl_->scheduler.cancelledRenders(); }
bool Viewer::turntableRunning() const { return impl_->turntable != nullptr; }
const std::string& Viewer::message() const { return impl_->message; }
bool Viewer::helpShown() const { return impl_->showHelp; }
std::vector<std::string> Viewer::helpLines() const { return impl_->helpText(); }
bool Viewer::cropShown() const { return impl_->showCrop; }
std::optional<std::pair<glm::dvec2, glm::dvec2>> Viewer::controlRect(const std::string& name) const {
    auto it = impl_->controls.find(name);
    if (it == impl_->controls.end()) return std::nullopt;
    return it->second;
}
void Viewer::command(const std::string& name, const nlohmann::json& arguments) { impl_->command(name, arguments); }

}  // namespace volscope::app