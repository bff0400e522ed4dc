"""Print each rank's halo partners for given cuts, and check a halo exchange against the slabs' geometry.

Usage (by the tests): mpiexec -n N python partners.py CUTS_JSON OUT.json
Particles every 0.01 m on [0, 1) are spread over the ranks by the cuts; after a halo exchange each rank must
hold as halo exactly the other ranks' particles within the reach (0.1 m) of its slab.
"""
import json
import sys

import numpy as np
from mpi4py import MPI

from parsph.domain import Domain
from parsph.particles import FLUID, ParticleSet


def main():
    comm = MPI.COMM_WORLD
    domain = Domain(comm, 0.0, 1.0, 0.08, 0.02, json.loads(sys.argv[1]))
    x = np.arange(100) * 0.01 + 0.005
    mine = domain.owner(x) == domain.rank
    P = ParticleSet(100)
    P.add_owned(x=x[mine], y=np.zeros(mine.sum()), kind=FLUID, gid=np.flatnonzero(mine))
    domain.exchange_halo(P)
    lo, hi = domain.cuts[domain.rank], domain.cuts[domain.rank + 1]
    expected = np.flatnonzero(~mine & (x >= lo - domain.reach) & (x < hi + domain.reach)) if lo < hi else []
    halo = np.sort(P.gid[P.n_owned : P.n_owned + P.n_halo])
    result = {"partners": [int(r) for r in domain.partners], "halo_as_expected": bool(np.array_equal(halo, expected)),
              "halo_rows": int(P.n_halo)}
    results = comm.gather(result, root=0)
    if comm.Get_rank() == 0:
        with open(sys.argv[2], "w") as f:
            json.dump(results, f)


if __name__ == "__main__":
    main()
