"""Virtual instruments: pressure probes, velocity meters and wave gauges, sampled into gauges.csv."""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .outputs import Cadence, CSVSeries

if TYPE_CHECKING:
    from .solver import Simulation

FIELDS = ["p", "vx", "vy"]  # read at every gauge point, so that one interpolation (one reduction) serves all
ON_WALL = 0.25  # spacings: a gauge point this close to a wall's surface (either side) is on that wall ...
WALL_OFFSET = 0.5  # spacings: ... and samples this far off the surface, on the water side
LEVEL_STEP = 0.25  # spacings between the sample points of a level gauge's vertical line
ARRIVAL_DEPTH = 1.0  # spacings of water at the wave gauge that mark the bore's arrival (stray particles less)


@dataclass
class Instrument:
    """One gauge of the case: its columns in gauges.csv, its sample points, and how its readings follow
    from the interpolated FIELDS (rows = points) and the water's support at those points."""

    name: str
    kind: str
    x: float  # where it stands along the flow
    interval: float
    columns: list
    points: np.ndarray  # (n, 2)
    read: Callable  # (values, support) -> one float per column


def on_wall_shift(points, walls, spacing):
    """Gauge points on a wall moved to the water side: a point within ON_WALL spacings of a wall's surface
    (and within its length) is placed WALL_OFFSET spacings off it along the wall's normal; at a corner it
    moves off each wall once (collinear segments count once). Walls as they stand at the start."""
    start = walls.start
    moved = np.array(points, float).reshape(-1, 2)
    for q, point in enumerate(moved.copy()):
        normals = []
        for s in range(len(walls.segments)):
            along = np.dot(point - start[s], walls.tangent[s])
            off = np.dot(point - start[s], walls.normal[s])
            on_wall = -1e-9 <= along <= walls.length[s] + 1e-9 and abs(off) <= ON_WALL * spacing
            if on_wall and not any(np.allclose(n, walls.normal[s]) for n in normals):
                normals.append(walls.normal[s])
                moved[q] += (WALL_OFFSET * spacing - off) * walls.normal[s]
    return moved


def water_depth(heights, fraction):
    """Water-equivalent depth on a vertical line sampled upwards at `heights`: the integral of the water
    fraction along it (trapezoidal). For a column of still water this is its depth, the surface lying
    where the fraction is 1/2; spray, air pockets and a disordered layer at the bed count by their
    volume, not by where they are. NaN when no water is in reach of the line."""
    if not np.any(fraction > 0.0):
        return math.nan
    return float(np.trapezoid(fraction, heights))


def instrument(gauge, sim):
    """The Instrument of a resolved [[gauges]] table, its points placed in the simulation's domain."""
    dx = sim.case.sph.spacing
    name = gauge.name
    if gauge.kind == "level":
        # the whole height of the domain box, not moved off the bed: the integral needs the line straight
        heights = np.arange(sim.box[2], sim.box[3] + 1e-9 * dx, LEVEL_STEP * dx)
        points = np.column_stack([np.full(len(heights), gauge.position), heights])
        return Instrument(name, gauge.kind, gauge.position, gauge.interval, [f"eta_{name} [m]"], points,
                          lambda values, support: [water_depth(heights, support)])
    if gauge.kind == "pressure_array":
        along = np.linspace(0.0, 1.0, gauge.count)[:, None]
        line = np.asarray(gauge.start, float) + along * (np.asarray(gauge.end, float) - np.asarray(gauge.start, float))
        return Instrument(name, gauge.kind, float(line[:, 0].min()), gauge.interval,
                          [f"p_{name}_{k} [Pa]" for k in range(gauge.count)], on_wall_shift(line, sim.walls, dx),
                          lambda values, support: values[:, 0].tolist())
    point = on_wall_shift([gauge.position], sim.walls, dx)
    if gauge.kind == "pressure":
        return Instrument(name, gauge.kind, gauge.position[0], gauge.interval, [f"p_{name} [Pa]"], point,
                          lambda values, support: [values[0, 0]])
    return Instrument(name, gauge.kind, gauge.position[0], gauge.interval, [f"u_{name} [m/s]", f"v_{name} [m/s]"],
                      point, lambda values, support: [values[0, 1], values[0, 2]])


