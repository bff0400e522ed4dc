"""Run a case for some steps, write one particle file in each HDF5 mode, and save the gathered state.

Usage (by the tests): mpiexec -n N python write_particles.py CASE_JSON STEPS OUT_DIR
Writes OUT_DIR/mpio.h5 (when h5py is an MPI build), OUT_DIR/gather.h5 and OUT_DIR/state.npz.
"""
import json
import sys
from pathlib import Path

import h5py
import numpy as np
from mpi4py import MPI

from parsph.cli import configure_threads
from parsph.config import validate
from parsph.outputs import ParticleOutput
from parsph.particles import WRITTEN_FIELDS
from parsph.solver import Simulation


def main():
    comm = MPI.COMM_WORLD
    configure_threads(comm)
    out = Path(sys.argv[3])
    sim = Simulation(validate(json.loads(sys.argv[1])), comm)
    for _ in range(int(sys.argv[2])):
        sim.step(sim.next_dt())
    for mode in ("mpio", "gather") if h5py.get_config().mpi else ("gather",):
        writer = ParticleOutput(out / mode, 1.0, mode, vtk=False)
        if comm.Get_rank() == 0:
            (out / mode).mkdir(parents=True, exist_ok=True)
        writer.start(sim)
    names = WRITTEN_FIELDS
    gathered = comm.gather({name: sim.particles.owned(name).copy() for name in names}, root=0)
    if comm.Get_rank() == 0:
        np.savez(out / "state.npz", time=sim.time, step=sim.step_count,
                 counts=[len(g["x"]) for g in gathered],
                 **{name: np.concatenate([g[name] for g in gathered]) for name in names})


if __name__ == "__main__":
    main()
