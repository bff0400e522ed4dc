"""What every geometry declares (GeometryType), the geometry it builds, and the water lattice they share."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..schema import Key

if TYPE_CHECKING:
    from ..config import Case

Box = tuple[float, float, float, float]  # (x_min, x_max, y_min, y_max)


@dataclass
class Geometry:
    """Wall segments, initial water positions and the still water's surface, as a geometry's builder makes them."""

    segments: list
    water_x: np.ndarray
    water_y: np.ndarray
    surface_height: float  # free-surface level of the still water, for the hydrostatic start


def no_girder(g: object) -> None:
    """The girder's box, or the body under load, of a geometry that has none."""
    return None


@dataclass(frozen=True)
class GeometryType:
    """One [geometry] type of the case file, declared once: everything else asks it.

    `g` below is the case's resolved [geometry] section. `check(g, spacing, source)` raises a CaseError naming
    the key and the case file `source`; `estimate` gives the water's area and the walls' outline length before
    anything is built; `extent` is the walls' extent, the whole-geometry view; with `open_right`, water past
    the extent's right edge leaves the computation. `girder_box` and `loaded_body` say where the girder is and
    which wall body's load the forces output records (None: no girder, no forces output).
    """

    name: str
    keys: tuple[Key, ...]
    check: Callable[[object, float, str], None]
    build: Callable[[Case], Geometry]
    extent: Callable[[object], Box]
    estimate: Callable[[object], tuple[float, float]]
    open_right: bool = False
    girder_box: Callable[[object], Box | None] = no_girder
    loaded_body: Callable[[object], str | None] = no_girder

    def domain_box(self, case: Case) -> Box:
        """The walls' extent widened by the reach of their ghosts, outside of which water counts as lost; an open
        right end is the box's right edge."""
        margin = 2.0 * case.smoothing_length * (1.0 + case.sph.ghost_kappa)
        x_min, x_max, y_min, y_max = self.extent(case.geometry)
        box = (x_min - margin, x_max if self.open_right else x_max + margin, y_min - margin, y_max + margin)
        return tuple(float(edge) for edge in box)  # one type, for the compiled escape check


def water_block(x_lo: float, x_hi: float, y_lo: float, y_hi: float, dx: float, gap: float,
                x_wall: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Lattice at spacing dx for water filling [x_lo, x_hi] x [y_lo, y_hi] against walls at x_lo and y_lo.

    The first column and row sit `gap` off those walls (case.water_gap): one spacing (= r0) in the paper's
    layout, where the wall force (15) vanishes so still water starts in equilibrium with its virtual
    particles; half a spacing in the surface-fitted layout. The water's far edges x_hi and y_hi are
    where the particles' own volumes end; `x_wall`, if given, is a wall at the far end kept `gap` off too.
    """
    edge = dx - gap  # how far the last particle's volume reaches beyond it, as counted by the layout
    x_last = x_hi - edge if x_wall is None else min(x_hi - edge, x_wall - gap)
    nx = int(np.floor((x_last - x_lo - gap) / dx + 1e-9)) + 1
    ny = int(np.floor((y_hi - edge - y_lo - gap) / dx + 1e-9)) + 1
    xs = x_lo + gap + dx * np.arange(nx)
    ys = y_lo + gap + dx * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="xy")
    return gx.ravel(), gy.ravel()
