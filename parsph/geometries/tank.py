"""The closed rectangular tank: water against its left wall, a girder if asked for (hydrostatics, dam breaks)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from ..schema import REQUIRED, CaseError, Key
from ..walls import Segment
from . import girder
from .base import Box, Geometry, GeometryType, water_block

if TYPE_CHECKING:
    from ..config import Case

KEYS = (
    Key("length", float, REQUIRED, "m", "inner length of the tank (x)", positive=True),
    Key("wall_height", float, REQUIRED, "m", "height of the side walls (y)", positive=True),
    Key("water_length", float, REQUIRED, "m", "length of the water block against the left wall", positive=True),
    Key("water_height", float, REQUIRED, "m", "initial depth of still water H", positive=True),
    *girder.keys(present=False),
)


def check(g, dx: float, source: str) -> None:
    if g.water_length > g.length + 1e-12:
        raise CaseError(f"{source}: [geometry] water_length = {g.water_length} puts water outside the tank "
                        f"(length = {g.length})")
    if g.water_height > g.wall_height + 1e-12:
        raise CaseError(f"{source}: [geometry] water_height = {g.water_height} puts water above the walls "
                        f"(wall_height = {g.wall_height})")
    if min(g.water_length, g.water_height) < 2 * dx:
        raise CaseError(f"{source}: [sph] spacing = {dx} is too coarse for the water block "
                        f"({g.water_length} x {g.water_height} m needs at least two particles across)")
    girder.check(g, dx, source, (0.0, g.length), g.wall_height)


def extent(g) -> Box:
    return 0.0, g.length, 0.0, g.wall_height


def estimate(g) -> tuple[float, float]:
    return g.water_length * g.water_height, g.length + 2 * g.wall_height + girder.outline_length(g)


def build(case: Case) -> Geometry:
    """A closed rectangular tank, bed at y = 0 from x = 0 to length, water against the left wall."""
    g = case.geometry
    dx = case.sph.spacing
    length, top = g.length, g.wall_height
    segments = [
        Segment((0.0, top), (0.0, 0.0), "walls"),
        Segment((0.0, 0.0), (length, 0.0), "walls"),
        Segment((length, 0.0), (length, top), "walls"),
        *girder.segments(g),
    ]
    gap = case.water_gap
    x, y = water_block(0.0, g.water_length, 0.0, g.water_height, dx, gap, x_wall=length)
    keep = girder.clear_of(g, x, y, gap)
    return Geometry(segments, x[keep], y[keep], float(y.max()) + 0.5 * dx)


TANK = GeometryType("tank", KEYS, check, build, extent, estimate, girder_box=girder.box,
                    loaded_body=girder.loaded_body)
