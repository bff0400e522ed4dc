"""Output plugins of the main loop: CSV and HDF5 series, particle files and VTK, checkpoints, run.json, progress."""
from __future__ import annotations

import csv
import json
import logging
import math
import os
import platform
import time as wallclock
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import __version__, checkpoint
from .evaluation import PhaseTimers
from .hdf5io import file_attributes, temporary_name, write_particles
from .particles import WRITTEN_FIELDS
from .xdmf import write_run_collections

if TYPE_CHECKING:
    from .solver import Simulation

log = logging.getLogger("parsph")


class Cadence:
    """When an output is due, for every plugin alike: at the multiples of `interval` of simulated time counted
    from the time the run started (inf: only at the start), every `steps` steps (0: never), and every
    `wall_seconds` of wall time (None: never), whichever comes first.

    The k-th output time is origin + k interval, multiplied, not summed, so it does not drift over thousands
    of outputs; a time within a billionth of an interval counts as reached.
    """

    def __init__(self, interval: float = math.inf, steps: int = 0, wall_seconds: float | None = None) -> None:
        self.interval = interval
        self.steps = steps
        self.wall_seconds = wall_seconds
        self.origin = 0.0
        self.next_time = math.inf
        self.last_wall = 0.0

    def slack(self) -> float:
        return 1e-9 * self.interval if math.isfinite(self.interval) else 0.0

    def start(self, time: float, wall: float = 0.0) -> None:
        """Due at once (when it has an interval); the wall clock counts from `wall`."""
        self.origin = time
        self.next_time = time if math.isfinite(self.interval) else math.inf
        self.last_wall = wall

    def due(self, time: float, step: int = 0, wall: float = 0.0) -> bool:
        return (time >= self.next_time - self.slack()
                or bool(self.steps and step % self.steps == 0)
                or (self.wall_seconds is not None and wall - self.last_wall >= self.wall_seconds))

    def done(self, time: float, wall: float = 0.0) -> None:
        """The output due at `time` was written: the next is at the first multiple of the interval after it."""
        if math.isfinite(self.interval):
            k = math.floor((time - self.origin) / self.interval + 1e-9) + 1
            self.next_time = self.origin + k * self.interval
        else:
            self.next_time = math.inf
        self.last_wall = wall

    def state(self):
        return {"next_time": self.next_time, "origin": self.origin}

    def resume(self, state: dict, wall: float = 0.0) -> None:
        """Continue from state(); a checkpoint from before the origin was kept counts from its next time."""
        self.next_time = state["next_time"]
        self.origin = state.get("origin", self.next_time)
        self.last_wall = wall


class Plugin:
    """Base of the main loop's outputs: written when its `cadence` is due (by default every `interval` of
    simulated time, inf: only at start and end).

    `name` keys the plugin in the registry (see `output`) and its state in a checkpoint. A restarted run
    calls `resume(sim, state)` with what `state()` returned when the checkpoint was written, instead of
    `start(sim)`.
    """

    name = ""

    def __init__(self, interval: float = math.inf, cadence: Cadence | None = None) -> None:
        self.name = self.name or type(self).__name__
        self.cadence = cadence or Cadence(interval)

    @property
    def interval(self) -> float:
        return self.cadence.interval

    @interval.setter
    def interval(self, value: float) -> None:
        self.cadence.interval = value

    @property
    def next_time(self) -> float:
        """The next simulated time this plugin must see; the main loop shortens a step to land on it."""
        return self.cadence.next_time

    def start(self, sim: Simulation) -> None:
        self.cadence.start(sim.time, sim.wall_clock)
        self.after_step(sim)

    def state(self) -> dict:
        return self.cadence.state()

    def resume(self, sim: Simulation, state: dict) -> None:
        self.cadence.resume(state, sim.wall_clock)

    def start_or_resume(self, sim: Simulation, states: dict) -> None:
        """Resume from this plugin's entry of a checkpoint's `states`, or start if it has none."""
        # checkpoints before the plugins had names keyed their states by class name
        state = states.get(self.name, states.get(type(self).__name__))
        if state is None:
            self.start(sim)
        else:
            self.resume(sim, state)

    def after_step(self, sim: Simulation) -> None:
        if self.cadence.due(sim.time, sim.step_count, sim.wall_clock):
            self.write(sim)
            self.cadence.done(sim.time, sim.wall_clock)

    def write(self, sim: Simulation) -> None:
        pass

    def finalise(self, sim: Simulation, status: str) -> None:
        pass

    def summary(self, sim: Simulation) -> dict:
        """Figures for run.json (merged at its top level by RunRecord); none by default."""
        return {}


