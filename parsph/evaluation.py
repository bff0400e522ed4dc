"""One force evaluation: equation of state, halo, ghosts, the neighbour grid and the candidates' table (kept within a
skin), and both passes over the pairs."""
import math
import time as wallclock
from collections import defaultdict
from contextlib import contextmanager

import numba
import numpy as np

from .formulas import SUPPORT, tait_density, tait_pressure
from .interactions import KernelConstants, one_pass, particle_factors, pass_one, pass_two
from .memory import staggered_zeros
from .neighbours import ROW_INDEX, CellGrid, largest_displacement, list_candidates
from .particles import CORRECTION_FIELDS, FLUID, GHOST, HALO_FIELDS, STRAIN_FIELDS, WALL
from .walls import assign_ghosts, copy_from_parents, count_ghosts, mirror_tensor, place_ghosts


@numba.njit(parallel=True, fastmath=True, cache=True)
def equation_of_state(constants, n, kind, rho, p):
    rho0 = constants.rho0
    b = constants.b_eos
    gamma = constants.gamma
    for i in numba.prange(n):
        if kind[i] == FLUID:
            p[i] = tait_pressure(rho[i], rho0, b, gamma)


@numba.njit(parallel=True, fastmath=True, cache=True)
def dynamic_density(n, kind, y, rho, rho0, b, gamma, gravity, surface, out):
    """Each water particle's density less the hydrostatic density at its height below `surface` (Tait)."""
    for i in numba.prange(n):
        if kind[i] == FLUID:
            out[i] = rho[i] - tait_density(rho0 * gravity * (surface - y[i]), rho0, b, gamma)


def longest_row(n_table, n):
    """The most candidates listed in one of the first n rows (water and the rest together). Adding the two columns
    takes 0.04 ms for 49 000 rows, where a sum along the rows' axis took 1.0 ms."""
    return int((n_table[:n, 0] + n_table[:n, 1]).max(initial=0))


class PhaseTimers(defaultdict):
    """Wall seconds per phase of the step, by name (benchmark.py prints them, run.json records them), and the seconds
    this rank has been busy, which the measured balance reads (`busy_seconds`, kept when the phases are cleared)."""

    NAMES = ("neighbour search", "pass 1", "pass 2", "pass 1 and 2", "ghosts", "halo", "strain exchange", "migration",
             "rebalance", "sort by cell", "integration", "pressure", "reductions")
    # the phases that talk to other ranks, and so wait for the slowest: not this rank's own work
    COMMUNICATING = frozenset(("halo", "strain exchange", "migration", "rebalance", "reductions"))

    def __init__(self):
        super().__init__(float)
        self.busy_seconds = 0.0

    @contextmanager
    def phase(self, name):
        started = wallclock.perf_counter()
        yield
        seconds = wallclock.perf_counter() - started
        self[name] += seconds
        if name not in self.COMMUNICATING:
            self.busy_seconds += seconds


