"""Which rank owns which particles: each rank's slab of the initial set, then the domain update before each step."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import geometry
from .checkpoint import RunCounters, RunState
from .ledger import ParticleLedger
from .particles import WALL, ParticleSet

if TYPE_CHECKING:
    from .config import Case
    from .domain import Domain
    from .evaluation import PhaseTimers
    from .geometries.base import Box, Geometry
    from .neighbours import CellGrid
    from .walls import Walls

# steps between reorderings of the owned rows by cell. A reordering changes the owned rows, so the neighbour list is
# built again: every 10 steps, with the list's skin lasting 8-9 steps in condition I's bore, that made two builds in
# each 10 steps (one every 5.1). Every 50 steps the list was built every 7.8 steps there and the step took 0.86-0.89
# of its time (from a checkpoint at t = 1.44 s, 2 ranks, docs/performance.md, session 23); the walk kept its speed,
# a particle moving at most 0.6 of a spacing between reorderings
SORT_INTERVAL = 50


def initial_state(case: Case, geo: Geometry, walls: Walls, b_eos: float, domain: Domain) -> RunState:
    """The state a run starts from without a checkpoint: this rank's slab of the case's initial particles (the
    cuts balanced over them), zero counters and the ledger of the whole initial set; migration is due."""
    positions = geometry.initial_positions(case, geo, walls)
    x, _, kind = positions
    ledger = ParticleLedger.of_initial_set(kind, np.arange(len(x)))
    domain.balance_cuts(x, kind)
    # every rank lays out the whole initial set (cheap, deterministic) and builds the particles of its own slab
    mine = geometry.initial_columns(case, geo, walls, b_eos, positions, domain.owner(x) == domain.rank)
    return RunState(ParticleSet.of_rows(mine), RunCounters(), ledger, plugin_states={}, must_migrate=True)


class Redistribution:
    """The domain update before each step: drop the water that left the domain box, re-cut the slabs every
    `rebalance_interval` steps, hand particles to their owners when due, keep the owned rows sorted by cell."""

    def __init__(self, case: Case, box: Box, virtual_limits: np.ndarray, ledger: ParticleLedger, domain: Domain,
                 grid: CellGrid, timers: PhaseTimers, must_migrate: bool) -> None:
        self.rebalance_interval = case.parallel.rebalance_interval
        self.measured_balance = case.parallel.balance == "measured"
        # the busy seconds at the last re-cut of a measured balance; None until its first
        self.busy_at_cut = None
        self.check_interval = case.parallel.check_interval
        self.box = box
        self.virtual_limits = virtual_limits
        self.ledger = ledger
        self.domain = domain
        self.grid = grid
        self.timers = timers
        # due after a rebalance, a restore onto another rank count, or when the health check saw particles drift
        # too far out of their slab
        self.must_migrate = must_migrate

    def update_domain(self, P: ParticleSet, step: int) -> None:
        """Make P this rank's owned rows at the start of step `step`, without halo or ghosts."""
        self.ledger.remove_escaped(P, self.box, self.virtual_limits)
        phase = self.timers.phase
        if self.rebalance_interval and step % self.rebalance_interval == 0:
            with phase("rebalance"):
                self.rebalance(P)
        with phase("migration"):
            if self.must_migrate:
                self.domain.migrate(P)
                self.must_migrate = False
            if self.check_interval and step % self.check_interval == 0:
                self.ledger.check(self.domain, P, step)
        with phase("sort by cell"):
            if step % SORT_INTERVAL == 0:
                P.permute_owned(self.grid.sorted_by_cell(P.x, P.y, P.n_owned, P.kind, WALL))
        P.n_halo = P.n_ghost = 0

    def rebalance(self, P: ParticleSet) -> None:
        """Re-cut the slabs for equal water, or by the rates measured since the last re-cut. A measured balance has
        no rates at its first re-cut and keeps the cuts it started with: the initial set's equal water, or a
        checkpoint's cuts, which its run had measured."""
        busy = self.timers.busy_seconds
        if not self.measured_balance:
            self.domain.balance_cuts(P.owned("x"), P.owned("kind"))
            self.must_migrate = True
        elif self.busy_at_cut is not None:
            self.domain.balance_cuts(P.owned("x"), P.owned("kind"), busy - self.busy_at_cut)
            self.must_migrate = True
        self.busy_at_cut = busy
