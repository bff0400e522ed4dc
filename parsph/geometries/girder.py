"""The box girder that the tank and the flume may hold: its keys, checks, outline and box."""
from __future__ import annotations

import dataclasses

import numpy as np

from ..schema import CaseError, Key
from ..walls import Segment
from .base import Box

BODY = "girder"

_KEYS = (
    Key("girder", bool, False, "", "a fixed box girder in the water's way"),
    Key("girder_x", float, 1.5, "m", "x of the girder's upstream face", non_negative=False),
    Key("girder_width", float, 0.10, "m", "girder width along the flow", positive=True),
    Key("girder_depth", float, 0.03, "m", "girder depth (vertical)", positive=True),
    Key("girder_bottom", float, 0.05, "m", "height of the girder's underside above the bed", non_negative=True),
    Key("span", float, 0.10, "m", "model span across the flume, to turn N/m of the 2-D model into N", positive=True),
)


def keys(present: bool) -> tuple[Key, ...]:
    """The girder's keys of a geometry, `girder` defaulting to `present`."""
    return tuple(dataclasses.replace(k, default=present) if k.name == "girder" else k for k in _KEYS)


def box(g) -> Box | None:
    """(x0, x1, y0, y1) of the girder, or None without one."""
    if not g.girder:
        return None
    return g.girder_x, g.girder_x + g.girder_width, g.girder_bottom, g.girder_bottom + g.girder_depth


def loaded_body(g) -> str | None:
    """The girder, whose load the forces output records, when there is one."""
    return BODY if g.girder else None


def segments(g) -> list[Segment]:
    """The box girder's outline, clockwise so that its normals point out into the water; none without a girder."""
    if not g.girder:
        return []
    x0, x1, y0, y1 = box(g)
    return [Segment((x1, y0), (x0, y0), BODY), Segment((x0, y0), (x0, y1), BODY),
            Segment((x0, y1), (x1, y1), BODY), Segment((x1, y1), (x1, y0), BODY)]


def clear_of(g, x: np.ndarray, y: np.ndarray, gap: float) -> np.ndarray:
    """Which water points to keep: those `gap` off the girder, as off every other wall."""
    if not g.girder:
        return np.ones(len(x), bool)
    near = gap * (1 - 1e-9)
    inside = ((x > g.girder_x - near) & (x < g.girder_x + g.girder_width + near)
              & (y > g.girder_bottom - near) & (y < g.girder_bottom + g.girder_depth + near))
    return ~inside


def outline_length(g) -> float:
    """The girder's perimeter (0 without one), for the estimate of the wall particles."""
    return 2 * (g.girder_width + g.girder_depth) if g.girder else 0.0


def check(g, dx: float, source: str, bed: tuple[float, float], top: float) -> None:
    """The girder on the bed's x range `bed`, below the walls' `top`, and at least two spacings (dx) across."""
    if not g.girder:
        return
    if g.girder_x < bed[0] or g.girder_x + g.girder_width > bed[1]:
        raise CaseError(f"{source}: [geometry] girder_x = {g.girder_x}: the girder "
                        f"[{g.girder_x}, {g.girder_x + g.girder_width}] m lies outside the bed {list(bed)}")
    if g.girder_bottom + g.girder_depth > top:
        raise CaseError(f"{source}: [geometry] girder_bottom = {g.girder_bottom}: the girder's top is above "
                        f"the walls ({top} m)")
    if min(g.girder_width, g.girder_depth) < 2 * dx:
        raise CaseError(f"{source}: [sph] spacing = {dx} is too coarse for the girder "
                        f"({g.girder_width} x {g.girder_depth} m)")
