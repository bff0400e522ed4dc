"""Output plugins called by the main loop: diagnostics CSV, run record (run.json), progress bar."""
import csv
import json
import math
import platform
import time as wallclock
from pathlib import Path

import numpy as np

from . import __version__


class Plugin:
    """Base: output due every `interval` of simulated time (inf: only at start and end)."""

    interval = math.inf

    def __init__(self):
        self.next_time = math.inf

    def start(self, sim):
        self.next_time = sim.time
        self.after_step(sim)

    def after_step(self, sim):
        if sim.time >= self.next_time - 1e-9 * max(self.interval, 1e-30):
            self.write(sim)
            while self.next_time <= sim.time + 1e-9 * max(self.interval, 1e-30):
                self.next_time += self.interval

    def write(self, sim):
        pass

    def finalise(self, sim, status):
        pass

    def summary(self, sim):
        """Figures for run.json (merged at its top level by RunRecord); none by default."""
        return {}


class DiagnosticsCSV(Plugin):
    """diagnostics.csv: t, dt, mass, energies, max speed, surge front, water and lost particle counts, and
    the water particles above the girder's top (overtopping; 0 without a girder)."""

    columns = ["t", "step", "dt", "mass", "kinetic_energy", "potential_energy", "max_speed", "front_x",
               "n_water", "n_lost", "n_over_girder"]

    def __init__(self, out_dir, interval):
        super().__init__()
        self.interval = interval
        self.path = Path(out_dir) / "diagnostics.csv"
        self.file = None
        self.last_dt = 0.0

    def start(self, sim):
        if sim.domain.rank == 0:
            self.file = open(self.path, "w", newline="")
            self.writer = csv.writer(self.file)
            self.writer.writerow(self.columns)
        super().start(sim)

    def after_step(self, sim):
        self.last_dt = sim.last_dt
        super().after_step(sim)

    def write(self, sim):
        d = sim.global_diagnostics()
        if self.file:
            self.writer.writerow([f"{sim.time:.9g}", sim.step_count, f"{self.last_dt:.6g}"]
                                 + [f"{d[c]:.10g}" if isinstance(d[c], float) else d[c] for c in self.columns[3:]])
            self.file.flush()

    def finalise(self, sim, status):
        if self.file:
            self.file.close()


class BodyForces(Plugin):
    """forces.csv: drag Fx (+ downstream), lift Fy (+ up) and moment Mz about the body's centroid.

    Per metre of span (N/m, N m/m) and, for Fx and Fy, in newtons for the model span; the trailing
    moving average over `window` seconds (the paper plots 0.1 s averages); and a second, independent
    estimate from the SPH-interpolated pressure integrated over the body's outline (suffix _p).
    Every row is also kept in `rows` (floats, in the order of `columns`).
    """

    columns = ["t", "Fx", "Fy", "Mz", "Fx_N", "Fy_N", "Fx_avg", "Fy_avg", "Mz_avg", "Fx_p", "Fy_p", "Mz_p"]
    units = ["s", "N/m", "N/m", "N m/m", "N", "N", "N/m", "N/m", "N m/m", "N/m", "N/m", "N m/m"]

    def __init__(self, out_dir, body, interval, window, span):
        super().__init__()
        self.path = Path(out_dir) / "forces.csv"
        self.body = body
        self.interval = interval
        self.samples = max(1, int(round(window / interval)))
        self.span = span
        self.history = []
        self.rows = []
        self.file = None

    def start(self, sim):
        self.index = sim.walls.bodies.index(self.body)
        if sim.domain.rank == 0:
            self.file = open(self.path, "w", newline="")
            self.writer = csv.writer(self.file)
            self.writer.writerow([f"{c} [{u}]" for c, u in zip(self.columns, self.units)])
        super().start(sim)

    def write(self, sim):
        fx, fy, mz = sim.body_forces()[self.index]
        pressure = sim.pressure_force(self.body)
        self.history.append((fx, fy, mz))
        recent = np.mean(self.history[-self.samples:], axis=0)
        del self.history[: -self.samples]
        row = [sim.time, fx, fy, mz, fx * self.span, fy * self.span, *recent, *pressure]
        self.rows.append([float(v) for v in row])
        if self.file:
            self.writer.writerow([f"{v:.9g}" for v in row])
            self.file.flush()

    def finalise(self, sim, status):
        if self.file:
            self.file.close()


class RunRecord(Plugin):
    """run.json: the resolved case, code version, counts, performance and every plugin's summary();
    rewritten at start and end."""

    def __init__(self, out_dir, extra=None):
        super().__init__()
        self.path = Path(out_dir) / "run.json"
        self.extra = extra or {}

    def start(self, sim):
        self.started = wallclock.perf_counter()
        self.write_record(sim, "running")

    def after_step(self, sim):
        pass

    def write_record(self, sim, status, collective=True):
        """Rewrite run.json; `collective` False after a failure on some rank, when a reduction could hang."""
        lost = int(sim.domain.sum([sim.n_lost])[0]) if collective else None
        if sim.domain.rank != 0:
            return
        import numba
        record = {
            "parsph_version": __version__, "python": platform.python_version(), "numba": numba.__version__,
            "numba_threads": numba.get_num_threads(), "ranks": sim.domain.size, "status": status,
            "case_file": sim.case.source, "case": sim.case.as_dict(),
            "derived": {"smoothing_length": sim.h, "sound_speed_c0": sim.case.sound_speed,
                        "tait_B": sim.b_eos, "repulsion_strength_D": sim.case.repulsion_strength,
                        "max_speed_bound": sim.case.max_speed},
            "time": sim.time, "steps": sim.step_count, "force_evaluations": sim.evaluations,
            "particles": {"water_initial": sim.n_water_initial,
                          "wall_virtual_initial": sim.n_particles_initial - sim.n_water_initial, "water_lost": lost},
            "wall_seconds_stepping": sim.wall_seconds,
            "wall_seconds_total": wallclock.perf_counter() - self.started,
            "particle_steps_per_second": sim.particle_evaluations / sim.wall_seconds if sim.wall_seconds else None,
            **self.extra,
        }
        for plugin in sim.plugins:
            record.update(plugin.summary(sim))
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(record, indent=2))
        tmp.replace(self.path)

    def finalise(self, sim, status):
        self.write_record(sim, status, collective=status in ("completed", "blown up"))


class Progress(Plugin):
    """A tqdm bar on rank 0: simulated time, step, dt, particles, steps per second."""

    def __init__(self, end_time):
        super().__init__()
        self.end_time = end_time
        self.bar = None

    def start(self, sim):
        if sim.domain.rank == 0:
            from tqdm import tqdm
            self.bar = tqdm(total=self.end_time, unit="s(sim)", bar_format=(
                "{l_bar}{bar}| {n:.4f}/{total:.3f} s [{elapsed}<{remaining}] {postfix}"))
        self.last_wall = wallclock.perf_counter()
        self.last_step = sim.step_count

    def after_step(self, sim):
        now = wallclock.perf_counter()
        if self.bar is None or now - self.last_wall < 0.5:
            return
        rate = (sim.step_count - self.last_step) / (now - self.last_wall)
        self.last_wall, self.last_step = now, sim.step_count
        self.bar.set_postfix_str(f"step {sim.step_count} dt {sim.last_dt:.2e} N {sim.particles.n_total} "
                                 f"{rate:.0f} steps/s", refresh=False)
        self.bar.update(sim.time - self.bar.n)

    def finalise(self, sim, status):
        if self.bar is not None:
            self.bar.update(sim.time - self.bar.n)
            self.bar.close()
