"""Write a particle file by mpio whose attributes differ between ranks, as per-rank timers and texts once did.

Usage (by the tests): mpiexec -n N python rank_attributes.py OUT_FILE
"""
import sys

import numpy as np
from mpi4py import MPI

from parsph.hdf5io import write_particles


def main():
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    # a different length of text and a different number on every rank, for many files in a row
    for index in range(20):
        attrs = {"wall_seconds": 1.0 + rank * 1e-3, "plugins": "{" + "x" * (1000 * index + 37 * rank) + "}"}
        write_particles(f"{sys.argv[1]}.{index}", comm, "mpio", {"x": np.arange(3.0 + rank)}, attrs)


if __name__ == "__main__":
    main()
