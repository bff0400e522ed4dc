"""An animated GIF of the bore running down the flume and past the girder, from the particle files.

Usage: python postprocessing/animate.py RUN_DIR [--view girder|flume] [--out FILE.gif] [--fps 10]
                                        [--tmin T] [--tmax T] [--every N] [--vmax M_PER_S] [--width PX]
One frame per output file RUN_DIR/particles/particles_NNNNNN.h5 between --tmin and --tmax (every N-th
with --every), drawn as postprocessing/snapshots.py draws a snapshot (water coloured by speed on one
fixed scale, walls, gate and girder as lines), off-screen with pyvista; the frames are written as a
looping GIF with Pillow (imageio is not a dependency). Default view: the girder window (the whole flume
when the case has no girder); default output RUN_DIR/animation_<view>.gif.
Reads only the run's output files.
"""
import argparse
import math
from pathlib import Path

import numpy as np
from snapshots import Renderer, output_files, read_snapshot, views_for


def max_water_speed(paths):
    """The largest water speed over the files, reading only vx, vy and kind."""
    import h5py
    top = 0.0
    for path in paths:
        with h5py.File(path, "r") as f:
            water = f["kind"][...] == 0
            if water.any():
                top = max(top, float(np.hypot(f["vx"][...][water], f["vy"][...][water]).max()))
    return top


def write_gif(frames, out, fps):
    """Frames ((H, W, 3) uint8 arrays) -> a looping GIF at `fps` frames per second."""
    from PIL import Image
    images = [Image.fromarray(np.asarray(frame, dtype=np.uint8)).convert("P", palette=Image.Palette.ADAPTIVE)
              for frame in frames]
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0,
                   optimize=False)
    return Path(out)


def animate(run_dir, out=None, view="girder", fps=10, tmin=None, tmax=None, every=1, vmax=None, width=900,
            zoom_margin=None, cmap="jet"):
    """Render the frames and write the GIF; returns its Path."""
    run_dir = Path(run_dir)
    files = [(t, p) for t, p in output_files(run_dir)
             if (tmin is None or t >= tmin - 1e-9) and (tmax is None or t <= tmax + 1e-9)][::max(1, every)]
    if not files:
        raise ValueError(f"{run_dir}: no particle output between {tmin} and {tmax} s")
    first = read_snapshot(files[0][1])
    case = first["case"]
    description = first["description"]
    views = views_for(description, [view], zoom_margin) or views_for(description, ["flume"])
    view, bounds = next(iter(views.items()))
    out = Path(out) if out else run_dir / f"animation_{view}.gif"
    vmax = vmax or max(0.5, math.ceil(max_water_speed([p for _, p in files]) / 0.5) * 0.5)
    name = case.get("case", {}).get("name", run_dir.name)
    renderer = Renderer(bounds, width, vmax, case.get("sph", {}).get("spacing"), cmap, title_prefix=f"{name}, ")
    try:
        frames = [renderer.draw(first)] + [renderer.draw(read_snapshot(p)) for _, p in files[1:]]
    finally:
        renderer.close()
    return write_gif(frames, out, fps)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run")
    parser.add_argument("--view", default="girder", choices=["girder", "flume"])
    parser.add_argument("--out", help="GIF file (default RUN_DIR/animation_<view>.gif)")
    parser.add_argument("--fps", type=float, default=10.0, help="frames per second of the GIF")
    parser.add_argument("--tmin", type=float, help="first simulated time [s]")
    parser.add_argument("--tmax", type=float, help="last simulated time [s]")
    parser.add_argument("--every", type=int, default=1, help="use every N-th output file")
    parser.add_argument("--vmax", type=float, help="top of the speed colour scale [m/s] (default: the run's max)")
    parser.add_argument("--width", type=int, default=900, help="frame width [px]")
    parser.add_argument("--zoom-margin", type=float, help="girder view: metres around the girder "
                        "(default 2.5 girder widths either side)")
    parser.add_argument("--cmap", default="jet")
    args = parser.parse_args(argv)
    print(animate(args.run, args.out, args.view, args.fps, args.tmin, args.tmax, args.every, args.vmax,
                  args.width, args.zoom_margin, args.cmap))


if __name__ == "__main__":
    main()
