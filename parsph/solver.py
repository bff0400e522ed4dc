"""The simulation: builds the particle set from a case and advances it; the main loop reads like the physics."""
from __future__ import annotations

import math
import time as wallclock
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from . import checkpoint, geometry
from .domain import Domain
from .evaluation import ForceEvaluation, PhaseTimers, Scratch
from .formulas import SUPPORT, sound_speed, tait_coefficient, tait_pressure
from .health import BlowUp, blow_up_message, water_extremes
from .integrator import drift, kick, kick_and_smooth, kick_drift_predict, shift
from .ownership import Redistribution, initial_state
from .probes import Probes
from .walls import Walls

if TYPE_CHECKING:
    from mpi4py import MPI

    from .config import Case
    from .outputs import Plugin

# the largest shift of a step, in spacings: shifting mends disorder over many steps, never jumps a particle
SHIFT_LIMIT = 0.1
# near a convex corner only a particle this crowded is shifted (see integrator.shift): at 1.2, a neighbour about
# half a spacing away, the coarse girder kept its shifting's calm forces (Fx noise 38 N/m; 1297 N/m and stacked
# particles at the girder without any shift near its corners) and the still water round a submerged girder its
# calm (lift 1.017 of the buoyancy over 0.4-0.6 s; 1.088 with every shift)
CORNER_CROWDING = 1.2
# packing's move per iteration over h^2 grad C: five of the shifting's steps at the CFL bound (5 x A 0.2 x C_cour 0.2),
# since no time passes; 2000 iterations of the 2.5 mm still tank jittered by 0.05 spacings moved it 0.29 dx rms
PACKING_LENGTH = 0.2


