"""The paper's flume: a reservoir behind a lifting gate, a dry bed to an open end, and a box girder."""
from __future__ import annotations

from typing import TYPE_CHECKING

from ..schema import CaseError, Key
from ..walls import Segment
from . import girder
from .base import Box, Geometry, GeometryType, water_block

if TYPE_CHECKING:
    from ..config import Case

KEYS = (
    Key("tank_length", float, 2.0, "m", "reservoir length upstream of the gate (assumption: not in the paper)",
        positive=True),
    Key("tank_wall_height", float, 0.5, "m", "height of the reservoir's back wall", positive=True),
    Key("water_height", float, 0.30, "m", "still-water depth H in the reservoir", positive=True),
    Key("flume_length", float, 4.0, "m", "dry flume bed past the gate to its open end (assumption)", positive=True),
    Key("gate_speed", float, 1.0, "m/s", "upward speed of the gate from t = 0", non_negative=True),
    Key("gate_height", float, 0.5, "m", "height of the gate's top at t = 0", positive=True),
    Key("gate_removal_height", float, 0.6, "m", "gate particles above this height leave the computation",
        positive=True),
    *girder.keys(present=True),
)


def check(g, dx: float, source: str) -> None:
    if g.water_height > g.tank_wall_height + 1e-12:
        raise CaseError(f"{source}: [geometry] water_height = {g.water_height} puts water above the tank wall "
                        f"(tank_wall_height = {g.tank_wall_height})")
    if g.gate_height < g.water_height:
        raise CaseError(f"{source}: [geometry] gate_height = {g.gate_height} is below the water "
                        f"(water_height = {g.water_height})")
    if min(g.tank_length, g.water_height) < 2 * dx:
        raise CaseError(f"{source}: [sph] spacing = {dx} is too coarse for the reservoir")
    girder.check(g, dx, source, (0.0, g.flume_length), g.tank_wall_height)


def extent(g) -> Box:
    return -g.tank_length, g.flume_length, 0.0, max(g.tank_wall_height, g.gate_removal_height)


def estimate(g) -> tuple[float, float]:
    walls = g.tank_length + g.flume_length + g.tank_wall_height + g.gate_height
    return g.tank_length * g.water_height, walls + girder.outline_length(g)


def build(case: Case) -> Geometry:
    """Reservoir behind a gate at x = 0 that lifts at gate_speed, dry bed to the open end at flume_length, where
    water leaving the bed leaves the computation and is counted."""
    g = case.geometry
    dx = case.sph.spacing
    back = -g.tank_length
    segments = [
        Segment((back, g.tank_wall_height), (back, 0.0), "walls"),
        Segment((back, 0.0), (0.0, 0.0), "walls"),
        Segment((0.0, 0.0), (0.0, g.gate_height), "gate", (0.0, g.gate_speed), g.gate_removal_height),
        Segment((0.0, 0.0), (g.flume_length, 0.0), "walls"),
        *girder.segments(g),
    ]
    x, y = water_block(back, 0.0, 0.0, g.water_height, dx, case.water_gap, x_wall=0.0)
    return Geometry(segments, x, y, float(y.max()) + 0.5 * dx)


FLUME = GeometryType("flume", KEYS, check, build, extent, estimate, open_right=True, girder_box=girder.box,
                     loaded_body=girder.loaded_body)
