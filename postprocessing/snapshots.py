"""Flow snapshots at chosen times: water particles coloured by speed, walls, gate and girder as lines (PNG).

Usage: python postprocessing/snapshots.py RUN_DIR [--times T ...] [--views flume girder] [--out-dir DIR]
                                          [--vmax M_PER_S] [--width PX] [--zoom-margin M] [--cmap NAME]
For each requested time the nearest output file RUN_DIR/particles/particles_NNNNNN.h5 is drawn, off-screen
with pyvista, in two views: the whole flume and a window around the girder (the paper's Figs. 5-7; the
girder view is skipped when the case has no girder). The PNGs are named snapshot_t<time>_<view>.png after
the file's own time. Without --times, six outputs spread evenly over the run are drawn. One colour scale
(0 to --vmax, default the largest water speed among the drawn files, rounded up to 0.5 m/s) is shared
by all images so they can be compared.
Reads only the run's output files (particles/*.h5, run.json); the views' bounds from the geometry's description.
"""
import argparse
import json
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import run_geometry

WALL_COLOURS = {"gate": "dimgray", "girder": "firebrick"}  # every other body: black
TITLE_PX, AXIS_PX, BAR_PX = 44, 40, 80  # pixel rows: title above the flow; x axis and colour bar below it


def output_files(run_dir):
    """[(time, path)] of the run's particle files, in time order (times from each file's `time` attr)."""
    import h5py
    files = []
    for path in sorted((Path(run_dir) / "particles").glob("particles_*.h5")):
        with h5py.File(path, "r") as f:
            files.append((float(f.attrs["time"]), path))
    if not files:
        raise FileNotFoundError(f"{run_dir}: no particles/particles_*.h5 (was particle output switched on?)")
    return sorted(files, key=lambda item: item[0])


def nearest_outputs(files, times):
    """The entries of `files` nearest each requested time (duplicates dropped, order kept)."""
    chosen = []
    for t in times:
        best = min(files, key=lambda item: abs(item[0] - t))
        if best not in chosen:
            chosen.append(best)
    return chosen


def spread(files, count):
    """`count` entries of `files` spread evenly from the first to the last."""
    if len(files) <= count:
        return list(files)
    return [files[int(round(i))] for i in np.linspace(0, len(files) - 1, count)]


def read_snapshot(path: str | Path) -> dict:
    """One output file: time, water positions and speed, wall segments with body names, the case and the
    geometry's description (run_geometry: the file's own, else run.json's, else derived from the case)."""
    import h5py
    with h5py.File(path, "r") as f:
        stored = {name: f.attrs[name] for name in ("case", run_geometry.KEY) if name in f.attrs}
        walls = f.get("walls")
        names = json.loads(walls.attrs["body_names"]) if walls is not None else []
        if "case" not in stored:
            record = Path(path).parent.parent / "run.json"
            stored = json.loads(record.read_text()) if record.exists() else {}
        description = run_geometry.from_record(stored, names)
        water = f["kind"][...] == description["kinds"]["water"]
        case = stored.get("case") or {}
        snap = {"path": Path(path), "time": float(f.attrs["time"]), "step": int(f.attrs.get("step", -1)),
                "case": json.loads(case) if isinstance(case, str) else case, "description": description,
                "body_names": description["bodies"], "x": f["x"][...][water], "y": f["y"][...][water]}
        snap["speed"] = np.hypot(f["vx"][...][water], f["vy"][...][water])
        if walls is not None:
            snap["start"], snap["end"] = walls["start"][...], walls["end"][...]
            snap["body"] = walls["body"][...]
        else:
            snap["start"] = snap["end"] = np.zeros((0, 2))
            snap["body"] = np.zeros(0, int)
    return snap


def domain_bounds(description: dict, snap: dict | None = None) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) of the whole flume (or tank): the walls' extent, else from the wall segments."""
    if description.get("extent"):
        return tuple(description["extent"])
    pts = np.concatenate([snap["start"], snap["end"], np.column_stack([snap["x"], snap["y"]])])
    return pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max()