class Simulation:
    """Particles, walls and the step of the paper's WCSPH scheme on this rank's part of the domain."""

    def __init__(self, case: Case, comm: MPI.Comm, plugins: Sequence[Plugin] = (),
                 checkpoint_path: str | Path | None = None) -> None:
        """Build the case's initial state, or continue from a checkpoint file written by `checkpoint.save`."""
        self.case = case
        self.plugins = list(plugins)
        geo = geometry.build(case)
        self.box = geometry.domain_box(case)
        self.h = case.smoothing_length
        self.rho0 = case.fluid.rho0
        self.gamma = case.fluid.gamma
        self.b_eos = tait_coefficient(self.rho0, case.fluid.gravity, case.eos_height, self.gamma)
        self.walls = Walls(geo.segments, case.sph.spacing)
        self.geometry_description = geometry.describe(case, self.walls.bodies)
        self.timers = PhaseTimers()
        self.scratch = Scratch()
        self.evaluation = ForceEvaluation(case, self.box, self.walls, geo.surface_height, self.b_eos, self.timers,
                                          self.scratch)
        halo_depth = (2.0 if self.evaluation.wide_halo else 1.0) * SUPPORT * self.h + self.evaluation.skin
        self.domain = Domain(comm, self.box[0], self.box[1], halo_depth, 0.25 * case.sph.spacing,
                             case.parallel.cuts)
        self.probes = Probes(self)
        self.dt_bound, self.dt_bound_step = math.inf, None
        self.xsph_eps_range = (math.inf, -math.inf)  # smallest and largest eps a step of this run applied
        # stop_signalled is this rank's, set by a signal handler at any moment; stop_requested is every rank's
        # alike, set only from the health check's reduction, so that all ranks leave the loop after the same step
        self.stop_signalled = False
        self.stop_requested = False
        self.wall_started = wallclock.perf_counter()
        self.wall_clock = 0.0
        self.plugins_started = False
        self.restored_from = checkpoint_path
        state = (initial_state(case, geo, self.walls, self.b_eos, self.domain) if checkpoint_path is None
                 else checkpoint.restore(checkpoint_path, self.domain))
        self.particles, self.counters, self.ledger = state.particles, state.counters, state.ledger
        self.plugin_states = state.plugin_states
        self.redistribution = Redistribution(case, self.box, self.walls.virtual_particle_limits(), self.ledger,
                                             self.domain, self.evaluation.grid, self.timers, state.must_migrate)
        self.walls.move_to(self.time)
        if state.listed and self.evaluation.skin > 0.0:
            self.evaluation.restore_list(self.particles, self.domain, **state.listed)
        if checkpoint_path is None:
            if case.sph.packing_iterations:
                self.pack_start(geo.surface_height)
            if self.evaluation.one_pass:
                # the accelerations' viscous stress takes the strain rate an evaluation before left: the start's own
                self.evaluation.evaluate(self.particles, self.domain)
            # a checkpoint holds the accelerations that drive the next step's first kick; a fresh state has none yet
            self.evaluate()

    def pack_start(self, surface_height: float) -> None:
        """Shift the start's water at rest [sph] packing_iterations times before t = 0 (README, Schemes).

        A square lattice is the shifting's unstable order: in the run it buckles all at once (at 0.2-0.3 s in the
        2.5 mm still tank) and the still water rings. Packing lets the shifting rearrange a jittered start first,
        with no time passing: each iteration moves the water by -PACKING_LENGTH h^2 grad C under the run's limit and
        thresholds, then puts it back at rest with the start's density at its new height. The masses stay, so the
        water's mass is kept; the walls stand where they are at t = 0.
        """
        s = self.case.sph
        P = self.particles
        for iteration in range(s.packing_iterations):
            self.redistribution.update_domain(P, iteration)
            self.evaluation.evaluate(P, self.domain)
            self.shift_water(P.vx, P.vy, P.rho, PACKING_LENGTH * self.h ** 2, 0.0)
            water = P.fluid_mask()
            P.owned("rho")[water] = geometry.start_state(self.case, P.owned("y")[water], surface_height, self.b_eos)[1]
            P.owned("vx")[water] = 0.0
            P.owned("vy")[water] = 0.0
            drifted = self.domain.max_all([self.domain.drift_outside(P.owned("x"))])[0]
            self.redistribution.must_migrate |= drifted > self.domain.drift_allowed
        self.redistribution.must_migrate = True
        self.redistribution.update_domain(P, 0)

    def shift_water(self, vx, vy, rho, length: float, length_per_speed: float) -> None:
        """Move the owned water by -(length + length_per_speed |v|) grad C (integrator.shift), with the case's
        thresholds and the corner rule; `rho` takes each moved particle's density change."""
        s = self.case.sph
        P = self.particles
        shift(P.n_owned, P.kind, P.x, P.y, vx, vy, rho, P.grad_c_x, P.grad_c_y, P.concentration,
              P.density_along_shift, length, length_per_speed, SHIFT_LIMIT * s.spacing, s.shifting_concentration,
              self.walls.convex_corners(), SUPPORT * self.h, CORNER_CROWDING)

    @property
    def time(self) -> float:
        return self.counters.time

    @property
    def step_count(self) -> int:
        return self.counters.step

    def evaluate(self) -> None:
        """Accelerations, density rates and XSPH sums of the owned water at the current (predicted) state."""
        n = self.evaluation.evaluate(self.particles, self.domain)
        self.counters.evaluations += 1
        self.counters.particle_evaluations += n

    # ---- the time step ------------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance by dt with kick-drift-kick (see parsph.integrator)."""
        self.redistribution.update_domain(self.particles, self.step_count)
        P = self.particles
        n = P.n_owned
        vx_half, vy_half, rho_half = (self.scratch.get(name, n) for name in ("vx_half", "vy_half", "rho_half"))
        s = self.case.sph
        smoothing = s.xsph == "velocity"
        eps = self.case.xsph_eps_applied(dt)
        phase = self.timers.phase
        moving_eps = 0.0 if smoothing else eps
        with phase("integration"):
            if s.shifting == "fickian":
                kick(n, P.kind, P.vx, P.vy, P.rho, P.ax, P.ay, P.drho, 0.5 * dt, vx_half, vy_half, rho_half)
                drift(n, P.kind, P.x, P.y, vx_half, vy_half, P.xsph_x, P.xsph_y, moving_eps, dt)
                scale = self.case.shifting_coefficient * self.h * dt
                if s.shifting_speed == "sound_speed":
                    self.shift_water(vx_half, vy_half, rho_half, scale * self.case.sound_speed, 0.0)
                else:
                    self.shift_water(vx_half, vy_half, rho_half, 0.0, scale)
                kick(n, P.kind, vx_half, vy_half, rho_half, P.ax, P.ay, P.drho, 0.5 * dt, P.vx, P.vy, P.rho)
            else:
                kick_drift_predict(n, P.kind, P.x, P.y, P.vx, P.vy, P.rho, P.ax, P.ay, P.drho, P.xsph_x, P.xsph_y,
                                   moving_eps, dt, vx_half, vy_half, rho_half)
        self.counters.time += dt
        self.walls.move_to(self.time)
        self.evaluate()
        with phase("integration"):
            kick_and_smooth(n, P.kind, vx_half, vy_half, rho_half, P.ax, P.ay, P.drho, 0.5 * dt, P.vx, P.vy, P.rho,
                            P.xsph_x, P.xsph_y, eps if smoothing else 0.0)
        self.xsph_eps_range = (min(self.xsph_eps_range[0], eps), max(self.xsph_eps_range[1], eps))
        self.counters.step += 1
        with phase("reductions"):
            self.check_health()

    def next_dt(self) -> float:
        """The case's fixed dt, or the CFL bound (17) and the force bound, reduced over ranks (by the health
        check's reduction when it has just seen this state)."""
        if self.case.fixed_dt is not None:
            return self.case.fixed_dt
        if self.dt_bound_step == self.step_count:
            return self.dt_bound
        P = self.particles
        _, _, rho_max, a2 = water_extremes(P.n_owned, P.kind, P.vx, P.vy, P.rho, P.ax, P.ay, self.rho0)
        return self.domain.min(self.local_dt_bound(rho_max, a2))

    def local_dt_bound(self, rho_max: float, a2_max: float) -> float:
        """This rank's time-step bound from its densest water (the fastest sound) and largest acceleration."""
        time = self.case.time
        p_max = tait_pressure(rho_max, self.rho0, self.b_eos, self.gamma)
        c_max = sound_speed(p_max, rho_max, self.b_eos, self.gamma)
        dt = time.courant * self.h / c_max
        if a2_max > 0.0:
            dt = min(dt, time.force_factor * math.sqrt(self.h / math.sqrt(a2_max)))
        return dt

    def check_health(self) -> None:
        """Stop on a non-finite value or a speed above the bound; note whether migration is due."""
        P = self.particles
        speed2, rho_min, rho_max, a2 = water_extremes(P.n_owned, P.kind, P.vx, P.vy, P.rho, P.ax, P.ay, self.rho0)
        bad = not (speed2 <= self.case.max_speed ** 2) or not (rho_min > 0.0)
        # one reduction serves the health check, tells whether particles drifted far enough to migrate, gives
        # every rank the same stop request and wall clock (the slowest rank's) for checkpoints, and the next
        # step's dt (the maximum of -dt is minus the minimum)
        any_bad, drift, stop, wall, minus_dt = self.domain.max_all([
            float(bad), self.domain.drift_outside(P.owned("x")), float(self.stop_signalled),
            wallclock.perf_counter() - self.wall_started, -self.local_dt_bound(rho_max, a2)])
        self.dt_bound, self.dt_bound_step = -minus_dt, self.step_count
        self.redistribution.must_migrate = self.redistribution.must_migrate or drift > self.domain.drift_allowed
        self.stop_requested = bool(stop > 0.0)
        self.wall_clock = wall
        if any_bad > 0.0:
            raise BlowUp(blow_up_message(self, bad, rho_min))

    def run(self, until: float | None = None) -> str:
        """Step to the case's end time, calling each plugin when its output is due; returns the status.

        With `until` before the end time, the loop pauses there ("paused") without finalising the plugins, and
        a later call goes on (the benchmark times stretches of a run this way). A stop request (see
        `stop_signalled`) ends the run after the step whose health check reduced it, the same step on every rank,
        once the plugins (a checkpoint among them) have had that step.
        """
        end = self.case.time.end_time if until is None else min(until, self.case.time.end_time)
        # the shortest step the loop takes to land on an output time, and the slack in reaching one: a millionth
        # of the CFL bound at c0, whatever the end time (a fraction of end_time made 1e288 s steps of end_time = 1e300)
        tolerance = 1e-6 * self.case.time.courant * self.h / self.case.sound_speed
        if not self.plugins_started:
            for plugin in self.plugins:
                plugin.start_or_resume(self, self.plugin_states)
            self.plugins_started = True
            # the phases of the stepping alone, as counters.wall_seconds: the first evaluation (Numba's compile or
            # cache load) and the start's packing are not in them
            self.timers.clear()
        status = "completed" if end == self.case.time.end_time else "paused"
        try:
            while self.time < end - tolerance:
                dt = min(self.next_dt(), end - self.time)
                due = min((p.next_time for p in self.plugins), default=math.inf)
                if self.time + dt > due - tolerance:
                    dt = max(due - self.time, tolerance)
                started = wallclock.perf_counter()
                self.counters.last_dt = dt
                self.step(dt)
                self.counters.wall_seconds += wallclock.perf_counter() - started
                for plugin in self.plugins:
                    plugin.after_step(self)
                    if plugin.next_time <= self.time:
                        # else the next step would be shortened to land on a time already passed, forever
                        raise RuntimeError(f"output plugin {plugin.name} left its next output time at "
                                           f"{plugin.next_time:.9g} s, not after t = {self.time:.9g} s")
                if self.stop_requested:
                    status = "interrupted"
                    break
        except BaseException as err:
            status = "blown up" if isinstance(err, BlowUp) else f"stopped: {type(err).__name__}"
            raise
        finally:
            if status != "paused":
                for plugin in self.plugins:
                    plugin.finalise(self, status)
        return status