class CSVSeries(Plugin):
    """A time series written by rank 0 as CSV rows (flushed each row) and kept in memory for series.h5.

    On restart the CSV keeps its rows up to the checkpoint's time and continues from there.
    """

    name = ""
    columns = ()
    units = ()

    def __init__(self, out_dir, interval):
        super().__init__(interval)
        self.path = Path(out_dir) / f"{self.name}.csv"
        self.rows = []
        self.file = None

    def header(self):
        return [f"{c} [{u}]" if u else c for c, u in zip(self.columns, self.units)]

    def _open(self, sim, rows):
        if sim.domain.rank == 0:
            self.rows = rows
            self.file = open(self.path, "w", newline="")
            self.writer = csv.writer(self.file)
            self.writer.writerow(self.header())
            self.writer.writerows(["" if math.isnan(v) else f"{v:.12g}" for v in row] for row in rows)
            self.file.flush()

    def start(self, sim):
        self._open(sim, [])
        super().start(sim)

    def resume(self, sim, state):
        super().resume(sim, state)
        rows = []
        if sim.domain.rank == 0 and self.path.exists():
            with open(self.path, newline="") as f:
                rows = [[float(v) if v else math.nan for v in row] for row in list(csv.reader(f))[1:] if row]
        self._open(sim, [row for row in rows if row[0] <= sim.time * (1 + 1e-12)])

    def append(self, row):
        self.append_text([f"{v:.10g}" for v in row])

    def append_text(self, cells):
        """Write a row of formatted cells ('' for no value); the memory copy holds what the CSV holds, so
        series.h5 and a restarted run's rows agree with the file."""
        if self.file:
            self.rows.append([float(v) if v else math.nan for v in cells])
            self.writer.writerow(cells)
            self.file.flush()

    def finalise(self, sim, status):
        if self.file:
            self.file.close()


class DiagnosticsCSV(CSVSeries):
    """diagnostics.csv: t, dt, mass, energies, max speed, surge front, water and lost particle counts, and
    the water particles above the girder's top (overtopping; 0 without a girder)."""

    name = "diagnostics"
    columns = ("t", "step", "dt", "mass", "kinetic_energy", "potential_energy", "max_speed", "front_x",
               "n_water", "n_lost", "n_over_girder")
    units = ("s", "", "s", "kg/m", "J/m", "J/m", "m/s", "m", "", "", "")

    def header(self):
        return list(self.columns)

    def write(self, sim):
        d = sim.probes.global_diagnostics()
        self.append([sim.time, sim.step_count, sim.counters.last_dt] + [d[c] for c in self.columns[3:]])


class BodyForces(CSVSeries):
    """forces.csv: drag Fx (+ downstream), lift Fy (+ up) and moment Mz about the body's centroid.

    Per metre of span (N/m, N m/m) and, for Fx and Fy, in newtons for the model span; the trailing
    moving average over `window` seconds (the paper plots 0.1 s averages); and a second, independent
    estimate from the SPH-interpolated pressure integrated over the body's outline (suffix _p).
    Every row is also kept in `rows` (floats, in the order of `columns`).
    """

    name = "forces"
    columns = ("t", "Fx", "Fy", "Mz", "Fx_N", "Fy_N", "Fx_avg", "Fy_avg", "Mz_avg", "Fx_p", "Fy_p", "Mz_p")
    units = ("s", "N/m", "N/m", "N m/m", "N", "N", "N/m", "N/m", "N m/m", "N/m", "N/m", "N m/m")

    def __init__(self, out_dir, body, interval, window, span):
        # the girder's are forces.csv; another body's would be forces_BODY.csv, under its own name
        self.name = "forces" if body == "girder" else f"forces_{body}"
        super().__init__(out_dir, interval)
        self.body = body
        self.samples = max(1, int(round(window / interval)))
        self.span = span
        self.history = []

    def state(self):
        return {**super().state(), "history": self.history}

    def resume(self, sim, state):
        self.history = [tuple(h) for h in state["history"]]
        super().resume(sim, state)

    def write(self, sim):
        fx, fy, mz = sim.probes.body_forces()[sim.walls.bodies.index(self.body)]
        pressure = sim.probes.pressure_force(self.body)
        self.history.append((fx, fy, mz))
        del self.history[: -self.samples]
        recent = np.mean(self.history, axis=0)
        self.append([sim.time, fx, fy, mz, fx * self.span, fy * self.span, *recent, *pressure])


