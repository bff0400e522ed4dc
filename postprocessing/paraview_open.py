"""Open a run in ParaView: particles.pvd or .xdmf (water coloured by speed) and walls (lines); optionally a screenshot.

For ParaView's own Python (paraview.simple), not the venv:
    PATH=/usr/bin:/bin pvbatch  postprocessing/paraview_open.py RUN_DIR [--time T] [--view flume|girder]
                                [--screenshot out.png] [--size 1600 600] [--vmax M_PER_S] [--state run.pvsm]
                                [--xdmf]
    PATH=/usr/bin:/bin pvbatch  postprocessing/paraview_open.py RUN_DIR --count    # water per output, no view
    PATH=/usr/bin:/bin pvpython postprocessing/paraview_open.py RUN_DIR      # interactive window
    paraview --state=run.pvsm                                               # the GUI, after --state
The water is the particles of the water kind (a Threshold on the point array `kind`), drawn as points
coloured by the point array `speed` (Jet, 0 to --vmax or the data's range, colour bar "speed [m/s]");
the walls are the line cells of walls.pvd in black. --time picks the output nearest that time (default:
the first). --view girder centres a 2-D view on the girder (from run.json's geometry description) instead of the
whole flume. --xdmf reads the HDF5 particle files through particles.xdmf and walls.xdmf instead of the VTK
files (the same arrays); that is also what happens when the run has no particles.pvd ([output] vtk = false).
Reads only the run's output files.

Tested with Debian's ParaView 5.11 (pvbatch), which renders through X only: on a headless machine run
it under xvfb-run -a -s "-noreset -screen 0 1280x1024x24" (the tests use an Xvfb -noreset of their own: pvbatch
connects more than once, and a server that resets between the connections drops the later one), or use a
ParaView built with EGL/OSMesa.
"""
import argparse
import os
import sys

import run_geometry

try:
    from paraview import simple as pvs
except ImportError:
    sys.exit("paraview_open.py needs ParaView's Python: run it with pvbatch or pvpython "
             "(e.g. PATH=/usr/bin:/bin pvbatch postprocessing/paraview_open.py RUN_DIR)")


def nearest(values, t):
    return min(values, key=lambda v: abs(v - t)) if values else None


def set_water_threshold(threshold: object, water: int) -> None:
    """kind == water: ParaView >= 5.10 has Lower/UpperThreshold, older versions ThresholdRange."""
    threshold.Scalars = ["POINTS", "kind"]
    try:
        threshold.LowerThreshold = water
        threshold.UpperThreshold = water
        threshold.ThresholdMethod = "Between"
    except AttributeError:
        threshold.ThresholdRange = [water, water]


def girder_window(run_dir: str, margin: float | None = None) -> tuple[float, float, float, float] | None:
    """(cx, cy, half_height, width / height) of a window around the girder, from run.json's geometry
    description; None without a girder. The window of run_geometry.zoom_bounds."""
    bounds = run_geometry.zoom_bounds(run_geometry.of_run(run_dir), margin)
    if bounds is None:
        return None
    x0, x1, y0, y1 = bounds
    return 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (y1 - y0), (x1 - x0) / (y1 - y0)


def open_readers(run_dir, xdmf=False):
    """Readers of particles.pvd and walls.pvd, or of particles.xdmf and walls.xdmf when asked or without a .pvd."""
    if not xdmf and os.path.exists(os.path.join(run_dir, "particles.pvd")):
        particles = pvs.OpenDataFile(os.path.join(run_dir, "particles.pvd"))
        walls = pvs.OpenDataFile(os.path.join(run_dir, "walls.pvd"))
        if particles is None or walls is None:
            raise SystemExit(f"{run_dir}: cannot open particles.pvd / walls.pvd")
        return particles, walls
    paths = [os.path.join(run_dir, name) for name in ("particles.xdmf", "walls.xdmf")]
    missing = [path for path in paths if not os.path.exists(path)]
    if missing:
        raise SystemExit(f"{run_dir}: no {' or '.join(map(os.path.basename, missing))} (and no particles.pvd): "
                         f"`parsph export {run_dir}` writes them from the particle files")
    # the legacy XDMF reader by name: OpenDataFile would pick the Xdmf3 reader, which (ParaView 5.11) cannot read
    # the X_Y geometry and Function items of these files (parsph/xdmf.py)
    return tuple(pvs.XDMFReader(registrationName=os.path.basename(path), FileNames=[path]) for path in paths)


def open_sources(run_dir, xdmf=False):
    """The particle and wall readers (open_readers) and the water (run_geometry's water kind) of the particles;
    their times."""
    particles, walls = open_readers(run_dir, xdmf)
    particles.UpdatePipelineInformation()
    times = list(particles.TimestepValues) if particles.TimestepValues else []
    water = pvs.Threshold(registrationName="water", Input=particles)
    set_water_threshold(water, run_geometry.of_run(run_dir)["kinds"]["water"])
    return particles, water, walls, times


def count_water(run_dir, xdmf=False):
    """[(time, water particles)] for every output: reads and filters only, renders nothing."""
    _, water, _, times = open_sources(run_dir, xdmf)
    counts = []
    for t in times or [0.0]:
        water.UpdatePipeline(t)
        counts.append((t, water.GetDataInformation().GetNumberOfPoints()))
    return counts