class Gauges(CSVSeries):
    """gauges.csv on rank 0: `t [s]`, then each gauge's readings with their units, every gauge's interval.

    A row reads all gauges due at its time from one Probes.interpolate call (one reduction), so the
    readings do not depend on the rank count. A gauge whose interval has not come round at a row's time
    is blank in the file and NaN in `rows`; NaN in the file means no water within the kernel's reach (at
    a level gauge: of any point of its line). With the girder's BodyForces plugin as `forces`,
    summary() also gives the effective drag coefficient (see drag_coefficient).
    """

    name = "gauges"

    def __init__(self, out_dir, gauges, forces=None):
        super().__init__(out_dir, math.inf)
        self.gauges = gauges
        self.forces = forces
        self.instruments = []
        self.cadences = {}

    def _place(self, sim):
        self.instruments = [instrument(g, sim) for g in self.gauges]
        headers = [c for i in self.instruments for c in i.columns]
        self.columns = ("t", *(h.split(" [")[0] for h in headers))
        self.units = ("s", *(h.split(" [")[1].rstrip("]") for h in headers))

    def start(self, sim):
        self._place(sim)
        self.cadences = {i.interval: Cadence(i.interval) for i in self.instruments}
        for cadence in self.cadences.values():
            cadence.start(sim.time)
        super().start(sim)

    def state(self):
        return {**super().state(), "cadences": [[interval, c.state()] for interval, c in self.cadences.items()]}

    def resume(self, sim, state):
        self._place(sim)
        self.cadences = {i.interval: Cadence(i.interval) for i in self.instruments}
        # a checkpoint from before the cadences kept each interval's next time, counted from t = 0
        saved = state.get("cadences") or [[interval, {"next_time": t, "origin": 0.0}]
                                          for interval, t in state["next_due"]]
        for interval, cadence_state in saved:
            self.cadences[interval].resume(cadence_state)
        super().resume(sim, state)

    @property
    def next_time(self):
        return min((c.next_time for c in self.cadences.values()), default=math.inf)

    def after_step(self, sim):
        due = {interval for interval, c in self.cadences.items() if c.due(sim.time)}
        if not due:
            return
        self.read(sim, due)
        for interval in due:
            self.cadences[interval].done(sim.time)

    def read(self, sim, due):
        reading = [i for i in self.instruments if i.interval in due]
        points = np.concatenate([i.points for i in reading])
        values, support = sim.probes.interpolate(points[:, 0], points[:, 1], FIELDS, support=True)
        cells, first = [f"{sim.time:.9g}"], 0
        for i in self.instruments:
            if i.interval not in due:
                cells += [""] * len(i.columns)
                continue
            last = first + len(i.points)
            cells += [f"{float(v):.12g}" for v in i.read(values[first:last], support[first:last])]
            first = last
        self.append_text(cells)  # 12 digits: rank-count comparisons to 1e-9 hold

    def summary(self, sim):
        if not self.instruments:
            return {}
        points = {i.name: i.points.tolist() for i in self.instruments if i.kind != "level"}
        lines = {i.name: {"x": i.x, "from": float(i.points[0, 1]), "to": float(i.points[-1, 1]),
                          "step": LEVEL_STEP * sim.case.sph.spacing} for i in self.instruments if i.kind == "level"}
        record = {"sample_points": points, "level_lines": lines}
        drag = self.drag_coefficient(sim)
        if drag:
            record["drag"] = drag
        return {"gauges": record}

    def drag_coefficient(self, sim: Simulation) -> dict | None:
        """Effective drag coefficient C_D = Fx / (0.5 rho0 u^2 h) of the bore, per metre of span.

        Fx is the peak of the trailing moving average of the drag (forces.csv's Fx_avg over
        [output] average_window), at t_peak. h and u describe the incoming bore: the upstream wave
        gauge's depth and velocity meter's u averaged over one averaging window from the bore's arrival
        at the wave gauge (its first reading of at least ARRIVAL_DEPTH spacings), dry readings left out.
        The upstream instruments are the level gauge and the velocity meter nearest upstream of the
        girder's upstream face (largest x below it). Also recorded: h and u over the window of the peak,
        and the raw drag peak. None without a girder, forces, those instruments, or a bore reaching the
        gauge.
        """
        girder = sim.geometry_description["girder_box"]
        if girder is None:
            return None
        upstream = {kind: max((i for i in self.instruments if i.kind == kind and i.x < girder[0]),
                              key=lambda i: i.x, default=None) for kind in ("level", "velocity")}
        if self.forces is None or not self.forces.rows or None in upstream.values() or not self.rows:
            return None
        # NaN cells (dry, or not read at that row) drop out of every figure below
        table = np.array(self.rows)
        t = table[:, 0]
        eta = table[:, self.header().index(upstream["level"].columns[0])]
        u = table[:, self.header().index(upstream["velocity"].columns[0])]
        arrived = np.flatnonzero(eta >= ARRIVAL_DEPTH * sim.case.sph.spacing)
        if len(arrived) == 0:
            return None
        forces = np.array(self.forces.rows)
        columns = self.forces.columns
        t_force, fx, fx_avg = forces[:, 0], forces[:, columns.index("Fx")], forces[:, columns.index("Fx_avg")]
        window = sim.case.output.average_window
        t_arrival = t[arrived[0]]
        # a window of readings as Fx_avg averages its samples: the first one excluded
        bore_until = t_arrival + window * (1.0 - 1e-9)
        h_bore, u_bore = _mean_in(t, eta, t_arrival, bore_until), _mean_in(t, u, t_arrival, bore_until)
        peak, raw_peak = int(np.argmax(fx_avg)), int(np.argmax(fx))
        t_peak = t_force[peak]
        since = t_peak - window * (1.0 - 1e-9)
        record = {
            "rule": "C_D = Fx_avg_peak / (0.5 rho0 u_bore^2 h_bore); u_bore, h_bore: upstream gauges averaged "
                    "over the averaging window from the bore's arrival at the wave gauge, dry readings left out",
            "wave_gauge": upstream["level"].name, "velocity_meter": upstream["velocity"].name,
            "average_window": window, "arrival_depth": ARRIVAL_DEPTH * sim.case.sph.spacing,
            "bore_arrival_time": t_arrival, "h_bore": h_bore, "u_bore": u_bore,
            "t_peak": t_peak, "Fx_avg_peak": fx_avg[peak],
            "C_D": fx_avg[peak] / (0.5 * sim.rho0 * u_bore ** 2 * h_bore),
            "h_at_peak": _mean_in(t, eta, since, t_peak), "u_at_peak": _mean_in(t, u, since, t_peak),
            "t_raw_peak": t_force[raw_peak], "Fx_raw_peak": fx[raw_peak],
        }
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else
                    float(v) if isinstance(v, float) else v) for k, v in record.items()}


def _mean_in(t, values, after, until):
    """Mean of the finite values with after <= t <= until; NaN if none."""
    inside = (t >= after) & (t <= until + 1e-12) & np.isfinite(values)
    return float(np.mean(values[inside])) if np.any(inside) else math.nan
