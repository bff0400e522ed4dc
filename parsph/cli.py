"""The `parsph` command: run, restart or export a case, show the installation; the same under mpiexec -n N."""
import argparse
import json
import logging
import os
import signal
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


def install_stop_handlers(sim):
    """SIGTERM (a cluster's wall-clock limit) or a first SIGINT asks for a checkpoint and a clean stop at the
    end of the step; a second SIGINT interrupts at once."""
    def request_stop(signum, frame):
        if signum == signal.SIGINT and sim.stop_signalled:
            raise KeyboardInterrupt
        sim.stop_signalled = True
        log.warning("%s received: stopping after this step with a checkpoint", signal.Signals(signum).name)

    signal.signal(signal.SIGTERM, request_stop)
    signal.signal(signal.SIGINT, request_stop)


def run(args, checkpoint=None):
    """`parsph run CASE` or, with a checkpoint, `parsph restart CHECKPOINT`: the same set-up and loop."""
    from mpi4py import MPI

    from .hdf5io import choose_mode
    from .plugins import build_outputs, find
    from .solver import BlowUp, Simulation

    comm = MPI.COMM_WORLD
    abort_on_exception(comm)
    if checkpoint is None:
        case = load_case(args.case, args.set)
        out_dir = Path(args.out or Path("runs") / case.case.name)
    else:
        case = case_of_checkpoint(checkpoint, args.set)
        out_dir = Path(args.out or checkpoint.resolve().parent.parent)
    try:
        hdf5_mode = choose_mode(case.output.hdf5_mode)
    except ValueError as err:
        raise CaseError(f"{case.source}: {err}") from None
    if out_dir.exists() and not out_dir.is_dir():
        raise CaseError(f"--out {out_dir}: is a file, not a folder; name a folder for the run's outputs")
    check_memory(case, comm)
    if comm.Get_rank() == 0:
        out_dir.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    _setup_logging(comm.Get_rank(), out_dir)
    threads = configure_threads(comm, args.threads)
    plugins = build_outputs(case, out_dir, quiet=args.quiet, hdf5_mode=hdf5_mode)
    log.info("case %s from %s -> %s on %d rank(s) x %d Numba thread(s); particle files by %s", case.case.name,
             checkpoint or args.case, out_dir, comm.Get_size(), threads, hdf5_mode)
    sim = Simulation(case, comm, plugins, checkpoint)
    install_stop_handlers(sim)
    log.info("%d water and %d wall particles, h = %.4g m, c0 = %.4g m/s%s", sim.ledger.n_water_initial,
             sim.ledger.n_particles_initial - sim.ledger.n_water_initial, sim.h, case.sound_speed,
             f"; continuing from t = {sim.time:.6g} s, step {sim.step_count}" if checkpoint else "")
    try:
        status = sim.run()
    except BlowUp as err:
        log.error("%s; outputs so far are kept in %s", err, out_dir)
        return 3
    if status == "interrupted":
        log.warning("stopped at t = %.6g s, step %d; continue with: parsph restart %s", sim.time, sim.step_count,
                    find(plugins, "checkpoint").written[-1])
        return 0
    evaluations = sim.domain.sum([sim.counters.particle_evaluations])[0]
    log.info("done: %d steps to t = %.4g s in %.1f s (%.3g particle-steps/s over all ranks)", sim.step_count,
             sim.time, sim.counters.wall_seconds, evaluations / max(sim.counters.wall_seconds, 1e-30))
    return 0


def check_memory(case, comm):
    """Refuse a case whose particles would not fit the memory of the nodes the job runs on, before building it."""
    from mpi4py import MPI

    from .config import BYTES_PER_PARTICLE, estimated_particles
    node = comm.Split_type(MPI.COMM_TYPE_SHARED)
    nodes = comm.allreduce(1 if node.Get_rank() == 0 else 0)
    node.Free()
    node_bytes = comm.allreduce(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"), op=MPI.MIN)
    count = estimated_particles(case)
    need = count * BYTES_PER_PARTICLE
    if need > nodes * node_bytes:
        raise CaseError(f"{case.source}: [sph] spacing = {case.sph.spacing:g} m would create about "
                        f"{count:.3g} particles, which need about {need / 2 ** 30:.3g} GiB at "
                        f"{BYTES_PER_PARTICLE} B each; this job has {nodes} node(s) of {node_bytes / 2 ** 30:.3g} GiB")


def case_of_checkpoint(path, overrides=()):
    """The resolved case stored in a checkpoint, with 'section.key=value' overrides (e.g. a later end_time)."""
    from .config import SCHEMA, SCHEMES, parse_override, validate
    from .hdf5io import read_attrs
    try:
        attrs = read_attrs(path)
    except (FileNotFoundError, OSError) as err:
        raise CaseError(f"{path}: cannot read the checkpoint ({err})") from None
    if "plugins" not in attrs:
        raise CaseError(f"{path}: not a parsph checkpoint (no run state in it)")
    raw = json.loads(attrs["case"])
    sph = raw.get("sph", {})
    for key in SCHEMES.get(sph.get("scheme"), {}):
        # a key the scheme came to set after the run started: the run goes on as it began, at the key's default
        sph.setdefault(key, SCHEMA["sph"][key].default)
    for text in overrides:
        section, key, value = parse_override(text)
        raw.setdefault(section, {})[key] = value
    return validate(raw, f"{attrs['case_file']} (from checkpoint {path})")


def restart(args):
    return run(args, Path(args.checkpoint))


def export(args):
    from .vtk import export_run
    try:
        steps = export_run(args.run_dir)
    except FileNotFoundError as err:
        print(f"parsph: error: {err}", file=sys.stderr)
        return 2
    print(f"{steps} steps exported to {Path(args.run_dir) / 'vtk'}; open particles.pvd and walls.pvd in ParaView")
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
    p_restart = sub.add_parser("restart", help="continue a run from one of its checkpoints")
    p_restart.add_argument("checkpoint", help="checkpoints/checkpoint_STEP.h5 of a run")
    for p, out_help in ((p_run, "output folder (default runs/<case name>)"),
                        (p_restart, "output folder (default: the checkpoint's run folder, continued)")):
        p.add_argument("--out", help=out_help)
        p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override a case-file value (repeatable), e.g. time.end_time=5")
        p.add_argument("--threads", type=int, default=0,
                       help="Numba threads per rank (default: NUMBA_NUM_THREADS, else cores / ranks)")
        p.add_argument("--quiet", action="store_true",
                       help="no progress (a bar on a terminal, else a log line a minute)")
    p_run.set_defaults(func=run)
    p_restart.set_defaults(func=restart)
    p_export = sub.add_parser("export", help="write the VTK files and .pvd series of a run from its HDF5 files")
    p_export.add_argument("run_dir", help="a run's output folder")
    p_export.set_defaults(func=export)
    sub.add_parser("info", help="versions of parsph and its MPI / HDF5 / Numba stack").set_defaults(func=info)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CaseError as err:
        print(f"parsph: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