def views_for(description: dict, views: Iterable[str], zoom_margin: float | None = None) -> dict:
    """{view name: bounds} for the requested views that exist for the run its description describes."""
    out = {}
    for view in views:
        if view == "flume":
            xmin, xmax, ymin, ymax = domain_bounds(description)
            pad = 0.01 * (xmax - xmin)
            out[view] = (xmin - pad, xmax + pad, ymin - pad, ymax + pad)
        elif view == "girder":
            bounds = run_geometry.zoom_bounds(description, zoom_margin)
            if bounds is not None:
                out[view] = bounds
        else:
            raise ValueError(f"unknown view {view!r}: expected 'flume' or 'girder'")
    return out


def speed_limit(snaps):
    """A shared colour-scale top: the largest water speed in `snaps` rounded up to 0.5 m/s (at least 0.5)."""
    top = max((float(s["speed"].max()) for s in snaps if len(s["speed"])), default=0.0)
    return max(0.5, math.ceil(top / 0.5) * 0.5)


def colour_bar_labels(vmax):
    """Label count and format putting the colour bar's labels on round speeds from 0 to vmax."""
    for step in (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0):
        n = vmax / step
        if n <= 8 and abs(n - round(n)) < 1e-9:
            return {"n_labels": int(round(n)) + 1, "fmt": "%.2f" if step == 0.25 else "%.1f"}
    return {"n_labels": 5, "fmt": "%.2f"}


class Renderer:
    """An off-screen pyvista window framed on `bounds` (x0, x1, y0, y1), reused for many frames."""

    def __init__(self, bounds, width=1600, vmax=2.0, spacing=None, cmap="jet", title_prefix=""):
        import pyvista as pv
        pv.OFF_SCREEN = True
        self.pv = pv
        x0, x1, y0, y1 = bounds
        self.metres_per_px = (x1 - x0) / width
        flow_px = max(60, int(round((y1 - y0) / self.metres_per_px)))
        height = TITLE_PX + flow_px + AXIS_PX + BAR_PX
        self.bounds, self.height = bounds, height
        self.plotter = pv.Plotter(off_screen=True, window_size=(width, height))
        self.plotter.set_background("white")
        camera = self.plotter.camera
        camera.parallel_projection = True
        # the flow occupies the pixel rows [AXIS_PX + BAR_PX, ... + flow_px) counted from the bottom
        cy = y0 + (height / 2 - AXIS_PX - BAR_PX) * self.metres_per_px
        cx = 0.5 * (x0 + x1)
        camera.focal_point = (cx, cy, 0.0)
        camera.position = (cx, cy, 10.0)
        camera.up = (0.0, 1.0, 0.0)
        camera.parallel_scale = 0.5 * height * self.metres_per_px
        camera.clipping_range = (1.0, 20.0)
        self.point_px = max(2.0, (spacing or 0.0) / self.metres_per_px)
        self.vmax, self.cmap, self.title_prefix = vmax, cmap, title_prefix
        self.bar_args = {"title": "", "vertical": False, "position_x": 0.3, "position_y": 12 / height,
                         "width": 0.4, "height": 60 / height, "color": "black",
                         "label_font_size": 14, **colour_bar_labels(vmax)}
        self.plotter.add_text("speed [m/s]", position=(max(0, int(0.3 * width) - 150), 22), font_size=11, color="black")
        self._x_axis()

    def _x_axis(self):
        """Ticks and labels of x [m] along the bottom of the flow window."""
        x0, x1, y0, _ = self.bounds
        step = next(s for s in (0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0) if (x1 - x0) / s <= 14)
        ticks = np.arange(math.ceil(x0 / step) * step, x1 + 1e-9, step)
        ticks = ticks[(ticks > x0 + 0.02 * (x1 - x0)) & (ticks < x1 - 0.02 * (x1 - x0))]
        px = self.metres_per_px
        base = y0 - 4 * px
        pts = np.zeros((2 * len(ticks), 3))
        pts[0::2, 0] = pts[1::2, 0] = ticks
        pts[0::2, 1], pts[1::2, 1] = base, base - 8 * px
        lines = np.column_stack([np.full(len(ticks), 2), np.arange(0, 2 * len(ticks), 2),
                                 np.arange(1, 2 * len(ticks), 2)])
        self.plotter.add_mesh(self.pv.PolyData(pts, lines=lines.ravel()), color="black", line_width=1)
        labels = [f"{t:g}" for t in np.round(ticks, 6)]
        labels[-1] += " m" if len(labels) else ""
        self.plotter.add_point_labels(np.column_stack([ticks, np.full(len(ticks), base - 24 * px),
                                                       np.zeros(len(ticks))]), labels, font_size=12,
                                      text_color="black", shape=None, show_points=False, always_visible=True,
                                      justification_horizontal="center", justification_vertical="center")

    def draw(self, snap):
        """Draw one snapshot (replacing the previous one) and return the image as an (H, W, 3) array."""
        pv = self.pv
        p = self.plotter
        x0, x1, y0, y1 = self.bounds
        pad = 0.05 * (x1 - x0)
        inside = (snap["x"] > x0 - pad) & (snap["x"] < x1 + pad) & (snap["y"] > y0 - pad) & (snap["y"] < y1 + pad)
        if inside.any():
            water = pv.PolyData(np.column_stack([snap["x"][inside], snap["y"][inside], np.zeros(inside.sum())]))
            water["speed [m/s]"] = snap["speed"][inside]
            p.add_mesh(water, scalars="speed [m/s]", cmap=self.cmap, clim=(0.0, self.vmax), name="water",
                       point_size=self.point_px, render_points_as_spheres=True, lighting=False,
                       scalar_bar_args=self.bar_args)
        else:
            p.remove_actor("water")
        names = snap["body_names"]
        for body in range(len(names)):
            rows = np.flatnonzero(snap["body"] == body)
            if not len(rows):
                p.remove_actor(f"wall_{body}")
                continue
            pts = np.zeros((2 * len(rows), 3))
            pts[0::2, :2], pts[1::2, :2] = snap["start"][rows], snap["end"][rows]
            lines = np.column_stack([np.full(len(rows), 2), 2 * np.arange(len(rows)), 2 * np.arange(len(rows)) + 1])
            p.add_mesh(pv.PolyData(pts, lines=lines.ravel()), color=WALL_COLOURS.get(names[body], "black"),
                       line_width=3, name=f"wall_{body}")
        p.add_text(f"{self.title_prefix}t = {snap['time']:.3f} s", position="upper_left", font_size=12,
                   color="black", name="title")
        return p.screenshot(return_img=True)

    def close(self):
        self.plotter.close()


