"""Cut the slabs by measured rates: each rank reports the busy seconds its given rate implies for its work.

1000 water particles every 1 mm on [0, 1) are cut for equal work, then RECUTS times by the rates (rank r does
RATES[r] particles a second; a rate of 0 reports no time, an unknown rate); the owned counts after each cut go to
OUT.json.

Usage (by the tests): mpiexec -n N python measured_cuts.py RATES_JSON RECUTS OUT.json
"""
import json
import sys

import numpy as np
from mpi4py import MPI

from parsph.domain import Domain
from parsph.particles import FLUID


def main():
    comm = MPI.COMM_WORLD
    rates = json.loads(sys.argv[1])
    domain = Domain(comm, 0.0, 1.0, 0.008, 0.002)
    x = np.arange(1000) * 0.001 + 0.0005
    kind = np.full(len(x), FLUID, np.int8)
    counts = []
    for measured in [False] + [True] * int(sys.argv[2]):
        mine = domain.owner(x) == domain.rank
        rate = rates[domain.rank]
        busy = (mine.sum() / rate if rate > 0 else 0.0) if measured else None
        # each rank passes its own particles, as the solver does
        domain.balance_cuts(x[mine], kind[mine], busy)
        counts.append(comm.allgather(int(np.sum(domain.owner(x) == domain.rank))))
    if comm.Get_rank() == 0:
        with open(sys.argv[3], "w") as f:
            json.dump(counts, f)


if __name__ == "__main__":
    main()