class SeriesHDF5(Plugin):
    """series.h5: the CSV series again, a group per series and a dataset per column (attribute `unit`).

    Rewritten whole (under a temporary name, then renamed) every `interval` and at the end, so it is never
    half-written; the CSV files are the row-by-row record in between.
    """

    name = "series"

    def __init__(self, out_dir, series, interval):
        super().__init__(interval)
        self.path = Path(out_dir) / "series.h5"
        self.series = list(series)

    def write(self, sim):
        if sim.domain.rank != 0:
            return
        import h5py
        tmp = temporary_name(self.path)
        with h5py.File(tmp, "w") as f:
            f.attrs.update(file_attributes(sim))
            for series in self.series:
                group = f.create_group(series.name)
                table = np.array(series.rows, float).reshape(-1, len(series.columns))
                for c, (column, unit) in enumerate(zip(series.columns, series.units)):
                    group.create_dataset(column, data=table[:, c]).attrs["unit"] = unit
        os.replace(tmp, self.path)

    def finalise(self, sim, status):
        self.write(sim)


class ParticleOutput(Plugin):
    """particles/particles_NNNNNN.h5 every `interval` (all ranks write, see parsph.hdf5io), the particles.xdmf and
    walls.xdmf collections through which ParaView reads those files as a time series, and with `vtk` also each
    rank's piece vtk/particles_NNNNNN_pRRRR.vtp, their list vtk/particles_NNNNNN.pvtp, vtk/walls_NNNNNN.vtp and
    the particles.pvd and walls.pvd series (see parsph.vtk)."""

    name = "particles"

    def __init__(self, out_dir, interval, mode, vtk):
        super().__init__(interval)
        self.out_dir = Path(out_dir)
        self.mode = mode
        self.vtk = vtk
        self.index = 0
        self.entries = []
        self.layouts = {}  # particle file -> its datasets' shapes, for the XDMF collections (parsph.xdmf)

    def _make_folder(self, sim):
        if sim.domain.rank == 0:
            (self.out_dir / "particles").mkdir(exist_ok=True)
            if self.vtk:
                (self.out_dir / "vtk").mkdir(exist_ok=True)
        sim.domain.comm.Barrier()

    def start(self, sim):
        self._make_folder(sim)
        super().start(sim)

    def state(self):
        return {**super().state(), "index": self.index, "entries": self.entries}

    def resume(self, sim, state):
        self._make_folder(sim)
        super().resume(sim, state)
        self.index = state["index"]
        # continued in another folder (restart --out), the series lists only the steps written there
        self.entries = [tuple(e) for e in state["entries"] if (self.out_dir / e[1]).exists()]

    def contents(self, sim):
        """What a particle file holds of the simulation now: this rank's rows of the written fields, and the active
        walls."""
        w = sim.walls
        active = w.active()
        walls = {"start": w.start[active], "end": w.end[active], "body": w.body[active],
                 "velocity": w.velocity[active], "body_names": json.dumps(w.bodies)}
        return {name: sim.particles.owned(name) for name in WRITTEN_FIELDS}, walls

    def write(self, sim):
        path = self.out_dir / "particles" / f"particles_{self.index:06d}.h5"
        fields, walls = self.contents(sim)
        write_particles(path, sim.domain.comm, self.mode, fields,
                        file_attributes(sim, output_index=self.index, hdf5_mode=self.mode), {"walls": walls})
        self.index += 1
        if self.vtk:
            self.write_vtk(sim.domain.comm, path, fields, walls)
        if sim.domain.rank == 0:
            self.entries.append((sim.time, str(path.relative_to(self.out_dir))))
            write_run_collections(self.out_dir, self.entries, self.layouts)
            if self.vtk:
                from .vtk import write_run_series
                write_run_series(self.out_dir, self.entries)

    def write_vtk(self, comm, path, fields, walls):
        """Every rank writes its particles (`fields`, from memory) as its piece of the particle file `path`, then
        rank 0 the .pvtp that lists them and the walls' .vtp. Collective."""
        from .vtk import finish_step, write_piece
        piece = write_piece(self.out_dir, path, comm.Get_rank(), fields)
        # the gather is the barrier: rank 0 lists the pieces once every rank has renamed its own into place
        pieces = comm.gather(piece, root=0)
        if comm.Get_rank() == 0:
            finish_step(self.out_dir, path, [name for name in pieces if name], fields, walls)


