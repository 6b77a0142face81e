#!/usr/bin/python3
"""The VTK 9.1 peer of `volscope bench --peers`: vtkGPUVolumeRayCastMapper on the scene src/bench/bench_peers.cpp wrote.

    xvfb-run -a -s "-screen 0 1280x1024x24" /usr/bin/python3 bench/vtk_peer.py DIR [FRAMES [PNG]]
        [--mapper gpu|fixedpoint] [--json OUT.json]

--mapper fixedpoint renders with vtkFixedPointVolumeRayCastMapper (VTK's multi-threaded CPU ray caster) instead;
--json writes the timings for `volscope bench`, which measures the PNG against its reference itself.
`volscope bench --scaling` reads the volume from its raw NRRD instead (--volume FILE --header-bytes N), has no
reference image, and with --latency also times the read, the first frame, a TF edit (--tf-shift: every colour and
opacity point moved by that many HU) and a camera move (--azimuth degrees).

Renders the CT with the same transfer function (colour, scalar opacity, gradient opacity), the same scalar-opacity
unit distance, sample distance, shading coefficients, headlight, orthographic camera and image size; times FRAMES
renders after a warm-up one (each Render() followed by glFinish through a pixel readback, as the ray-marcher's frame
ends in its readback), then measures the last image against the reference renderer's. Debian's VTK has only the X
render window, hence xvfb-run; its framebuffer is 8-bit RGB, so the comparison has a floor of ~1/(255 sqrt(12)) RMSE
from quantisation alone. No numpy: plain Python over the pixel arrays.
"""
import argparse
import array
import json
import math
import os
import time

import vtk


def read_scene(path):
    scene = {}
    with open(path) as f:
        for line in f:
            key, *values = line.split()
            scene[key] = [float(v) for v in values]
    return scene


def compare(grab, path, width, height):
    """RMSE and largest difference of the grabbed image against the float32 RGB reference (row 0 at the top)."""
    pixels = grab.GetOutput().GetPointData().GetScalars()
    reference = array.array("f")
    with open(path, "rb") as f:
        reference.frombytes(f.read())
    squared, worst = 0.0, 0.0
    for y in range(height):
        row = height - 1 - y  # VTK's row 0 is the bottom
        for x in range(width):
            p = row * width + x
            r = (y * width + x) * 3
            for ch in range(3):
                d = pixels.GetValue(p * 3 + ch) / 255.0 - reference[r + ch]
                squared += d * d
                worst = max(worst, abs(d))
    return math.sqrt(squared / (width * height * 3)), worst


