"""Run a small case for a number of steps on COMM_WORLD and save the gathered state sorted by global id.

Usage (by the tests): mpiexec -n N python run_steps.py CASE_JSON STEPS OUT.npz
"""
import json
import sys

import numpy as np
from mpi4py import MPI

from parsph.cli import configure_threads
from parsph.config import validate
from parsph.solver import Simulation


def main():
    raw = json.loads(sys.argv[1])
    steps = int(sys.argv[2])
    comm = MPI.COMM_WORLD
    configure_threads(comm)
    sim = Simulation(validate(raw), comm)
    capacities = comm.allgather(sim.particles.capacity)  # rows each rank's arrays hold at the start
    forces, ratios, counts = [], [], []
    for _ in range(steps):
        sim.step(sim.next_dt())
        forces.append(sim.probes.body_forces().ravel())
        ratios.append(sim.domain.load_ratio(sim.particles.owned("kind")))
        counts.append(comm.allgather(sim.particles.n_owned))
    names = ("gid", "x", "y", "vx", "vy", "rho", "m", "kind")
    local = {name: sim.particles.owned(name).copy() for name in names}
    gathered = comm.gather(local, root=0)
    if comm.Get_rank() == 0:
        state = {name: np.concatenate([g[name] for g in gathered]) for name in names}
        order = np.argsort(state["gid"])
        np.savez(sys.argv[3], forces=np.array(forces), capacities=np.array(capacities), ratios=np.array(ratios),
                 counts=np.array(counts), time=sim.time, **{name: value[order] for name, value in state.items()})


if __name__ == "__main__":
    main()
