"""Slab decomposition along x: migration, halo exchange, rebalancing and reductions over mpi4py.

The only solver module that talks to the communicator, which is passed in. Every rank owns the
particles with cuts[rank] <= x < cuts[rank + 1]; on one rank every exchange is empty and every
reduction returns its input, through the same calls. Halo and migration traffic goes only to the
"partners", the ranks whose slabs lie within the halo's reach (the two neighbours, or more past slabs
narrower than the reach or empty), over a neighbourhood collective on a graph communicator: a step's
messages do not grow with the rank count.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from mpi4py import MPI

from .particles import FIELDS, FLUID, HALO_FIELDS, STRAIN_FIELDS, ParticleSet

# a wall particle is never a target and only water within 2h scans it: in the benchmark's dam break at 20 000
# particles, wall particles were 0.7 % of the candidates the water scanned, and most of the floor is far from
# any water. At a weight of 0.25 the rank holding the long floor got 1.5 % less water than its share.
WALL_WORK = 0.05
HISTOGRAM_BINS = 16384
# a measured balance (Domain.balance_cuts): the weight of the rates before in its running average, and the most a
# re-cut moves any rank's share of the whole work
RATE_MEMORY = 0.75
SHARE_STEP = 0.02


class DecompositionError(RuntimeError):
    """Particles were lost or duplicated between ranks."""


class Domain:
    """This rank's slab of the flume and the collective operations the solver needs."""

    def __init__(self, comm: MPI.Comm, x_min: float, x_max: float, kernel_reach: float, skin: float,
                 fixed_cuts: Sequence[float] = ()) -> None:
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        self.x_min = float(x_min)
        self.x_max = float(x_max)
        # halo copies reach `skin` beyond the kernel, so owned particles may drift up to skin / 2 out of
        # their slab before they must migrate (from either side of a cut)
        self.reach = float(kernel_reach + skin)
        self.drift_allowed = 0.5 * float(skin)
        self.fixed_cuts = tuple(fixed_cuts)
        # each rank's measured rate (work per busy second), smoothed over the re-cuts of a measured balance
        self.rates = None
        if self.fixed_cuts and len(self.fixed_cuts) != self.size - 1:
            raise ValueError(f"[parallel] cuts has {len(self.fixed_cuts)} values; {self.size} ranks need "
                             f"{self.size - 1}")
        self.cuts = np.concatenate([[-np.inf], np.linspace(x_min, x_max, self.size + 1)[1:-1], [np.inf]])
        if self.fixed_cuts:
            self.cuts[1:-1] = self.fixed_cuts
        self.partners = np.zeros(0, np.int64)
        self.neighbourhood = None
        self._find_partners()
        self._halo_send = np.zeros(0, np.int64)
        self._halo_counts = np.zeros(0, np.int64)
        self._halo_recv_counts = np.zeros(0, np.int64)

    def set_cuts(self, cuts: np.ndarray) -> None:
        """Take these cuts (e.g. a checkpoint's); collective, like every change of the cuts."""
        self.cuts[:] = cuts
        self._find_partners()

    def _find_partners(self):
        """The other non-empty slabs less than `reach` away from this one, and a graph communicator linking
        each rank with them (collective). An empty slab has no partners: it needs no halo, and only a
        migration after a re-cut (which goes to all ranks) can hand it particles."""
        if self.size == 1:
            return
        lo, hi = self.cuts[:-1], self.cuts[1:]
        me = self.rank
        gap = np.maximum(np.maximum(lo - hi[me], lo[me] - hi), 0.0)
        near = (gap <= self.reach) & (lo < hi) & (lo[me] < hi[me])
        near[me] = False
        partners = np.flatnonzero(near)
        if self.neighbourhood is not None and np.array_equal(partners, self.partners):
            return
        if self.neighbourhood is not None:
            self.neighbourhood.Free()
        self.partners = partners
        ranks = [int(r) for r in partners]
        self.neighbourhood = self.comm.Create_dist_graph_adjacent(ranks, ranks, reorder=False)

    # ---- ownership ----------------------------------------------------------------------------------
    def owner(self, x: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.cuts[1:-1], x, side="right")

    def work(self, kind: np.ndarray) -> np.ndarray:
        return np.where(kind == FLUID, 1.0, WALL_WORK)

    def balance_cuts(self, x: np.ndarray, kind: np.ndarray, busy_seconds: float | None = None) -> None:
        """Cuts at the quantiles of work, from one all-reduced histogram of x (the same on every rank): equal shares,
        or with `busy_seconds` (the seconds this rank worked since the last cut) shares in proportion to the ranks'
        rates, work per busy second (a running average over the re-cuts), each share moved by at most SHARE_STEP of
        the whole work from the share the rank holds. A rank whose rate is unknown (no work, or no time measured) is
        given the mean of the others'; equal shares if none is known."""
        if self.size == 1 or self.fixed_cuts:
            return
        edges = np.linspace(self.x_min, self.x_max, HISTOGRAM_BINS + 1)
        weights = self.work(kind)
        local, _ = np.histogram(np.clip(x, self.x_min, self.x_max), bins=edges, weights=weights)
        cumulative = np.cumsum(self.sum(local))
        ends, whole = np.arange(1, self.size), self.size
        if busy_seconds is not None:
            mine = np.zeros((2, self.size))
            mine[:, self.rank] = weights.sum(), busy_seconds
            work, seconds = self.sum(mine)
            known = (work > 0.0) & (seconds > 0.0)
            if known.any():
                rates = np.divide(work, seconds, out=np.zeros(self.size), where=known)
                rates[~known] = rates[known].mean()
                # a quarter the last interval's rate, three quarters the rates before: a core slowed for a few dozen
                # steps (seen on these shared machines, where one interval's rates scattered by a few per cent)
                # then moves the cut a quarter as far, while a lasting difference is followed within a few re-cuts
                if self.rates is not None:
                    rates = RATE_MEMORY * self.rates + (1.0 - RATE_MEMORY) * rates
                self.rates = rates
                # one misleading interval (a core slowed for 50 steps once took a rank from 49 000 to 43 000 water)
                # then costs at most a few per cent until the next re-cut
                held = work / work.sum()
                shares = np.clip(rates / rates.sum(), held - SHARE_STEP, held + SHARE_STEP)
                ends, whole = np.cumsum(shares)[:-1], shares.sum()
        self.cuts[1:-1] = edges[1:][np.searchsorted(cumulative, cumulative[-1] * ends / whole)]
        self._find_partners()

    def load_ratio(self, kind: np.ndarray) -> float:
        """Busiest rank's work over the mean work."""
        loads = np.zeros(self.size)
        loads[self.rank] = self.work(kind).sum()
        loads = self.sum(loads)
        return float(loads.max() / loads.mean()) if loads.mean() > 0 else 1.0

    # ---- particle exchanges -------------------------------------------------------------------------
    def _exchange(self, buffer, send_counts, recv_counts=None, wait=True, everyone=False):
        """Rows of a float64 (n, k) buffer grouped by destination, to the partners (send_counts has one entry
        per partner) or, with `everyone`, to all ranks (one per rank) by Alltoallv; the receive counts are
        exchanged first unless given. With wait=False the transfer is only started: returns the receive
        buffer (filled once the returned request completes) and the request."""
        comm = self.comm if everyone else self.neighbourhood
        if recv_counts is None:
            recv_counts = np.zeros(len(send_counts), np.int64)
            if everyone:
                comm.Alltoall(send_counts, recv_counts)
            else:
                comm.Neighbor_alltoall(send_counts, recv_counts)
        k = buffer.shape[1]
        received = np.empty((int(recv_counts.sum()), k))
        send_displ = (np.cumsum(send_counts) - send_counts) * k
        recv_displ = (np.cumsum(recv_counts) - recv_counts) * k
        send = [np.ascontiguousarray(buffer), send_counts * k, send_displ, MPI.DOUBLE]
        recv = [received, recv_counts * k, recv_displ, MPI.DOUBLE]
        if not wait:
            start = comm.Ialltoallv if everyone else comm.Ineighbor_alltoallv
            return received, (start(send, recv), send)
        (comm.Alltoallv if everyone else comm.Neighbor_alltoallv)(send, recv)
        return received, recv_counts

    def migrate(self, particles: ParticleSet) -> None:
        """Hand every owned particle outside this rank's slab to its owner, all fields, ids kept.

        Particles that drifted out of their slab go to a partner; after a re-cut they may belong anywhere, and
        then (all ranks decide together) the exchange goes to all ranks."""
        if self.size == 1:
            return
        P = particles
        owner = self.owner(P.owned("x"))
        leaving = np.flatnonzero(owner != self.rank)
        leaving = leaving[np.argsort(owner[leaving], kind="stable")]
        destinations = owner[leaving]
        everyone = self.comm.allreduce(int(not np.all(np.isin(destinations, self.partners))), op=MPI.MAX) > 0
        if everyone:
            send_counts = np.bincount(destinations, minlength=self.size).astype(np.int64)
        else:
            send_counts = np.bincount(np.searchsorted(self.partners, destinations),
                                      minlength=len(self.partners)).astype(np.int64)
        names = list(FIELDS)
        buffer = np.stack([P.owned(name)[leaving].astype(np.float64) for name in names], axis=1).reshape(-1, len(names))
        received, _ = self._exchange(buffer, send_counts, everyone=everyone)
        keep = np.ones(P.n_owned, bool)
        keep[leaving] = False
        P.keep_owned(keep)
        P.add_owned(**{name: received[:, c].astype(FIELDS[name].dtype) for c, name in enumerate(names)})

    def exchange_halo(self, particles: ParticleSet, names: Sequence[str] = HALO_FIELDS) -> None:
        """Append copies of the partners' owned particles within `reach` of this rank's slab as halo rows, with the
        named fields."""
        P = particles
        P.n_halo = P.n_ghost = 0
        if self.size == 1:
            return
        x = P.owned("x")
        sends = [np.flatnonzero((x >= self.cuts[other] - self.reach) & (x < self.cuts[other + 1] + self.reach))
                 for other in self.partners]
        self._halo_send = np.concatenate(sends) if sends else np.zeros(0, np.int64)
        self._halo_counts = np.array([len(near) for near in sends], np.int64)
        received, self._halo_recv_counts = self._exchange(self._pack(P, names), self._halo_counts)
        n = received.shape[0]
        P.reserve(P.n_owned + n)
        for c, name in enumerate(names):
            P.arrays[name][P.n_owned : P.n_owned + n] = received[:, c]
        P.n_halo = n

    def refresh_halo(self, particles: ParticleSet, names: Sequence[str] = HALO_FIELDS) -> None:
        """The halo rows of the last exchange again, with their owners' values of the named fields now; the owned
        rows of every rank must be those of that exchange."""
        if self.size == 1:
            return
        particles.n_halo = int(self._halo_recv_counts.sum())
        self.finish_halo_update(particles, self.start_halo_update(particles, names))

    def split_rows(self, n_owned: int) -> tuple[np.ndarray, np.ndarray]:
        """The owned rows other ranks hold as halo (since the last exchange), and the other owned rows."""
        sent = np.zeros(n_owned, bool)
        sent[self._halo_send] = True
        return np.flatnonzero(sent), np.flatnonzero(~sent)

    def start_halo_update(self, particles: ParticleSet, names: Sequence[str] = STRAIN_FIELDS):
        """Start refreshing the named fields of the halo rows from their owners (the rows of the last
        exchange); the owners' rows must hold their new values. Returns what finish_halo_update needs."""
        if self.size == 1:
            return None
        received, transfer = self._exchange(self._pack(particles, names), self._halo_counts,
                                            self._halo_recv_counts, wait=False)
        return names, received, transfer

    def finish_halo_update(self, particles: ParticleSet, pending) -> None:
        """Wait for a halo update started by start_halo_update and write it into the halo rows."""
        if pending is None:
            return
        names, received, (request, _send_buffer_kept_alive) = pending
        request.Wait()
        P = particles
        for c, name in enumerate(names):
            P.arrays[name][P.n_owned : P.n_owned + P.n_halo] = received[:, c]

    def _pack(self, P, names):
        """The rows to send, grouped by destination, one float64 column per named field."""
        buffer = np.empty((len(self._halo_send), len(names)))
        for c, name in enumerate(names):
            buffer[:, c] = P.arrays[name][self._halo_send]
        return buffer

    # ---- reductions ---------------------------------------------------------------------------------
    def min(self, value: float) -> float:
        return self.comm.allreduce(float(value), op=MPI.MIN)

    def max(self, value: float) -> float:
        return self.comm.allreduce(float(value), op=MPI.MAX)

    def drift_outside(self, x: np.ndarray) -> float:
        """How far the owned particles at x have drifted out of this rank's slab (0 while all are inside)."""
        if self.size == 1 or len(x) == 0:
            return 0.0
        return float(max(0.0, self.cuts[self.rank] - x.min(), x.max() - self.cuts[self.rank + 1]))

    def max_all(self, values) -> np.ndarray:
        """Element-wise maximum over ranks of a float array."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        out = np.empty_like(values)
        self.comm.Allreduce(values, out, op=MPI.MAX)
        return out

    def sum(self, values) -> np.ndarray:
        """Element-wise sum over ranks of a float array."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        out = np.empty_like(values)
        self.comm.Allreduce(values, out, op=MPI.SUM)
        return out

    def check_particles(self, gid: np.ndarray, expected_count: int, expected_checksum: float, step: int) -> None:
        """Stop with the rank and step if the global particle count or id checksum changed."""
        local = np.array([len(gid), float(np.sum(gid, dtype=np.float64))])
        total = self.sum(local)
        if int(total[0]) != expected_count or total[1] != expected_checksum:
            raise DecompositionError(
                f"step {step}: ranks hold {int(total[0])} particles with id checksum {total[1]:.0f}, expected "
                f"{expected_count} and {expected_checksum:.0f} (rank {self.rank} holds {len(gid)})")
