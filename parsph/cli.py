"""The `parsph` command: run a case, show the installation; the same under mpiexec -n N."""
import argparse
import logging
import os
import sys
import time
import traceback
from pathlib import Path

from .config import CaseError, load_case

log = logging.getLogger("parsph")


def _setup_logging(rank, out_dir=None):
    level = logging.INFO if rank == 0 else logging.WARNING
    handlers = [logging.StreamHandler(sys.stderr)]
    if out_dir is not None:
        handlers.append(logging.FileHandler(Path(out_dir) / f"parsph.rank{rank}.log"))
    fmt = logging.Formatter(f"%(asctime)s [rank {rank}] %(levelname)s %(message)s", "%H:%M:%S")
    for handler in handlers:
        handler.setFormatter(fmt)
    log.handlers[:] = handlers
    log.setLevel(level)


def configure_threads(comm, requested=0):
    """Numba threads per rank: `requested`, else NUMBA_NUM_THREADS, else the node's cores over its ranks.

    Two ranks of two threads each on two cores ran about 20 % slower than one thread each (DESIGN.md).
    """
    import numba
    from mpi4py import MPI
    if requested:
        threads = requested
    elif "NUMBA_NUM_THREADS" in os.environ:
        threads = int(os.environ["NUMBA_NUM_THREADS"])
    else:
        ranks_here = comm.Split_type(MPI.COMM_TYPE_SHARED).Get_size()
        threads = max(1, (os.cpu_count() or 1) // ranks_here)
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    return numba.get_num_threads()


def abort_on_exception(comm):
    """An uncaught exception on any rank prints that rank's traceback and aborts the whole job (no hang)."""
    if comm.Get_size() == 1:
        return

    def hook(kind, value, tb):
        message = (f"parsph: rank {comm.Get_rank()} failed; aborting all {comm.Get_size()} ranks\n"
                   + "".join(traceback.format_exception(kind, value, tb)))
        # one write, and a moment for the launcher to forward it, before Abort kills the output pipes
        os.write(2, message.encode())
        time.sleep(0.2)
        comm.Abort(1)

    sys.excepthook = hook


def run(args):
    from mpi4py import MPI

    from .gauges import Gauges
    from .outputs import BodyForces, DiagnosticsCSV, Progress, RunRecord
    from .solver import BlowUp, Simulation

    comm = MPI.COMM_WORLD
    abort_on_exception(comm)
    case = load_case(args.case, args.set)
    out_dir = Path(args.out or Path("runs") / case.case.name)
    if comm.Get_rank() == 0:
        out_dir.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    _setup_logging(comm.Get_rank(), out_dir)
    threads = configure_threads(comm, args.threads)
    plugins = [RunRecord(out_dir), DiagnosticsCSV(out_dir, case.output.diagnostics_interval)]
    forces = None
    if case.geometry.girder:
        forces = BodyForces(out_dir, "girder", case.output.forces_interval, case.output.average_window,
                            case.geometry.span)
        plugins.append(forces)
    if case.gauges:
        plugins.append(Gauges(out_dir, case.gauges, forces))
    if case.output.progress and not args.quiet and sys.stderr.isatty():
        plugins.append(Progress(case.time.end_time))
    log.info("case %s from %s -> %s on %d rank(s) x %d Numba thread(s)", case.case.name, args.case, out_dir,
             comm.Get_size(), threads)
    sim = Simulation(case, comm, plugins)
    log.info("%d water and %d wall particles, h = %.4g m, c0 = %.4g m/s", sim.n_water_initial,
             sim.n_particles_initial - sim.n_water_initial, sim.h, case.sound_speed)
    try:
        sim.run()
    except BlowUp as err:
        log.error("%s; outputs so far are kept in %s", err, out_dir)
        return 3
    log.info("done: %d steps to t = %.4g s in %.1f s (%.3g particle-steps/s)", sim.step_count, sim.time,
             sim.wall_seconds, sim.particle_evaluations / max(sim.wall_seconds, 1e-30))
    return 0


def info(args):
    import platform

    import numba
    import numpy

    from . import __version__
    lines = [f"parsph {__version__}", f"python {platform.python_version()}", f"numpy {numpy.__version__}",
             f"numba {numba.__version__} ({numba.get_num_threads()} threads here; a run uses cores / ranks per rank "
             f"unless NUMBA_NUM_THREADS or --threads says otherwise)"]
    try:
        import mpi4py
        from mpi4py import MPI
        lines.append(f"mpi4py {mpi4py.__version__}; MPI library: {MPI.Get_library_version().splitlines()[0]}")
    except ImportError as err:
        lines.append(f"mpi4py missing ({err})")
    try:
        import h5py
        lines.append(f"h5py {h5py.__version__} (HDF5 {h5py.version.hdf5_version}, "
                     f"{'MPI build: parallel writes' if h5py.get_config().mpi else 'serial build: gather to rank 0'})")
    except ImportError as err:
        lines.append(f"h5py missing ({err})")
    print("\n".join(lines))
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog="parsph", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="run a case file")
    p_run.add_argument("case", help="TOML case file")
    p_run.add_argument("--out", help="output folder (default runs/<case name>)")
    p_run.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override a case-file value (repeatable)")
    p_run.add_argument("--threads", type=int, default=0, help="Numba threads per rank (default: NUMBA_NUM_THREADS, else cores / ranks)")
    p_run.add_argument("--quiet", action="store_true", help="no progress bar (also off when stderr is not a terminal)")
    p_run.set_defaults(func=run)
    sub.add_parser("info", help="versions of parsph and its MPI / HDF5 / Numba stack").set_defaults(func=info)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CaseError as err:
        print(f"parsph: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