def write_png(image, path):
    import matplotlib.image
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(path, image)
    return Path(path)


def snapshot_name(time, view):
    return f"snapshot_t{time:.3f}_{view}.png"


def render_snapshots(run_dir, times=None, out_dir=None, views=("flume", "girder"), vmax=None, width=1600,
                     zoom_margin=None, cmap="jet"):
    """Write the PNGs for `times` (nearest outputs; None: six spread over the run). Returns [Path]."""
    run_dir = Path(run_dir)
    out_dir = Path(out_dir) if out_dir else run_dir / "snapshots"
    files = output_files(run_dir)
    chosen = nearest_outputs(files, times) if times else spread(files, 6)
    snaps = [read_snapshot(path) for _, path in chosen]
    case = snaps[0]["case"]
    vmax = vmax or speed_limit(snaps)
    spacing = case.get("sph", {}).get("spacing")
    name = case.get("case", {}).get("name", run_dir.name)
    written = []
    for view, bounds in views_for(snaps[0]["description"], views, zoom_margin).items():
        view_width = width if view == "flume" else int(width * 0.75)
        renderer = Renderer(bounds, view_width, vmax, spacing, cmap, title_prefix=f"{name}, ")
        try:
            for snap in snaps:
                written.append(write_png(renderer.draw(snap), out_dir / snapshot_name(snap["time"], view)))
        finally:
            renderer.close()
    return written


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run")
    parser.add_argument("--times", type=float, nargs="+", help="simulated times [s] (nearest output file each)")
    parser.add_argument("--views", nargs="+", default=["flume", "girder"], choices=["flume", "girder"])
    parser.add_argument("--out-dir", help="directory for the PNGs (default RUN_DIR/snapshots)")
    parser.add_argument("--vmax", type=float, help="top of the speed colour scale [m/s]")
    parser.add_argument("--width", type=int, default=1600, help="image width of the flume view [px]")
    parser.add_argument("--zoom-margin", type=float, help="girder view: metres around the girder "
                        "(default 2.5 girder widths either side, see run_geometry.zoom_bounds)")
    parser.add_argument("--cmap", default="jet", help="matplotlib colour map of the speed")
    args = parser.parse_args(argv)
    for path in render_snapshots(args.run, args.times, args.out_dir, args.views, args.vmax, args.width,
                                 args.zoom_margin, args.cmap):
        print(path)


if __name__ == "__main__":
    main()
