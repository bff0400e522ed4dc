"""Slab decomposition along x: migration, halo exchange, rebalancing and reductions over mpi4py.

The only solver module that talks to the communicator, which is passed in. Every rank owns the
particles with cuts[rank] <= x < cuts[rank + 1]; on one rank every exchange is empty and every
reduction returns its input, through the same calls.
"""
import numpy as np
from mpi4py import MPI

from .particles import FIELDS, FLUID

# what a neighbour's kernels read of a halo particle before pass 1, and after it
HALO_FIELDS = ("x", "y", "vx", "vy", "rho", "p", "m", "kind", "body", "gid")
STRAIN_FIELDS = ("sxx", "sxy", "syy")
# a wall particle is never a target and only water within 2h scans it: in the benchmark's dam break at 20 000
# particles, wall particles were 0.7 % of the candidates the water scanned, and most of the floor is far from
# any water. At a weight of 0.25 the rank holding the long floor got 1.5 % less water than its share.
WALL_WORK = 0.05
HISTOGRAM_BINS = 16384


class DecompositionError(RuntimeError):
    """Particles were lost or duplicated between ranks."""


class Domain:
    """This rank's slab of the flume and the collective operations the solver needs."""

    def __init__(self, comm, x_min, x_max, kernel_reach, skin, fixed_cuts=()):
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
        if self.fixed_cuts and len(self.fixed_cuts) != self.size - 1:
            raise ValueError(f"[parallel] cuts has {len(self.fixed_cuts)} values; {self.size} ranks need "
                             f"{self.size - 1}")
        self.cuts = np.concatenate([[-np.inf], np.linspace(x_min, x_max, self.size + 1)[1:-1], [np.inf]])
        if self.fixed_cuts:
            self.cuts[1:-1] = self.fixed_cuts
        self._halo_send = np.zeros(0, np.int64)
        self._halo_counts = np.zeros(self.size, np.int64)
        self._halo_recv_counts = np.zeros(self.size, np.int64)

    # ---- ownership ----------------------------------------------------------------------------------
    def owner(self, x):
        return np.searchsorted(self.cuts[1:-1], x, side="right")

    def work(self, kind):
        return np.where(kind == FLUID, 1.0, WALL_WORK)

    def balance_cuts(self, x, kind):
        """Cuts at the quantiles of work, from one all-reduced histogram of x (the same on every rank)."""
        if self.size == 1 or self.fixed_cuts:
            return
        edges = np.linspace(self.x_min, self.x_max, HISTOGRAM_BINS + 1)
        local, _ = np.histogram(np.clip(x, self.x_min, self.x_max), bins=edges, weights=self.work(kind))
        cumulative = np.cumsum(self.sum(local))
        targets = cumulative[-1] * np.arange(1, self.size) / self.size
        self.cuts[1:-1] = edges[1:][np.searchsorted(cumulative, targets)]

    def load_ratio(self, kind):
        """Busiest rank's work over the mean work."""
        loads = np.zeros(self.size)
        loads[self.rank] = self.work(kind).sum()
        loads = self.sum(loads)
        return float(loads.max() / loads.mean()) if loads.mean() > 0 else 1.0

    # ---- particle exchanges -------------------------------------------------------------------------
    def _exchange(self, buffer, send_counts, recv_counts=None, wait=True):
        """Alltoallv of the rows of a float64 (n, k) buffer grouped by destination rank; the receive counts
        are exchanged first unless given. With wait=False the transfer is only started: returns the
        receive buffer (filled once the returned request completes) and the request."""
        if recv_counts is None:
            recv_counts = np.zeros(self.size, np.int64)
            self.comm.Alltoall(send_counts, recv_counts)
        k = buffer.shape[1]
        received = np.empty((int(recv_counts.sum()), k))
        send_displ = np.concatenate([[0], np.cumsum(send_counts)[:-1]]) * k
        recv_displ = np.concatenate([[0], np.cumsum(recv_counts)[:-1]]) * k
        send = [np.ascontiguousarray(buffer), send_counts * k, send_displ, MPI.DOUBLE]
        recv = [received, recv_counts * k, recv_displ, MPI.DOUBLE]
        if not wait:
            return received, (self.comm.Ialltoallv(send, recv), send)
        self.comm.Alltoallv(send, recv)
        return received, recv_counts

    def migrate(self, particles):
        """Hand every owned particle outside this rank's slab to its owner, all fields, ids kept."""
        if self.size == 1:
            return
        P = particles
        owner = self.owner(P.owned("x"))
        leaving = np.flatnonzero(owner != self.rank)
        leaving = leaving[np.argsort(owner[leaving], kind="stable")]
        send_counts = np.bincount(owner[leaving], minlength=self.size).astype(np.int64)
        names = list(FIELDS)
        buffer = np.stack([P.owned(name)[leaving].astype(np.float64) for name in names], axis=1).reshape(-1, len(names))
        received, _ = self._exchange(buffer, send_counts)
        keep = np.ones(P.n_owned, bool)
        keep[leaving] = False
        P.keep_owned(keep)
        P.add_owned(**{name: received[:, c].astype(FIELDS[name]) for c, name in enumerate(names)})

    def exchange_halo(self, particles):
        """Append copies of other ranks' owned particles within `reach` of this rank's slab as halo rows."""
        P = particles
        P.n_halo = P.n_ghost = 0
        if self.size == 1:
            return
        x = P.owned("x")
        sends, counts = [], np.zeros(self.size, np.int64)
        for other in range(self.size):
            if other == self.rank or self.cuts[other] >= self.cuts[other + 1]:
                continue
            near = np.flatnonzero((x >= self.cuts[other] - self.reach) & (x < self.cuts[other + 1] + self.reach))
            sends.append(near)
            counts[other] = len(near)
        self._halo_send = np.concatenate(sends) if sends else np.zeros(0, np.int64)
        self._halo_counts = counts
        received, self._halo_recv_counts = self._exchange(self._pack(P, HALO_FIELDS), counts)
        n = received.shape[0]
        P.reserve(P.n_owned + n)
        for c, name in enumerate(HALO_FIELDS):
            P.arrays[name][P.n_owned : P.n_owned + n] = received[:, c]
        P.n_halo = n

    def split_rows(self, n_owned):
        """The owned rows other ranks hold as halo (since the last exchange), and the other owned rows."""
        sent = np.zeros(n_owned, bool)
        sent[self._halo_send] = True
        return np.flatnonzero(sent), np.flatnonzero(~sent)

    def start_halo_update(self, particles, names=STRAIN_FIELDS):
        """Start refreshing the named fields of the halo rows from their owners (the rows of the last
        exchange); the owners' rows must hold their new values. Returns what finish_halo_update needs."""
        if self.size == 1:
            return None
        received, transfer = self._exchange(self._pack(particles, names), self._halo_counts,
                                            self._halo_recv_counts, wait=False)
        return names, received, transfer

    def finish_halo_update(self, particles, pending):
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
    def min(self, value):
        return self.comm.allreduce(float(value), op=MPI.MIN)

    def max(self, value):
        return self.comm.allreduce(float(value), op=MPI.MAX)

    def drift_outside(self, x):
        """How far the owned particles at x have drifted out of this rank's slab (0 while all are inside)."""
        if self.size == 1 or len(x) == 0:
            return 0.0
        return float(max(0.0, self.cuts[self.rank] - x.min(), x.max() - self.cuts[self.rank + 1]))

    def max_all(self, values):
        """Element-wise maximum over ranks of a float array."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        out = np.empty_like(values)
        self.comm.Allreduce(values, out, op=MPI.MAX)
        return out

    def sum(self, values):
        """Element-wise sum over ranks of a float array."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        out = np.empty_like(values)
        self.comm.Allreduce(values, out, op=MPI.SUM)
        return out

    def check_particles(self, gid, expected_count, expected_checksum, step):
        """Stop with the rank and step if the global particle count or id checksum changed."""
        local = np.array([len(gid), float(np.sum(gid, dtype=np.float64))])
        total = self.sum(local)
        if int(total[0]) != expected_count or total[1] != expected_checksum:
            raise DecompositionError(
                f"step {step}: ranks hold {int(total[0])} particles with id checksum {total[1]:.0f}, expected "
                f"{expected_count} and {expected_checksum:.0f} (rank {self.rank} holds {len(gid)})")
