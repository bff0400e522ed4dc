"""Paired timing of the force kernels on one state, against another checkout: pass 1, pass 2, the one walk that
replaces them ([sph] viscous_strain = "previous") and the build of the candidates' table, each called alone on 1 rank
with 1 Numba thread.

On these shared 2-vCPU machines a kernel's time drifts by half within a minute, so two blocks of calls timed one
after the other can mislead by 20 % either way. Here each round calls every kernel once in this checkout and once
in the other (`--against`, a folder holding a `parsph` package), and the median of the rounds' ratios is printed
beside each side's minimum and median. Each side runs its own copy of the case to the same state.

Which side is built first matters: kernels compiled later in a process ran 10-40 % slower than the same machine
code compiled first (session 20: one assembly, one state, each copy's code on the other's data), so two copies of
one checkout read 0.72-0.90 for the side built first. With `--against`, the rounds therefore run twice, in a
process that builds this side first and in one that builds the other first, and the geometric mean of the two
ratios is printed: the bias cancels in it (two copies of one checkout then read 0.975-1.016). Usage:
  python run_scripts/kernel_benchmark.py --case run_scripts/girder_condition_I.toml --until 0.003 --against DIR
  python run_scripts/kernel_benchmark.py --water 20000 --h-over-dx 1.3 --steps 300 --against DIR
"""
import argparse
import importlib
import math
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchmark import dam_break_raw  # noqa: E402


def package_of(folder, name, copy):
    """The `parsph` package of `folder`, copied into the folder `copy` and imported as `name` (its imports within
    the package are relative)."""
    shutil.copytree(Path(folder) / "parsph", Path(copy) / name, ignore=shutil.ignore_patterns("__pycache__"))
    sys.path.insert(0, str(copy))
    return importlib.import_module(name)


def state_of(package, args):
    """A simulation of the case (or of benchmark.py's dam break) by `package`, advanced to the state timed, with
    one force evaluation just done there."""
    config = importlib.import_module(package.__name__ + ".config")
    solver = importlib.import_module(package.__name__ + ".solver")
    if args.case:
        case = config.load_case(args.case, args.set)
    else:
        case = config.validate(dam_break_raw(args.water, args.h_over_dx, overrides=args.set), "<benchmark>")
    sim = solver.Simulation(case, MPI.COMM_SELF)
    if args.case:
        sim.run(until=args.until)
    else:
        for _ in range(args.steps):
            sim.step(sim.next_dt())
    sim.evaluate()
    return sim


def kernels_of(sim):
    """The kernels timed, by name, each a call without arguments on the simulation's state."""
    evaluation, P = sim.evaluation, sim.particles
    rows = np.arange(P.n_owned)
    # a checkout before session 21 hands the passes a neighbour table that pass 1 lists
    scratch = evaluation.scratch.arrays
    table = tuple(scratch[name] for name in ("listed", "n_listed") if name in scratch)
    kernels = {"pass 1": lambda: evaluation.pass_one(P, rows, *table),
               "candidates' table": lambda: evaluation.build_list(P)}
    if hasattr(evaluation, "pass_two"):
        kernels["pass 2"] = lambda: evaluation.pass_two(P, *table)
    if hasattr(evaluation, "both_passes"):
        kernels["pass 1 and 2"] = lambda: evaluation.both_passes(P)
    return kernels


def measure(sides, args):
    """Each side's state, built in the order `args.first` names, then the kernels' rounds, printed."""
    built = {name: state_of(sides[name], args) for name in sorted(sides, key=lambda name: name != args.first)}
    sims = {name: built[name] for name in sides}
    kernels = {name: kernels_of(sim) for name, sim in sims.items()}
    for name, sim in sims.items():
        P = sim.particles
        print(f"{name}: {P.n_owned} particles at t = {sim.time:.6g} s, {int(P.n_neigh[: P.n_owned].sum())} "
              f"neighbours within 2h")
    for kernel in kernels["this"]:
        calls = {name: kernels[name][kernel] for name in sides if kernel in kernels[name]}
        for call in calls.values():
            call()
        seconds = {name: [] for name in calls}
        for _ in range(args.rounds):
            for name, call in calls.items():
                started = time.perf_counter()
                call()
                seconds[name].append(time.perf_counter() - started)
        line = "; ".join(f"{name} {1e3 * min(s):.2f} ms (median {1e3 * statistics.median(s):.2f})"
                         for name, s in seconds.items())
        if "against" in seconds:
            ratio = statistics.median(t / a for t, a in zip(seconds["this"], seconds["against"]))
            line += f"; this / against, median of {args.rounds} rounds: {ratio:.3f}"
        print(f"{kernel}: {line}")


RATIO = re.compile(r"^(.+): this .* this / against, median of \d+ rounds: ([\d.]+)$", re.M)


def both_orders(arguments):
    """The rounds in a process that builds this side first and in one that builds the other first, each printed,
    then each kernel's two ratios and their geometric mean."""
    ratios = {}
    for first in ("this", "against"):
        run = subprocess.run([sys.executable, __file__, *arguments, "--first", first], capture_output=True, text=True)
        if run.returncode != 0:
            sys.exit(f"the process building {first} first failed:\n{run.stderr[-3000:]}")
        print(f"[{first} built first]\n{run.stdout.rstrip()}")
        for kernel, ratio in RATIO.findall(run.stdout):
            ratios.setdefault(kernel, []).append(float(ratio))
    for kernel, (this_first, against_first) in ratios.items():
        print(f"{kernel}: this / against {this_first:.3f} with this built first, {against_first:.3f} with the other "
              f"built first; geometric mean {math.sqrt(this_first * against_first):.3f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", help="a case file (default: benchmark.py's dam break)")
    parser.add_argument("--until", type=float, default=0.003, help="with --case: the time of the state timed")
    parser.add_argument("--water", type=int, default=20000, help="the dam break's water particles (about)")
    parser.add_argument("--h-over-dx", type=float, default=1.3)
    parser.add_argument("--steps", type=int, default=300, help="the dam break's steps before the state timed")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--against", help="a folder whose parsph package is timed beside this one's")
    parser.add_argument("--rounds", type=int, default=40)
    parser.add_argument("--first", choices=("this", "against"),
                        help="build only this order's process (default: both, each in a process of its own)")
    args = parser.parse_args()
    if args.against and not (Path(args.against) / "parsph" / "__init__.py").is_file():
        parser.error(f"--against {args.against}: no parsph package in that folder")
    if args.against and args.first is None:
        both_orders(sys.argv[1:])
        return
    numba.set_num_threads(1)

    with tempfile.TemporaryDirectory(prefix="parsph_against_") as copy:
        # both sides copied and compiled afresh, so that neither is loaded from a cache the other lacks
        sides = {"this": package_of(Path(__file__).resolve().parents[1], "parsph_this", copy)}
        if args.against:
            sides["against"] = package_of(args.against, "parsph_against", copy)
        measure(sides, args)


if __name__ == "__main__":
    main()
