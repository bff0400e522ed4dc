"""Stacked water particles per particle file of a run: those within a fraction of a spacing of another.

Usage: python postprocessing/stacked.py RUN_DIR [--within 0.1] [--every 10]

With the cubic spline at h = dx two particles that come close feel almost no pressure gradient from each other
(dW/dr vanishes at r = 0), so they may stack and stay stacked; at a wall their ghosts stack too, and the stack's
push on them shows as a spike in the wall's force (README, Schemes). Printed per file: the time, the water
particles within --within spacings of another, and how many of those are within 3 cm of the girder's box.
"""
import argparse
import json
from pathlib import Path

import h5py
import numpy as np
from run_geometry import from_record, girder_box

from parsph.neighbours import CellGrid, count_pairs_within

GIRDER_REACH = 0.03  # m around the girder's box


def stacked(x, y, radius):
    """Boolean mask of the points within `radius` of another point."""
    grid = CellGrid(x.min() - 1.0, x.max() + 1.0, y.min() - 1.0, y.max() + 1.0, radius, span=1)
    grid.build(x, y, len(x))
    return count_pairs_within(x, y, len(x), radius, grid.cell_of, grid.cell_start, grid.order, grid.ncx, grid.ncy,
                              grid.span) > 0


def census(run_dir: str | Path, within: float = 0.1, every: int = 1) -> list[tuple[float, int, int]]:
    """[(time, stacked water particles, of which near the girder)] over every `every`-th particle file."""
    run_dir = Path(run_dir)
    record = json.loads((run_dir / "run.json").read_text())
    case, description = record["case"], from_record(record)
    box = girder_box(description)
    rows = []
    for path in sorted((run_dir / "particles").glob("particles_*.h5"))[::every]:
        with h5py.File(path, "r") as f:
            water = f["kind"][...] == description["kinds"]["water"]
            x, y, t = f["x"][...][water], f["y"][...][water], float(f.attrs["time"])
        mask = stacked(x, y, within * case["sph"]["spacing"])
        near = 0
        if box is not None:
            x0, x1, y0, y1 = box
            near = int(np.count_nonzero(mask & (x > x0 - GIRDER_REACH) & (x < x1 + GIRDER_REACH)
                                        & (y > y0 - GIRDER_REACH) & (y < y1 + GIRDER_REACH)))
        rows.append((t, int(np.count_nonzero(mask)), near))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir")
    parser.add_argument("--within", type=float, default=0.1, help="in spacings")
    parser.add_argument("--every", type=int, default=1, help="every this many particle files")
    args = parser.parse_args(argv)
    for t, count, near in census(args.run_dir, args.within, args.every):
        print(f"t = {t:.3f} s: {count} water particles within {args.within:g} spacing of another, {near} of them "
              f"within {100 * GIRDER_REACH:.0f} cm of the girder")


if __name__ == "__main__":
    main()
