"""Raise on rank 1 only while rank 0 waits in a collective: the job must abort, not hang."""
from mpi4py import MPI

from parsph.cli import abort_on_exception

comm = MPI.COMM_WORLD
abort_on_exception(comm)
if comm.Get_rank() == 1:
    raise RuntimeError("deliberate failure on rank 1")
comm.Barrier()