def open_run(run_dir, time=None, view_name="flume", vmax=None, point_size=3.0, size=(1800, 400), xdmf=False):
    """Build the pipeline and the view; returns (view, time shown)."""
    particles, water, walls, times = open_sources(run_dir, xdmf)

    view = pvs.GetActiveViewOrCreate("RenderView")
    try:
        view.UseColorPaletteForBackground = 0  # 5.10+: otherwise the palette overrides Background
    except AttributeError:
        pass
    view.Background = [1.0, 1.0, 1.0]
    view.OrientationAxesVisibility = 0
    view.InteractionMode = "2D"

    display = pvs.Show(water, view)
    display.SetRepresentationType("Points")
    display.PointSize = point_size
    display.RenderPointsAsSpheres = 1
    pvs.ColorBy(display, ("POINTS", "speed"))
    lut = pvs.GetColorTransferFunction("speed")
    lut.ApplyPreset("Jet", True)
    display.SetScalarBarVisibility(view, True)
    bar = pvs.GetScalarBar(lut, view)
    bar.Title = "speed [m/s]"
    bar.ComponentTitle = ""
    bar.TitleColor = bar.LabelColor = [0.0, 0.0, 0.0]
    try:
        bar.Orientation = "Horizontal"
        bar.WindowLocation = "Lower Center"  # 5.10+ spelling ("LowerCenter" before)
    except Exception:  # noqa: BLE001 - placement is cosmetic
        pass

    wall_display = pvs.Show(walls, view)
    wall_display.SetRepresentationType("Surface")
    wall_display.ColorArrayName = ["POINTS", ""]  # solid colour
    wall_display.AmbientColor = wall_display.DiffuseColor = [0.0, 0.0, 0.0]
    wall_display.LineWidth = 3.0

    scene = pvs.GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    shown = nearest(times, time if time is not None else (times[0] if times else 0.0))
    if shown is not None:
        scene.AnimationTime = shown
        view.ViewTime = shown
    if vmax:
        lut.RescaleTransferFunction(0.0, float(vmax))
    else:
        display.RescaleTransferFunctionToDataRange(False, True)

    try:
        label = pvs.AnnotateTime(registrationName="time")
        label.Format = "t = {time:.3f} s"  # 5.10+ Python format; older versions took "t = %.3f s"
        label_display = pvs.Show(label, view)
        label_display.Color = [0.0, 0.0, 0.0]
        label_display.WindowLocation = "Upper Left Corner"
    except Exception:  # noqa: BLE001 - the label is a nicety, never a reason to fail
        pass

    view.CameraViewUp = [0.0, 1.0, 0.0]
    view.CameraParallelProjection = 1
    window = girder_window(run_dir) if view_name == "girder" else None
    if view_name == "girder" and window is None:
        print(f"{run_dir}: no girder in run.json; showing the whole flume", file=sys.stderr)
    view.ViewSize = size
    pvs.Render(view)  # paraview.simple resets the camera at a view's first render: have it before placing ours
    if window:
        cx, cy, half_height, _ = window
    else:
        # the whole flume, fitted to the view's shape (ResetCamera fits a square, leaving a thin strip)
        walls.UpdatePipeline(shown if shown is not None else 0.0)
        x0, x1, y0, y1 = walls.GetDataInformation().GetBounds()[:4]
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        half_height = 0.55 * max(y1 - y0, (x1 - x0) * size[1] / size[0])
    view.CameraPosition = [cx, cy, 10.0]
    view.CameraFocalPoint = [cx, cy, 0.0]
    view.CameraParallelScale = half_height
    water.UpdatePipeline(shown if shown is not None else 0.0)
    count = water.GetDataInformation().GetNumberOfPoints()
    print(f"{run_dir}: t = {shown} s, {count} water particles shown")
    return view, shown


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run")
    parser.add_argument("--time", type=float, help="simulated time [s] (nearest output; default the first)")
    parser.add_argument("--view", default="flume", choices=["flume", "girder"])
    parser.add_argument("--screenshot", help="save the view to this PNG and exit")
    parser.add_argument("--size", type=int, nargs=2, default=None, metavar=("W", "H"),
                        help="screenshot size [px] (default 1800 x 400 flume, 1200 x 800 girder)")
    parser.add_argument("--vmax", type=float, help="top of the speed colour scale [m/s]")
    parser.add_argument("--point-size", type=float, help="point size [px] (default 3 flume, 10 girder)")
    parser.add_argument("--state", help="also save a ParaView state file (open with paraview --state=FILE)")
    parser.add_argument("--count", action="store_true",
                        help="only print the water particles of every output (no view: works without a display)")
    parser.add_argument("--xdmf", action="store_true",
                        help="read particles.xdmf and walls.xdmf (the HDF5 files) even when the .pvd series exist")
    args = parser.parse_args(argv)
    run_dir = os.path.abspath(args.run)
    if args.count:
        for t, n in count_water(run_dir, args.xdmf):
            print(f"t = {t:.9g} s: {n} water particles")
        return
    size = args.size or ([1800, 400] if args.view == "flume" else [1200, 800])
    point_size = args.point_size or (3.0 if args.view == "flume" else 10.0)
    view, shown = open_run(run_dir, args.time, args.view, args.vmax, point_size, size, args.xdmf)
    if args.state:
        pvs.SaveState(args.state)
        print(args.state)
    if args.screenshot:
        pvs.Render(view)
        pvs.SaveScreenshot(args.screenshot, view, ImageResolution=size, TransparentBackground=0)
        print(f"{args.screenshot} (t = {shown} s)")
    elif not args.state:
        pvs.Render(view)
        pvs.Interact(view)  # pvpython: an interactive window; close it to exit


if __name__ == "__main__":
    main()
