"""The geometries a case file's [geometry] type can name, each declared in a module of its own; a new one is
added here."""
from __future__ import annotations

from typing import TYPE_CHECKING

from .base import GeometryType
from .flume import FLUME
from .tank import TANK

if TYPE_CHECKING:
    from ..config import Case

GEOMETRIES: dict[str, GeometryType] = {kind.name: kind for kind in (TANK, FLUME)}


def geometry_type(case: Case) -> GeometryType:
    """The declaration of the case's [geometry] type."""
    return GEOMETRIES[case.geometry.type]
