"""A run's geometry as its outputs describe it: the walls' extent, the girder's box, the wall bodies, the kind codes.

parsph writes the description into run.json and into every HDF5 file's attributes under `geometry_description`
(parsph.geometry.describe). Run folders written before it did get the same description derived from their
resolved case, as the postprocessing derived it then (`legacy_description`). Standard library only, so that
ParaView's Python (paraview_open.py) reads it too.
"""
import json
from pathlib import Path

KEY = "geometry_description"
# parsph.particles' codes, which runs before the description did not record
LEGACY_KINDS = {"water": 0, "wall": 1, "ghost": 2}


def legacy_description(case: dict | None, bodies: list[str] | None = None) -> dict:
    """The description of a run older than the record, from its resolved case: the extent of the two geometries
    of that time, the girder from its keys; `bodies` as the particle file's walls name them, if known."""
    g = (case or {}).get("geometry", {})
    extent = None
    if g.get("type") == "flume":
        extent = [-g["tank_length"], g["flume_length"], 0.0, max(g["tank_wall_height"], g["gate_removal_height"])]
    elif g.get("type") == "tank":
        extent = [0.0, g["length"], 0.0, g["wall_height"]]
    box = None
    if g.get("girder"):
        x0, y0 = g["girder_x"], g["girder_bottom"]
        box = [x0, x0 + g["girder_width"], y0, y0 + g["girder_depth"]]
    return {"type": g.get("type"), "extent": extent, "bodies": bodies or [], "girder_box": box,
            "loaded_body": "girder" if box else None, "kinds": dict(LEGACY_KINDS)}


def from_record(record: dict, bodies: list[str] | None = None) -> dict:
    """The description in run.json's contents or an HDF5 file's attributes (where it and the case are JSON text),
    else the legacy one derived from the case they hold."""
    found = record.get(KEY)
    if found is not None:
        return json.loads(found) if isinstance(found, str) else found
    case = record.get("case")
    return legacy_description(json.loads(case) if isinstance(case, str) else case, bodies)


def of_run(run_dir: str | Path) -> dict:
    """The description of a run folder, from its run.json (the legacy one of an empty case without it)."""
    record = Path(run_dir) / "run.json"
    return from_record(json.loads(record.read_text()) if record.exists() else {})


def girder_box(description: dict) -> tuple[float, float, float, float] | None:
    """(x0, x1, y0, y1) of the girder, or None without one."""
    box = description.get("girder_box")
    return tuple(box) if box else None


def zoom_bounds(description: dict, margin: float | None = None) -> tuple[float, float, float, float] | None:
    """A window (x0, x1, y0, y1) around the girder, down to the bed, or None without one: `margin` metres up- and
    downstream and above its top, or by default 2.5 girder widths either side and up to its top plus twice its
    top's height (or 1.5 widths, if more) above the bed: (x0 - 0.25, x1 + 0.25, ., 0.24) m for the paper's
    0.10 m girder."""
    box = girder_box(description)
    if box is None:
        return None
    x0, x1, _, y1 = box
    width = x1 - x0
    side = 2.5 * width if margin is None else margin
    above = max(2 * y1, 1.5 * width) if margin is None else margin
    return x0 - side, x1 + side, -0.02 * (width + 2 * side), y1 + above