def main():
    parser = argparse.ArgumentParser(description="VTK 9.1 on the scene volscope exported")
    parser.add_argument("directory")
    parser.add_argument("frames", nargs="?", type=int, default=3)
    parser.add_argument("png", nargs="?")
    parser.add_argument("--mapper", choices=["gpu", "fixedpoint"], default="gpu")
    parser.add_argument("--json")
    parser.add_argument("--volume", help="read the int16 voxels from this file instead of DIR/volume.raw")
    parser.add_argument("--header-bytes", type=int, default=0, help="bytes before the voxels in --volume")
    parser.add_argument("--latency", action="store_true", help="also time read, first frame, TF edit, camera move")
    parser.add_argument("--tf-shift", type=float, default=20.0)
    parser.add_argument("--azimuth", type=float, default=5.0)
    args = parser.parse_args()
    directory = args.directory
    frames = args.frames
    s = read_scene(directory + "/scene.txt")
    dims = [int(v) for v in s["dims"]]
    width, height = (int(v) for v in s["size"])
    direction = s["direction"]  # columns: world directions of the i, j, k axes

    reader = vtk.vtkImageReader2()
    reader.SetFileName(args.volume or directory + "/volume.raw")
    reader.SetHeaderSize(args.header_bytes)
    reader.SetDataScalarTypeToShort()
    reader.SetDataByteOrderToLittleEndian()
    reader.SetFileDimensionality(3)
    reader.FileLowerLeftOn()  # x fastest from voxel (0,0,0): no row flip (the default reads images top-down)
    reader.SetDataExtent(0, dims[0] - 1, 0, dims[1] - 1, 0, dims[2] - 1)
    reader.SetDataSpacing(*s["spacing"])
    reader.SetDataOrigin(0, 0, 0)  # origin and direction go into the volume's matrix below
    start = time.perf_counter()
    reader.Update()
    read_ms = (time.perf_counter() - start) * 1000.0
    # A reflection in the prop's matrix renders mirrored in VTK 9.1's GPU mapper, so axes whose direction is -e_a
    # (DICOM's LPS stacks often have one) are flipped in the data instead: index j' = n - 1 - j, origin moved to
    # the far end, direction +e_a.
    origin = list(s["origin"])
    source = reader
    for a in range(3):
        column = direction[3 * a:3 * a + 3]
        if column[a] == -1 and all(column[b] == 0 for b in range(3) if b != a):
            flip = vtk.vtkImageFlip()
            flip.SetInputConnection(source.GetOutputPort())
            flip.SetFilteredAxis(a)
            flip.FlipAboutOriginOff()
            source = flip
            origin[a] -= s["spacing"][a] * (dims[a] - 1)
            direction[3 * a + a] = 1
    slope, intercept = s["mapping"]
    if slope != 1 or intercept != 0:  # TF points are in data units
        shift = vtk.vtkImageShiftScale()
        shift.SetInputConnection(source.GetOutputPort())
        shift.SetScale(slope)
        shift.SetShift(intercept / slope)
        shift.SetOutputScalarTypeToFloat()
        source = shift

    color = vtk.vtkColorTransferFunction()
    c = s["color"]
    for i in range(0, len(c), 4):
        color.AddRGBPoint(c[i], c[i + 1], c[i + 2], c[i + 3])
    opacity = vtk.vtkPiecewiseFunction()
    o = s["opacity"]
    for i in range(0, len(o), 2):
        opacity.AddPoint(o[i], o[i + 1])
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(s["unitDistance"][0])
    g = s.get("gradientOpacity", [])
    if g:
        gradient = vtk.vtkPiecewiseFunction()
        for i in range(0, len(g), 2):
            gradient.AddPoint(g[i], g[i + 1])
        prop.SetGradientOpacity(gradient)
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOn()
    ambient, diffuse, specular, power = s["material"]
    prop.SetAmbient(ambient)
    prop.SetDiffuse(diffuse)
    prop.SetSpecular(specular)
    prop.SetSpecularPower(power)

    if args.mapper == "gpu":
        mapper = vtk.vtkGPUVolumeRayCastMapper()
    else:
        mapper = vtk.vtkFixedPointVolumeRayCastMapper()
        mapper.SetImageSampleDistance(1.0)  # one ray per pixel, as volscope casts
        mapper.SetInteractiveSampleDistance(s["stepMm"][0])  # never coarser while "interacting"
    mapper.SetInputConnection(source.GetOutputPort())
    mapper.AutoAdjustSampleDistancesOff()
    mapper.SetSampleDistance(s["stepMm"][0])
    mapper.SetBlendModeToComposite()
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)
    # world = origin + direction * (spacing * index): VTK's image is origin-free and axis-aligned, so the
    # direction cosines and the origin become the prop's user matrix.
    matrix = vtk.vtkMatrix4x4()
    for r in range(3):
        for col in range(3):
            matrix.SetElement(r, col, direction[3 * col + r])
        matrix.SetElement(r, 3, origin[r])
    volume.SetUserMatrix(matrix)

    renderer = vtk.vtkRenderer()
    renderer.SetBackground(0, 0, 0)
    renderer.AddVolume(volume)
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(width, height)
    window.AddRenderer(renderer)
    camera = renderer.GetActiveCamera()
    camera.ParallelProjectionOn()
    camera.SetPosition(*s["eye"])
    camera.SetFocalPoint(*s["target"])
    camera.SetViewUp(*s["up"])
    camera.SetParallelScale(s["parallelScale"][0])
    renderer.ResetCameraClippingRange()  # the default headlight follows the camera, as volscope's does

    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()

    def frame():
        window.Render()
        grab.Modified()
        grab.Update()  # reads the pixels back: the frame is finished

    start = time.perf_counter()
    frame()  # warm-up: upload, shader compilation
    first_ms = (time.perf_counter() - start) * 1000.0
    times = []
    for _ in range(frames):
        start = time.perf_counter()
        frame()
        times.append((time.perf_counter() - start) * 1000.0)
    times.sort()
    median = times[len(times) // 2]

    latency = {}
    if args.latency:
        c, o = s["color"], s["opacity"]
        color.RemoveAllPoints()
        for i in range(0, len(c), 4):
            color.AddRGBPoint(c[i] + args.tf_shift, c[i + 1], c[i + 2], c[i + 3])
        opacity.RemoveAllPoints()
        for i in range(0, len(o), 2):
            opacity.AddPoint(o[i] + args.tf_shift, o[i + 1])
        start = time.perf_counter()
        frame()
        latency["tf_edit_ms"] = (time.perf_counter() - start) * 1000.0
        camera.Azimuth(args.azimuth)
        start = time.perf_counter()
        frame()
        latency["camera_move_ms"] = (time.perf_counter() - start) * 1000.0

    if args.png:  # a PNG of the peer's image, for looking at
        writer = vtk.vtkPNGWriter()
        writer.SetFileName(args.png)
        writer.SetInputConnection(grab.GetOutputPort())
        writer.Write()
    rmse, worst = -1.0, -1.0
    if os.path.exists(directory + "/reference.raw"):
        rmse, worst = compare(grab, directory + "/reference.raw", width, height)
    print("vtk peer: %s, %s %dx%d, step %.4g mm, shading on" %
          (vtk.vtkVersion.GetVTKVersion(), mapper.GetClassName(), width, height, s["stepMm"][0]))
    renderer_line = [l for l in window.ReportCapabilities().splitlines() if "renderer string" in l.lower()][:1]
    gl_renderer = renderer_line[0].strip() if renderer_line else "OpenGL renderer unknown"
    print("vtk peer: %s" % gl_renderer)
    print("vtk peer: frame min %.1f ms, median %.1f ms over %d frames (all: %s)" % (times[0], median, frames,
          ", ".join("%.0f" % t for t in times)))
    print("vtk peer: against the reference: RMSE %.3g, max %.3g" % (rmse, worst))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"vtk": vtk.vtkVersion.GetVTKVersion(), "mapper": mapper.GetClassName(),
                       "gl_renderer": gl_renderer, "frames": frames, "min_ms": times[0], "median_ms": median,
                       "frame_ms": times, "rmse": rmse, "max_abs": worst, "read_ms": read_ms,
                       "first_frame_ms": first_ms, "steady_ms": median, "steady_frames": frames,
                       "preprocess_ms": max(first_ms - median, 0.0), **latency}, f)


if __name__ == "__main__":
    main()