class Scratch:
    """Scratch arrays by name, reused between steps so that a step allocates nothing."""

    def __init__(self):
        self.arrays = {}

    def get(self, name, n, dtype=np.float64, shape=()):
        """An array of at least n rows (a quarter more when it must grow)."""
        array = self.arrays.get(name)
        if array is None or array.shape[0] < n:
            array = staggered_zeros((max(n, 16) * 5 // 4,) + shape, dtype)
            self.arrays[name] = array
        return array

    def drop(self, name):
        self.arrays.pop(name, None)


class ForceEvaluation:
    """Accelerations, density rates and XSPH sums of a rank's water, with what the probes read afterwards: the
    neighbour grid and each owned row's share of the reaction on every wall body."""

    def __init__(self, case, box, walls, surface_height, b_eos, timers, scratch):
        s = case.sph
        self.case = case
        self.walls = walls
        self.surface_height = surface_height
        self.h = case.smoothing_length
        self.constants = KernelConstants.of_case(case, b_eos)
        self.timers = timers
        self.scratch = scratch
        # a wide halo holds every neighbour of the halo rows that owned rows read, so their strain is computed here
        self.wide_halo = case.parallel.strain_halo == "wide"
        self.after_pass_one = tuple(name for name in STRAIN_FIELDS
                                    if self.constants.renormalise or name not in CORRECTION_FIELDS)
        # one walk over the pairs with the viscous stress of the previous evaluation's strain rate, which the halo
        # then carries with the positions; or two, the strain rate between them
        self.one_pass = s.viscous_strain == "previous"
        self.halo_fields = HALO_FIELDS + (self.after_pass_one if self.one_pass else ())
        self.ghost_gravity_head = case.fluid.gravity if s.ghost_pressure == "hydrostatic" else 0.0
        self.ghost_reach = s.ghost_kappa * self.h
        # the candidates' table kept within a skin (0: the neighbours listed every evaluation), and what it was built
        # from
        self.skin = case.parallel.neighbour_skin * s.spacing
        self.list_layout = None
        self.list_positions = (np.zeros(0), np.zeros(0))
        self.list_time = 0.0
        self.list_builds = 0
        # the walls' fastest travel and fastest travel along their normals: their velocities are the run's
        speeds = walls.velocity
        self.wall_speed = float(np.max(np.hypot(speeds[:, 0], speeds[:, 1]), initial=0.0))
        self.wall_normal_speed = float(np.max(np.abs(np.sum(speeds * walls.normal, axis=1)), initial=0.0))
        self.grid = CellGrid(*box, SUPPORT * self.h + self.skin)
        # room per particle in the candidates' table: a fifth more than a lattice's candidates, plus three virtual
        # particles, widened whenever a particle has more. The benchmark's dam break at h = 1.3 dx listed at most 28
        # candidates a particle (room 32), at h = dx 18 (room 21)
        self.candidate_room = int(1.2 * math.pi * (SUPPORT * s.h_over_dx + case.parallel.neighbour_skin) ** 2) + 3
        self.candidates, self.n_candidates = np.zeros((0, 1), ROW_INDEX), np.zeros((0, 2), np.int32)
        self.reaction = np.zeros((0, len(walls.bodies), 3))

    def evaluate(self, P, domain):
        """One evaluation at the current (predicted) state of the particles P; returns the rows evaluated."""
        phase = self.timers.phase
        buffer = self.scratch.get
        with phase("pressure"):
            equation_of_state(self.constants, P.n_owned, P.kind, P.rho, P.p)
        with phase("neighbour search"):
            moved = self.largest_travel(P)
        with phase("reductions"):
            # every rank builds when one must (a change of one rank's rows is not seen by the others): the pairs
            # across a cut are listed on both sides
            rebuild = self.skin == 0.0 or domain.max(moved) > 0.5 * self.skin
        self.gather_neighbours(P, domain, rebuild)
        n = P.n_total
        with phase("pressure"):
            self.rho_diffused = self.diffused_density(P)
            self.volume = buffer("volume", n)
            np.divide(P.m[:n], P.rho[:n], out=self.volume[:n])
        if self.one_pass:
            with phase("ghosts"):
                self.mirror_strain(P)
            with phase("pressure"):
                self.particle_factors(P)
            with phase("pass 1 and 2"):
                self.both_passes(P)
            return n
        if self.wide_halo:
            sent_first, rest = np.zeros(0, np.int64), np.arange(P.n_owned + P.n_halo)
        else:
            # the rows other ranks hold as halo go first, so that their strain rates travel while the rest is
            # computed: a rank then waits only if its neighbour is late by more than the rest of pass 1
            sent_first, rest = domain.split_rows(P.n_owned)
        with phase("pass 1"):
            self.pass_one(P, sent_first)
        with phase("strain exchange"):
            pending = None if self.wide_halo else domain.start_halo_update(P, self.after_pass_one)
        with phase("pass 1"):
            self.pass_one(P, rest)
        with phase("strain exchange"):
            domain.finish_halo_update(P, pending)
        with phase("ghosts"):
            self.mirror_strain(P)
        with phase("pass 2"):
            self.particle_factors(P)
            self.pass_two(P)
        return n

    def mirror_strain(self, P):
        """Each ghost row's strain rate (and gradient correction) as its parent's, mirrored."""
        n_src, n = P.n_owned + P.n_halo, P.n_total
        mirror_tensor(P.sxx, P.sxy, P.syy, self.ghost_parent, self.ghost_reflection, n_src, n)
        if self.constants.renormalise:
            mirror_tensor(P.correction_xx, P.correction_xy, P.correction_yy, self.ghost_parent, self.ghost_reflection,
                          n_src, n)

    def gather_neighbours(self, P, domain, rebuild):
        """The halo and ghost rows, and with `rebuild` the grid and the list: chosen afresh from the particles'
        places now, or else the rows of the last build with their values now."""
        phase = self.timers.phase
        with phase("halo"):
            if rebuild:
                domain.exchange_halo(P, self.halo_fields)
            else:
                domain.refresh_halo(P, self.halo_fields)
        with phase("ghosts"):
            self.make_ghosts(P, rebuild)
        if rebuild:
            with phase("neighbour search"):
                self.grid.build(P.x, P.y, P.n_total, P.kind, WALL)
                self.build_list(P)
            if self.skin > 0.0:
                with phase("ghosts"):
                    self.place_ghosts(P, park=True)

    def largest_travel(self, P):
        """How far this rank's pairs may have closed in since the list was built, against half the skin: infinite
        without a skin or once the owned rows have changed (migration, reordering, removal), since the list must then
        be built again; the largest over the ranks decides.

        A pair's distance changes by at most the two ends' displacements, and a ghost's by its parent's plus twice
        its wall's motion along the normal; a wall's motion along itself moves where its ghosts begin. So the
        list holds while max(the largest displacement + the walls' largest normal travel, the walls' largest
        travel) stays within half the skin; a parent's distance from its wall line, or its foot's place along it,
        then moves by less than the skin, the margin of the ghost rows assigned with the list.
        """
        if self.skin == 0.0 or self.list_layout != P.layout:
            return math.inf
        elapsed = abs(self.walls.time - self.list_time)
        x_before, y_before = self.list_positions
        return max(largest_displacement(P.n_owned, P.x, P.y, x_before, y_before) + self.wall_normal_speed * elapsed,
                   self.wall_speed * elapsed)

    def build_list(self, P):
        """Each target's candidate neighbours within the reach plus the skin (the neighbours themselves without a
        skin), from the grid just built, and the positions and wall time they were listed at."""
        g = self.grid
        n_rows = P.n_owned + (P.n_halo if self.wide_halo else 0)
        while True:
            table = self.scratch.get("candidates", n_rows, ROW_INDEX, shape=(self.candidate_room,))
            if table.size > np.iinfo(ROW_INDEX).max:
                raise OverflowError(f"a rank's candidates' table of {table.size} entries exceeds the "
                                    f"{np.iinfo(ROW_INDEX).max} that its {np.dtype(ROW_INDEX).name} positions reach: "
                                    f"run on more ranks")
            n_table = self.scratch.get("n_candidates", n_rows, np.int32, shape=(2,))
            list_candidates(n_rows, P.x, P.y, P.kind, FLUID, WALL, SUPPORT * self.h + self.skin,
                            self.constants.r0 + self.skin, g.cell_of, g.cell_start, g.order, g.ncx, g.ncy, g.span,
                            table, n_table)
            most = longest_row(n_table, n_rows)
            if most < self.candidate_room:
                break
            self.candidate_room = most + most // 4 + 1
            self.scratch.drop("candidates")
        self.candidates, self.n_candidates = table, n_table[:n_rows]
        x_before = self.scratch.get("x_listed", P.n_owned)
        y_before = self.scratch.get("y_listed", P.n_owned)
        x_before[: P.n_owned] = P.x[: P.n_owned]
        y_before[: P.n_owned] = P.y[: P.n_owned]
        self.list_positions = (x_before, y_before)
        self.list_time = self.walls.time
        self.list_layout = P.layout
        self.list_builds += 1

    def list_state(self, P):
        """What a checkpoint keeps of the neighbour list, with its wall time `list_time`: the owned rows' places it
        was built at, while it is the list of these rows ({} without a skin or before a build)."""
        if self.skin == 0.0 or self.list_layout != P.layout:
            return {}
        x_before, y_before = self.list_positions
        return {"listed_x": x_before[: P.n_owned], "listed_y": y_before[: P.n_owned]}

    def restore_list(self, P, domain, listed_x, listed_y, listed_time):
        """Build the list (with the halo, ghost rows and grid) as the run that wrote a checkpoint built it, from
        the owned rows' places of `list_state` and its wall time, then put the particles and walls back at now
        (collective). The continued run then takes the same pairs in the same order as the run going on: a list
        built afresh at the restart would sum them in another order, and the runs would part in the round-off."""
        x_now, y_now, time_now = P.owned("x").copy(), P.owned("y").copy(), self.walls.time
        P.owned("x")[:] = listed_x
        P.owned("y")[:] = listed_y
        self.walls.move_to(listed_time)
        self.gather_neighbours(P, domain, rebuild=True)
        P.owned("x")[:] = x_now
        P.owned("y")[:] = y_now
        self.walls.move_to(time_now)

    def pass_one(self, P, rows):
        """Continuity, strain rate and XSPH sums for the water among `rows`."""
        pass_one(self.constants, rows, P.x, P.y, P.vx, P.vy, P.rho, P.m, self.volume, P.kind, self.candidates,
                 self.n_candidates, P.drho, P.sxx, P.sxy, P.syy, P.xsph_x, P.xsph_y, P.grad_c_x, P.grad_c_y,
                 P.concentration, P.density_along_shift, P.correction_xx, P.correction_xy, P.correction_yy, P.n_neigh,
                 self.rho_diffused)

    def particle_factors(self, P):
        """Every row's sound speed, p / rho^2 and viscous stress over rho^2 (interactions.particle_factors), and the
        rows of the reaction on the wall bodies, for the walk that gives the accelerations."""
        n = P.n_total
        buffer = self.scratch.get
        self.factors = tuple(buffer(name, n) for name in ("c_sound", "p_over_rho2", "tau_xx", "tau_xy", "tau_yy"))
        particle_factors(self.constants, n, P.p, P.rho, P.sxx, P.sxy, P.syy, *self.factors)
        self.reaction = buffer("reaction", n, shape=(len(self.walls.bodies), 3))

    def pass_two(self, P):
        """Accelerations of the owned water, and each owned row's share of the reaction on every wall body, over their
        candidates, from the factors of particle_factors."""
        pass_two(self.constants, P.n_owned, P.x, P.y, P.vx, P.vy, P.rho, P.m, P.kind, P.body, self.candidates,
                 self.n_candidates, *self.factors, P.correction_xx, P.correction_xy, P.correction_yy,
                 self.walls.body_centres, P.ax, P.ay, self.reaction)

    def both_passes(self, P):
        """pass_one's sums and pass_two's accelerations of the owned water in one walk (interactions.one_pass), with
        the viscous stress of the strain rate the rows held before it."""
        one_pass(self.constants, P.n_owned, P.x, P.y, P.vx, P.vy, P.rho, P.m, self.volume, P.kind, P.body,
                 self.candidates, self.n_candidates, *self.factors, P.drho, P.sxx, P.sxy, P.syy, P.xsph_x, P.xsph_y,
                 P.grad_c_x, P.grad_c_y, P.concentration, P.density_along_shift, P.correction_xx, P.correction_xy,
                 P.correction_yy, P.n_neigh, self.rho_diffused, self.walls.body_centres, P.ax, P.ay, self.reaction)

    def diffused_density(self, P):
        """What the density diffusion evens out: the density ('molteni', and 'none', where it is not read), or
        its part above the hydrostatic ('fourtakas'). A ghost carries its parent's, so nothing diffuses through
        a wall, and the flux from a particle to a ghost of another is the opposite of the one from that other
        to the first's ghost: the mirror pairs cancel in the water's sum."""
        if self.case.sph.density_diffusion != "fourtakas":
            return P.rho
        n_sources, n = P.n_owned + P.n_halo, P.n_total
        out = self.scratch.get("rho_dynamic", n)
        c = self.constants
        dynamic_density(n_sources, P.kind, P.y, P.rho, c.rho0, c.b_eos, c.gamma, self.case.fluid.gravity,
                        self.surface_height, out)
        out[n_sources:n] = out[self.ghost_parent[n_sources:n]]
        return out

    def make_ghosts(self, P, assign):
        """Mirror every water particle (owned and halo) within kappa h of a wall line across that line.

        With `assign`, the ghost rows are chosen afresh: each (parent, wall line) that mirrors now, or, with a
        skin, that may before the list is next built, all placed where their mirror images are, so that the list
        has them as candidates wherever they mirror in its lifetime (`place_ghosts(P, park=True)` then parks the
        inactive ones). Otherwise the rows of the last assignment are placed again from their parents, the
        inactive ones parked."""
        n_src = P.n_owned + P.n_halo
        if assign:
            start, tangent, normal, extent, _, _, corners = self.walls.kernel_arrays()
            margin = self.skin
            counts = count_ghosts(P.x, P.y, P.kind, n_src, FLUID, start, tangent, normal, extent, corners,
                                  self.ghost_reach, margin)
            offsets = np.zeros(n_src, np.int64)
            np.cumsum(counts[:-1], out=offsets[1:])
            n_ghost = int(counts.sum())
            P.reserve(n_src + n_ghost)
            self.ghost_parent = self.scratch.get("ghost_parent", n_src + n_ghost, ROW_INDEX)
            self.ghost_lines = (self.scratch.get("ghost_first_line", n_src + n_ghost, np.int64),
                                self.scratch.get("ghost_second_line", n_src + n_ghost, np.int64))
            self.ghost_reflection = self.scratch.get("ghost_reflection", n_src + n_ghost, shape=(4,))
            assign_ghosts(P.x, P.y, P.kind, counts, offsets, n_src, FLUID, start, tangent, normal, extent, corners,
                          self.ghost_reach, margin, self.ghost_parent, *self.ghost_lines)
            self.n_ghost = n_ghost
        P.n_ghost = self.n_ghost
        self.place_ghosts(P, park=not assign and self.skin > 0.0)
        copy_from_parents(P.arrays, self.ghost_parent, n_src, P.n_total)

    def place_ghosts(self, P, park):
        """Each ghost row at its parent's mirror image now; with `park`, the rows whose line does not mirror the
        parent now out of every reach."""
        start, tangent, normal, extent, velocity, body, corners = self.walls.kernel_arrays()
        place_ghosts(P.x, P.y, P.vx, P.vy, P.rho, P.p, P.kind, P.body, P.n_owned + P.n_halo, P.n_total,
                     self.ghost_parent, *self.ghost_lines, GHOST, WALL, start, tangent, normal, extent, velocity, body,
                     corners, self.ghost_reach, park, self.ghost_reflection, self.ghost_gravity_head)
