"""Case geometries: wall segments and the initial water lattice, built from the case file's dimensions."""
from dataclasses import dataclass

import numpy as np

from .walls import Segment


@dataclass
class Geometry:
    """Wall segments, initial water positions and the box outside of which water counts as lost."""

    segments: list
    water_x: np.ndarray
    water_y: np.ndarray
    box: tuple  # (x_min, x_max, y_min, y_max)
    surface_height: float  # free-surface level of the still water, for the hydrostatic start


def water_block(x0, x1, y0, y1, dx):
    """Lattice at spacing dx filling [x0, x1] x [y0, y1], rows and columns kept one spacing off x0 and y0.

    The first row and column sit at distance dx = r0 from the walls they touch, where the wall force
    (15) vanishes, so still water starts in equilibrium with its virtual particles.
    """
    nx = int(np.floor((x1 - x0) / dx + 1e-9))
    ny = int(np.floor((y1 - y0) / dx + 1e-9))
    xs = x0 + dx * np.arange(1, nx + 1)
    ys = y0 + dx * np.arange(1, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="xy")
    return gx.ravel(), gy.ravel()


def tank(case):
    """A closed rectangular tank, bed at y = 0 from x = 0 to length, water against the left wall."""
    g = case.geometry
    dx = case.sph.spacing
    length, top = g.length, g.wall_height
    segments = [
        Segment((0.0, top), (0.0, 0.0), "walls"),
        Segment((0.0, 0.0), (length, 0.0), "walls"),
        Segment((length, 0.0), (length, top), "walls"),
    ]
    # a block that fills the tank keeps one spacing off the right wall too
    right = min(g.water_length, length - dx)
    x, y = water_block(0.0, right, 0.0, g.water_height, dx)
    margin = 2.0 * case.smoothing_length * (1.0 + case.sph.ghost_kappa)
    box = (-margin, length + margin, -margin, top + margin)
    return Geometry(segments, x, y, box, float(y.max()) + 0.5 * dx)


BUILDERS = {"tank": tank}


def build(case):
    return BUILDERS[case.geometry.type](case)