class Checkpoint(Plugin):
    """checkpoints/checkpoint_STEP.h5 every `every_steps` steps, every `every_minutes` of wall time, and when
    a stop was requested (SIGTERM, SIGINT); the newest `keep` are kept. `parsph restart FILE` continues."""

    name = "checkpoint"

    def __init__(self, out_dir, every_steps, every_minutes, keep, mode, plugins):
        wall_seconds = 60.0 * every_minutes if every_minutes else None
        super().__init__(cadence=Cadence(steps=every_steps, wall_seconds=wall_seconds))
        self.folder = Path(out_dir) / "checkpoints"
        self.keep = keep
        self.mode = mode
        self.plugins = plugins
        self.written = []

    def start(self, sim):
        self.cadence.start(sim.time, sim.wall_clock)
        # a restarted run counts the checkpoints already there among the newest `keep`
        self.written = sorted(self.folder.glob("checkpoint_*.h5"))

    def resume(self, sim, state):
        self.start(sim)

    def after_step(self, sim):
        if self.cadence.due(sim.time, sim.step_count, sim.wall_clock) or sim.stop_requested:
            self.write(sim)
            self.cadence.done(sim.time, sim.wall_clock)

    def write(self, sim):
        if sim.domain.rank == 0:
            self.folder.mkdir(exist_ok=True)
        sim.domain.comm.Barrier()
        path = self.folder / f"checkpoint_{sim.step_count:09d}.h5"
        states = {p.name: p.state() for p in self.plugins if p is not self}
        checkpoint.save(path, sim, self.mode, states)
        self.written.append(path)
        if sim.domain.rank == 0:
            for old in self.written[: -self.keep]:
                old.unlink(missing_ok=True)
        del self.written[: -self.keep]
        log.info("checkpoint %s at t = %.6g s, step %d", path, sim.time, sim.step_count)


class RunRecord(Plugin):
    """run.json: the resolved case, code version, counts, performance and every plugin's summary();
    rewritten at start and end."""

    name = "run_record"

    def __init__(self, out_dir, extra=None):
        super().__init__()
        self.path = Path(out_dir) / "run.json"
        self.extra = extra or {}

    def start(self, sim):
        self.started = wallclock.perf_counter()
        self.write_record(sim, "running")

    def resume(self, sim, state):
        self.extra["restarts"] = state.get("restarts", []) + [{"checkpoint": str(sim.restored_from), "time": sim.time,
                                                                "step": sim.step_count, "ranks": sim.domain.size}]
        self.start(sim)

    def state(self):
        return {"restarts": self.extra.get("restarts", [])}

    def after_step(self, sim):
        pass

    def write_record(self, sim, status, collective=True):
        """Rewrite run.json; `collective` False after a failure on some rank, when a reduction could hang."""
        counters = sim.counters
        lost, evaluations = (sim.domain.sum([sim.ledger.n_lost, counters.particle_evaluations]) if collective
                             else (None, None))
        own = [sim.timers.get(name, 0.0) for name in PhaseTimers.NAMES]
        slowest = sim.domain.max_all(own) if collective else [None] * len(own)
        if sim.domain.rank != 0:
            return
        import numba
        record = {
            "parsph_version": __version__, "python": platform.python_version(), "numba": numba.__version__,
            "numba_threads": numba.get_num_threads(), "ranks": sim.domain.size, "status": status,
            "case_file": sim.case.source, "case": sim.case.as_dict(), "geometry_description": sim.geometry_description,
            "derived": {"smoothing_length": sim.h, "sound_speed_c0": sim.case.sound_speed,
                        "tait_B": sim.b_eos, "repulsion_strength_D": sim.case.repulsion_strength,
                        "shifting_coefficient_A": sim.case.shifting_coefficient, "max_speed_bound": sim.case.max_speed},
            "time": sim.time, "steps": sim.step_count, "force_evaluations": counters.evaluations,
            "xsph": xsph_record(sim),
            "particles": {"water_initial": sim.ledger.n_water_initial,
                          "wall_virtual_initial": sim.ledger.n_particles_initial - sim.ledger.n_water_initial,
                          "water_lost": None if lost is None else int(lost)},
            "wall_seconds_stepping": counters.wall_seconds,
            "wall_seconds_total": wallclock.perf_counter() - self.started,
            # all ranks' particles (owned, halo and ghosts) per second of stepping
            "particle_steps_per_second": (evaluations / counters.wall_seconds if counters.wall_seconds and collective
                                          else None),
            # where this process's stepping went (a restart starts them anew): rank 0's seconds and the largest
            # over the ranks, phase by phase, as benchmark.py prints them per step
            "phase_seconds": {name: {"rank_0": mine, "slowest_rank": top}
                              for name, mine, top in zip(PhaseTimers.NAMES, own, slowest) if mine or top},
            "neighbour_list_builds": sim.evaluation.list_builds,
            **self.extra,
        }
        for plugin in sim.plugins:
            record.update(plugin.summary(sim))
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(record, indent=2))
        tmp.replace(self.path)

    def finalise(self, sim, status):
        self.write_record(sim, status, collective=status in ("completed", "blown up", "interrupted"))


