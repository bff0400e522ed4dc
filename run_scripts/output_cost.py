"""The cost of one particle output of a run with [output] vtk = true, on the ranks this runs on.

Times, on the 2-D dam break of benchmark.py after a few steps (so the velocities are not all zero): the particle
file (HDF5, hdf5_mode mpio, or gather when h5py is a serial build), the rewrite of particles.xdmf and walls.xdmf
by rank 0 (a one-step collection: the new file's layout is read, then the XML written), the serial conversion of
the whole file to one .vtu on rank 0 (what a run did until the ranks wrote pieces; `parsph export` still does it)
and the ranks' pieces + the .pvtu (ParticleOutput.write_vtk). Each figure is the median of --repeats, the slowest
rank's time. The outputs go to a temporary folder, deleted afterwards. Usage:
  mpiexec -n 2 python run_scripts/output_cost.py --water 1000000
"""
import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from mpi4py import MPI


def timed(comm, action, repeats):
    """Seconds of `action()` on the slowest rank, `repeats` times; every rank calls it (collective)."""
    seconds = []
    for _ in range(repeats):
        comm.Barrier()
        started = time.perf_counter()
        action()
        seconds.append(comm.allreduce(time.perf_counter() - started, op=MPI.MAX))
    return seconds


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--water", type=int, default=1_000_000, help="water particles (about)")
    parser.add_argument("--steps", type=int, default=5, help="steps before the outputs, to set the water moving")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    import h5py
    from benchmark import dam_break_case

    from parsph.cli import configure_threads
    from parsph.hdf5io import choose_mode, file_attributes, write_particles
    from parsph.outputs import ParticleOutput
    from parsph.solver import Simulation
    from parsph.vtk import export_step, piece_path, pvtu_path, vtu_paths
    from parsph.xdmf import write_run_collections

    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    configure_threads(comm)
    sim = Simulation(dam_break_case(args.water, 1.0), comm)
    for _ in range(args.steps):
        sim.step(sim.next_dt())
    n_particles = int(sim.domain.sum([sim.particles.n_owned])[0])
    folder = Path(comm.bcast(tempfile.mkdtemp(prefix="parsph_output_cost_") if rank == 0 else None))
    if rank == 0:
        for sub in ("particles", "serial", "pieces/vtk"):
            (folder / sub).mkdir(parents=True)
    comm.Barrier()

    mode = choose_mode("auto")
    path = folder / "particles" / "particles_000000.h5"
    fields = {name: sim.particles.owned(name) for name in ParticleOutput.FIELDS}
    w = sim.walls
    active = w.active()
    walls = {"start": w.start[active], "end": w.end[active], "body": w.body[active],
             "velocity": w.velocity[active], "body_names": json.dumps(w.bodies)}
    figures = {}
    figures[f"particle file (HDF5, {mode})"] = timed(comm, lambda: write_particles(
        path, comm, mode, fields, file_attributes(sim, output_index=0, hdf5_mode=mode), {"walls": walls}),
        args.repeats), path.stat().st_size

    def xdmf():
        if rank == 0:
            write_run_collections(folder, [(sim.time, "particles/particles_000000.h5")], {})
    figures["particles.xdmf + walls.xdmf rewrite (rank 0)"] = timed(comm, xdmf, args.repeats), None

    def serial():
        if rank == 0:
            export_step(path, folder / "serial")
    figures["old: whole .vtu from the file (rank 0, serial)"] = (
        timed(comm, serial, args.repeats), vtu_paths(folder / "serial", path)[0].stat().st_size if rank == 0 else 0)

    writer = ParticleOutput(folder / "pieces", 1.0, mode, vtk=True)
    seconds = timed(comm, lambda: writer.write_vtk(comm, path, fields, walls), args.repeats)
    piece_bytes = piece_path(folder / "pieces", path, rank).stat().st_size
    if rank == 0:
        piece_bytes += pvtu_path(folder / "pieces", path).stat().st_size
    figures[f"new: {comm.Get_size()} pieces + .pvtu (all ranks)"] = seconds, comm.allreduce(piece_bytes)

    if rank == 0:
        print(f"{n_particles} particles on {comm.Get_size()} rank(s), h5py {h5py.version.version}"
              f"{' (MPI)' if h5py.get_config().mpi else ''}; one output, median of {args.repeats}:")
        for what, (runs, size) in figures.items():
            per_particle = f", {size / n_particles:.0f} B per particle" if size else ""
            print(f"  {what}: {statistics.median(runs):.3f} s (runs {', '.join(f'{t:.3f}' for t in runs)})"
                  f"{per_particle}")
        shutil.rmtree(folder)


if __name__ == "__main__":
    main()
