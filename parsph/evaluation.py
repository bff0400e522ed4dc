"""One force evaluation: equation of state, halo, ghosts, the neighbour grid and both passes over the pairs."""
import math
import time as wallclock
from collections import defaultdict
from contextlib import contextmanager

import numba
import numpy as np

from .formulas import SUPPORT, tait_density, tait_pressure
from .interactions import KernelConstants, particle_factors, pass_one, pass_two
from .neighbours import CellGrid
from .particles import CORRECTION_FIELDS, FLUID, GHOST, STRAIN_FIELDS, WALL
from .walls import copy_from_parents, count_ghosts, fill_ghosts, mirror_tensor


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


class PhaseTimers(defaultdict):
    """Wall seconds per phase of the step, by name (benchmark.py prints them)."""

    def __init__(self):
        super().__init__(float)

    @contextmanager
    def phase(self, name):
        started = wallclock.perf_counter()
        yield
        self[name] += wallclock.perf_counter() - started


class Scratch:
    """Scratch arrays by name, reused between steps so that a step allocates nothing."""

    def __init__(self):
        self.arrays = {}

    def get(self, name, n, dtype=np.float64, shape=()):
        """An array of at least n rows (a quarter more when it must grow)."""
        array = self.arrays.get(name)
        if array is None or array.shape[0] < n:
            array = np.zeros((max(n, 16) * 5 // 4,) + shape, dtype)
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
        self.ghost_gravity_head = case.fluid.gravity if s.ghost_pressure == "hydrostatic" else 0.0
        self.grid = CellGrid(*box, SUPPORT * self.h)
        # room per particle in pass 1's neighbour table: half as much again as a lattice's neighbours in the support,
        # plus the virtual particles; widened whenever a particle has more
        self.list_room = int(1.5 * math.pi * (SUPPORT * s.h_over_dx) ** 2) + 8
        self.reaction = np.zeros((0, len(walls.bodies), 3))

    def evaluate(self, P, domain):
        """One evaluation at the current (predicted) state of the particles P; returns the rows evaluated."""
        g = self.grid
        phase = self.timers.phase
        buffer = self.scratch.get
        with phase("pressure"):
            equation_of_state(self.constants, P.n_owned, P.kind, P.rho, P.p)
        with phase("halo"):
            domain.exchange_halo(P)
        with phase("ghosts"):
            self.make_ghosts(P)
        with phase("pressure"):
            self.rho_diffused = self.diffused_density(P)
        n = P.n_total
        with phase("neighbour search"):
            g.build(P.x, P.y, n, P.kind, WALL)
        if self.wide_halo:
            sent_first, rest = np.zeros(0, np.int64), np.arange(P.n_owned + P.n_halo)
        else:
            # the rows other ranks hold as halo go first, so that their strain rates travel while the rest is
            # computed: a rank then waits only if its neighbour is late by more than the rest of pass 1
            sent_first, rest = domain.split_rows(P.n_owned)
        n_targets = len(sent_first) + len(rest)
        listed = buffer("listed", n_targets, np.int32, shape=(self.list_room,))
        n_listed = buffer("n_listed", n_targets, np.int32)
        with phase("pass 1"):
            self.pass_one(P, sent_first, listed, n_listed)
        with phase("strain exchange"):
            pending = None if self.wide_halo else domain.start_halo_update(P, self.after_pass_one)
        with phase("pass 1"):
            self.pass_one(P, rest, listed, n_listed)
        with phase("strain exchange"):
            domain.finish_halo_update(P, pending)
        with phase("pass 1"):
            most = int(n_listed[:n_targets].max(initial=0))
            while most >= self.list_room:
                # a particle has more neighbours than its row holds less the one slot pass 1 writes every
                # candidate to: widen the table and list them all again
                self.list_room = most + most // 4 + 1
                self.scratch.drop("listed")
                listed = buffer("listed", n_targets, np.int32, shape=(self.list_room,))
                self.pass_one(P, np.arange(n_targets), listed, n_listed)
                most = int(n_listed[:n_targets].max(initial=0))
        with phase("ghosts"):
            mirror_tensor(P.sxx, P.sxy, P.syy, self.ghost_parent, self.ghost_reflection, P.n_owned + P.n_halo, n)
            if self.constants.renormalise:
                mirror_tensor(P.correction_xx, P.correction_xy, P.correction_yy, self.ghost_parent,
                              self.ghost_reflection, P.n_owned + P.n_halo, n)
        reaction = buffer("reaction", n, shape=(len(self.walls.bodies), 3))
        c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy = (buffer(name, n) for name in
                                                        ("c_sound", "p_over_rho2", "tau_xx", "tau_xy", "tau_yy"))
        with phase("pass 2"):
            particle_factors(self.constants, n, P.p, P.rho, P.sxx, P.sxy, P.syy, c_sound, p_over_rho2, tau_xx, tau_xy,
                             tau_yy)
            pass_two(self.constants, P.n_owned, P.x, P.y, P.vx, P.vy, P.rho, P.m, P.kind, P.body, listed, n_listed,
                     c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy, P.correction_xx, P.correction_xy, P.correction_yy,
                     self.walls.body_centres, P.ax, P.ay, reaction)
        self.reaction = reaction
        return n

    def pass_one(self, P, rows, listed, n_listed):
        """Continuity, strain rate and XSPH sums, and the neighbour table, for the water among `rows`."""
        g = self.grid
        pass_one(self.constants, rows, P.x, P.y, P.vx, P.vy, P.rho, P.m, P.kind, g.cell_of, g.cell_start, g.order,
                 g.ncx, g.ncy, g.span, P.drho, P.sxx, P.sxy, P.syy, P.xsph_x, P.xsph_y, P.grad_c_x, P.grad_c_y,
                 P.concentration, P.density_along_shift, P.correction_xx, P.correction_xy, P.correction_yy, P.n_neigh,
                 listed, n_listed, self.rho_diffused)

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

    def make_ghosts(self, P):
        """Mirror every water particle (owned and halo) within kappa h of a wall line across that line."""
        n_src = P.n_owned + P.n_halo
        start, tangent, normal, extent, velocity, body, corners = self.walls.kernel_arrays()
        reach = self.case.sph.ghost_kappa * self.h
        counts = count_ghosts(P.x, P.y, P.kind, n_src, FLUID, start, tangent, normal, extent, corners, reach)
        offsets = np.zeros(n_src, np.int64)
        np.cumsum(counts[:-1], out=offsets[1:])
        n_ghost = int(counts.sum())
        P.reserve(n_src + n_ghost)
        self.ghost_parent = self.scratch.get("ghost_parent", n_src + n_ghost, np.int64)
        self.ghost_reflection = self.scratch.get("ghost_reflection", n_src + n_ghost, shape=(4,))
        fill_ghosts(P.x, P.y, P.vx, P.vy, P.rho, P.p, P.kind, P.body, counts, offsets, n_src, FLUID, GHOST,
                    start, tangent, normal, extent, velocity, body, corners, reach, self.ghost_parent,
                    self.ghost_reflection, self.ghost_gravity_head)
        copy_from_parents(P.arrays, self.ghost_parent, n_src, n_src + n_ghost)
        P.n_ghost = n_ghost