# sum_j V_j W_ij (v_j - v_i) -> (1/2) (int x^2 W dA) laplacian(v) = 0.158 h^2 laplacian(v) for the 2-D cubic spline, so
# a velocity smoothing of eps per step is a kinematic viscosity 0.158 eps h^2 / dt
XSPH_VISCOSITY_FACTOR = 0.158163


def xsph_record(sim):
    """The XSPH form, its rule and the eps the steps applied, for run.json."""
    s = sim.case.sph
    low, high = sim.xsph_eps_range
    record = {"form": s.xsph, "rule": s.xsph_rule, "eps_given": s.xsph_eps,
              "eps_applied_per_step": [low, high] if low <= high else None}
    if s.xsph == "velocity" and s.xsph_rule == "scaled":
        record.update(reference_h=s.xsph_reference_h, reference_dt=s.xsph_reference_dt,
                      rule_text="eps = eps_given (dt / reference_dt) (reference_h / h)^2, each step's dt: the "
                                "velocity smoothing's diffusivity eps h^2 / dt held at the reference's",
                      eps_h2_over_dt=s.xsph_eps * s.xsph_reference_h ** 2 / s.xsph_reference_dt)
    elif s.xsph == "velocity" and sim.case.fixed_dt is not None:
        record["eps_h2_over_dt"] = s.xsph_eps * sim.h ** 2 / sim.case.fixed_dt
    if "eps_h2_over_dt" in record:
        record["kinematic_viscosity_m2_per_s"] = XSPH_VISCOSITY_FACTOR * record["eps_h2_over_dt"]
    return record


class Progress(Plugin):
    """Progress on rank 0: simulated time, step, dt, water particles, steps per second and ETA; a tqdm bar on
    a terminal, else (a batch job) a log line every `log_seconds` of wall time."""

    name = "progress"

    def __init__(self, end_time, terminal, log_seconds=60.0):
        # rank 0's own clock, not the ranks' common one: a progress line needs no reduction
        super().__init__(cadence=Cadence(wall_seconds=0.5 if terminal else log_seconds))
        self.end_time = end_time
        self.terminal = terminal
        self.bar = None

    def start(self, sim):
        if sim.domain.rank == 0 and self.terminal:
            from tqdm import tqdm
            self.bar = tqdm(total=self.end_time, unit="s(sim)", bar_format=(
                "{l_bar}{bar}| {n:.4f}/{total:.3f} s [{elapsed}<{remaining}] {postfix}"))
        self.last_wall = wallclock.perf_counter()
        self.cadence.start(sim.time, self.last_wall)
        self.last_step = sim.step_count
        self.last_time = sim.time

    def resume(self, sim, state):
        self.start(sim)

    def after_step(self, sim):
        now = wallclock.perf_counter()
        if sim.domain.rank != 0 or not self.cadence.due(sim.time, wall=now):
            return
        self.cadence.done(sim.time, now)
        elapsed = now - self.last_wall
        rate = (sim.step_count - self.last_step) / elapsed
        remaining = (self.end_time - sim.time) * elapsed / max(sim.time - self.last_time, 1e-30)
        self.last_wall, self.last_step, self.last_time = now, sim.step_count, sim.time
        water = sim.probes.latest.get("n_water", sim.ledger.n_water_initial)
        status = f"step {sim.step_count} dt {sim.counters.last_dt:.2e} water {water} {rate:.0f} steps/s"
        if self.bar is not None:
            self.bar.set_postfix_str(status, refresh=False)
            self.bar.update(sim.time - self.bar.n)
        else:
            log.info("t = %.4f / %.4g s (%.0f %%), %s, ETA %s", sim.time, self.end_time,
                     100 * sim.time / self.end_time, status, _duration(remaining))

    def finalise(self, sim, status):
        if self.bar is not None:
            self.bar.update(sim.time - self.bar.n)
            self.bar.close()


def _duration(seconds):
    minutes, seconds = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{seconds:02d}"
