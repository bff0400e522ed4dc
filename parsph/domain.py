"""Domain decomposition and reductions: the only solver module that talks to the communicator."""
import numpy as np
from mpi4py import MPI


class Domain:
    """The ranks' share of the flume and the collective operations the solver needs.

    The communicator is passed in (an mpi4py communicator). On one rank every exchange is empty and
    every reduction returns its input, through the same calls.
    """

    def __init__(self, comm):
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        if self.size > 1:
            raise NotImplementedError(
                f"parsph runs on one rank for now; got {self.size} ranks (the slab decomposition is issue 3)")

    def migrate(self, particles):
        """Hand owned particles that left this rank's slab to their new owner (none on one rank)."""

    def exchange_halo(self, particles):
        """Append copies of neighbouring ranks' particles within the interaction reach (none on one rank)."""
        particles.n_halo = 0

    def min(self, value):
        return self.comm.allreduce(float(value), op=MPI.MIN)

    def max(self, value):
        return self.comm.allreduce(float(value), op=MPI.MAX)

    def sum(self, values):
        """Element-wise sum over ranks of a float array."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        out = np.empty_like(values)
        self.comm.Allreduce(values, out, op=MPI.SUM)
        return out
