"""Throughput of the solver on a 2-D dam break: particle-steps and neighbour pairs per second, memory, phases.

Prints medians of several repeats of a fixed number of steps; the first force evaluation (JIT compile
or cache load) is timed apart, and a small warm-up run loads every kernel before the memory baseline is
taken, so the peak memory per particle holds the particles' data, not the compiled code. A particle-step
is one force evaluation of one particle (water and wall virtual particles both count). Usage:
  python run_scripts/benchmark.py [--water 20000] [--steps 200] [--repeats 3] [--h-over-dx 1.0]
  python run_scripts/benchmark.py --ranks 1 2 --water 20000 80000 320000 --h-over-dx 1.3   # the table
  python run_scripts/benchmark.py --ranks 1 2 --water 100000 --io   # and the cost of a particle file and its VTK
  mpiexec -n 2 python run_scripts/benchmark.py --case run_scripts/girder_condition_I.toml --span 0.02
      # a case file's full method (gate, girder ghosts, forces, gauges, outputs) over --span seconds of flow from
      # its start, or from --checkpoint, extrapolated to its end time
"""
import argparse
import json
import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI



def dam_break_case(n_water, h_over_dx, strain_halo="exchange", overrides=()):
    """Water block 2:1 (length:height) of about n_water particles in a tank four times its length, with
    'section.key=value' overrides (e.g. sph.density_diffusion="fourtakas")."""
    from parsph.config import validate
    return validate(dam_break_raw(n_water, h_over_dx, strain_halo, overrides), "<benchmark>")


def dam_break_raw(n_water, h_over_dx, strain_halo="exchange", overrides=()):
    """dam_break_case's case as the table a case file would hold, before validation."""
    from parsph.config import parse_override
    height = 0.25
    length = 2 * height
    spacing = math.sqrt(length * height / n_water)
    raw = {
        "case": {"name": "benchmark"},
        "geometry": {"type": "tank", "length": 4 * length, "wall_height": 2 * height, "water_length": length,
                     "water_height": height},
        # the wide halo serves the strain rate of the evaluation's first walk over the pairs
        "sph": {"spacing": spacing, "h_over_dx": h_over_dx,
                **({"viscous_strain": "current"} if strain_halo == "wide" else {})},
        "time": {"end_time": 10.0},
        "parallel": {"rebalance_interval": 50, "strain_halo": strain_halo},
        "output": {"progress": False},
    }
    for text in overrides:
        section, key, value = parse_override(text)
        raw.setdefault(section, {})[key] = value
    return raw


def rss_bytes():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def measure(args):
    """Run on COMM_WORLD; rank 0 returns the figures."""
    import numba

    from parsph.cli import configure_threads
    from parsph.evaluation import PhaseTimers
    from parsph.particles import FLUID
    from parsph.solver import Simulation

    # --independent: every process runs the whole case on its own, all at once, to show what the machine
    # gives one core while the others are busy too
    comm = MPI.COMM_SELF if args.independent else MPI.COMM_WORLD
    threads = configure_threads(MPI.COMM_WORLD, args.threads)
    warm_up = Simulation(dam_break_case(2000, args.h_over_dx, args.strain_halo, args.set), comm)
    for _ in range(3):
        warm_up.step(warm_up.next_dt())
    del warm_up
    rss_before = rss_bytes()
    case = dam_break_case(args.water, args.h_over_dx, args.strain_halo, args.set)
    started = time.perf_counter()
    sim = Simulation(case, comm)
    first = time.perf_counter() - started
    P = sim.particles
    n_particles = int(sim.domain.sum([P.n_owned])[0])
    n_water = int(sim.domain.sum([np.count_nonzero(P.fluid_mask())])[0])
    rates, pair_rates, phase_runs = [], [], []
    builds_before = sim.evaluation.list_builds
    for _ in range(args.repeats):
        sim.timers.clear()
        pairs = 0
        MPI.COMM_WORLD.Barrier()
        t0 = time.perf_counter()
        for _ in range(args.steps):
            sim.step(sim.next_dt())
            pairs += int(P.n_neigh[: P.n_owned][P.kind[: P.n_owned] == FLUID].sum())
        elapsed = sim.domain.max(time.perf_counter() - t0)
        rates.append(n_particles * args.steps / elapsed)
        pair_rates.append(sim.domain.sum([pairs])[0] / elapsed)
        phase_runs.append({name: sim.domain.max(sim.timers.get(name, 0.0)) / args.steps for name in PhaseTimers.NAMES})
    peak = sim.domain.sum([rss_bytes() - rss_before])[0]
    builds = sim.evaluation.list_builds - builds_before
    io = measure_output(sim, args.repeats) if args.io else None
    median = statistics.median(rates)
    best = rates.index(statistics.median_low(rates))  # the phases of the median run (of an even count, the lower)
    return {
        "ranks": comm.Get_size(), "threads": threads, "alongside": MPI.COMM_WORLD.Get_size() - comm.Get_size(),
        "numba_threading_layer": numba.threading_layer(),
        "water": n_water, "particles": n_particles, "h_over_dx": args.h_over_dx, "first_evaluation_s": first,
        "rates": rates, "rate": median, "pair_rate": statistics.median(pair_rates),
        "neighbours": statistics.median(pair_rates) / median * n_particles / n_water,
        "bytes_per_particle": peak / n_particles, "peak_rss": sim.domain.sum([rss_bytes()])[0],
        "phases": phase_runs[best],
        "load_ratio": sim.domain.load_ratio(P.owned("kind")), "io": io,
        "halo_rows": int(sim.domain.sum([P.n_halo])[0]),
        "list_builds": builds, "timed_steps": args.repeats * args.steps, "skin": case.parallel.neighbour_skin,
    }


def measure_case(args):
    """A case file's whole run loop, plugins and all, over args.span s of flow in args.repeats stretches, on
    COMM_WORLD; rank 0 returns the figures. The outputs go to a temporary folder, deleted afterwards."""
    from parsph.cli import case_of_checkpoint, configure_threads
    from parsph.config import load_case
    from parsph.evaluation import PhaseTimers
    from parsph.hdf5io import choose_mode
    from parsph.plugins import build_outputs
    from parsph.solver import Simulation

    comm = MPI.COMM_WORLD
    threads = configure_threads(comm, args.threads)
    checkpoint = Path(args.checkpoint) if args.checkpoint else None
    case = case_of_checkpoint(checkpoint, args.set) if checkpoint else load_case(args.case, args.set)
    folder = Path(comm.bcast(tempfile.mkdtemp(prefix="parsph_case_") if comm.Get_rank() == 0 else None))
    try:
        plugins = build_outputs(case, folder, quiet=True, hdf5_mode=choose_mode(case.output.hdf5_mode))
        started = time.perf_counter()
        sim = Simulation(case, comm, plugins, checkpoint)
        first = time.perf_counter() - started
        # the first steps load the integrator's and the plugins' kernels
        sim.run(until=sim.time + 0.1 * args.span)
        t_start = sim.time
        stretch = args.span / args.repeats
        seconds_per_flow_second, rates, phase_runs, steps = [], [], [], 0
        builds_before = sim.evaluation.list_builds
        for _ in range(args.repeats):
            sim.timers.clear()
            steps_before, evaluations_before, t_before = sim.step_count, sim.counters.particle_evaluations, sim.time
            comm.Barrier()
            t0 = time.perf_counter()
            sim.run(until=sim.time + stretch)
            elapsed = sim.domain.max(time.perf_counter() - t0)
            evaluations = sim.domain.sum([sim.counters.particle_evaluations - evaluations_before])[0]
            n_steps = sim.step_count - steps_before
            steps += n_steps
            seconds_per_flow_second.append(elapsed / (sim.time - t_before))
            rates.append(evaluations / elapsed)
            phase_runs.append({name: sim.domain.max(sim.timers.get(name, 0.0)) / n_steps for name in PhaseTimers.NAMES})
        n_particles = int(sim.domain.sum([sim.particles.n_owned])[0])
        builds = sim.evaluation.list_builds - builds_before
    finally:
        comm.Barrier()
        if comm.Get_rank() == 0:
            shutil.rmtree(folder, ignore_errors=True)
    median = statistics.median(seconds_per_flow_second)
    median_run = seconds_per_flow_second.index(statistics.median_low(seconds_per_flow_second))
    return {"case": case.case.name, "source": str(checkpoint or args.case), "ranks": comm.Get_size(),
            "threads": threads, "particles": n_particles, "first_evaluation_s": first, "t_start": t_start,
            "t_end": sim.time, "steps": steps, "end_time": case.time.end_time,
            "seconds_per_flow_second": seconds_per_flow_second, "rates": rates,
            "step_ms": 1e3 * median * (sim.time - t_start) / steps,
            "extrapolated_minutes": median * (case.time.end_time - t_start) / 60.0,
            "phases": phase_runs[median_run], "list_builds": builds, "timed_steps": steps,
            "skin": case.parallel.neighbour_skin}


def list_line(result):
    """How often the neighbour list was built, the skin's figure of merit."""
    if not result["skin"]:
        return "  neighbour list: the cells scanned every step ([parallel] neighbour_skin = 0)"
    every = (f", every {result['timed_steps'] / result['list_builds']:.1f} steps" if result["list_builds"] else "")
    return (f"  neighbour list within a skin of {result['skin']:g} dx: built {result['list_builds']} times in "
            f"{result['timed_steps']} steps{every}")


def phase_line(phases, step_ms=None):
    """The time of each phase of a step (the slowest rank's), and their sum, as the reports print it."""
    total = sum(phases.values())
    of = f" of {step_ms:.2f}" if step_ms is not None else ""
    return ("  per step: " + ", ".join(f"{name} {1e3 * t:.2f} ms" for name, t in phases.items() if t > 0)
            + f" (sum {1e3 * total:.2f} ms{of})")


def report_case(result):
    print(f"{result['case']} ({result['source']}) on {result['ranks']} rank(s) x {result['threads']} thread(s): "
          f"{result['particles']} particles, t = {result['t_start']:.4g} to {result['t_end']:.4g} s in "
          f"{result['steps']} steps")
    print(f"  first evaluation (JIT compile or cache load): {result['first_evaluation_s']:.2f} s")
    print(f"  wall seconds per second of flow: {statistics.median(result['seconds_per_flow_second']):.0f} (median; "
          f"runs {', '.join(f'{s:.0f}' for s in result['seconds_per_flow_second'])}); {result['step_ms']:.2f} ms a "
          f"step; particle-steps per second {statistics.median(result['rates']) / 1e6:.3f} M over all ranks")
    print(f"  extrapolated to the end time {result['end_time']:.4g} s: {result['extrapolated_minutes']:.1f} minutes "
          f"(at this stretch's cost per second of flow)")
    print(list_line(result))
    print(phase_line(result["phases"], result["step_ms"]))


def measure_output(sim, repeats):
    """Seconds per particle file and bytes per particle in each HDF5 mode, the VTK pieces the ranks write from
    memory during a run, and the same from the file on rank 0 alone (`parsph export`)."""
    import h5py

    from parsph.outputs import ParticleOutput
    from parsph.vtk import export_step
    comm = sim.domain.comm
    folder = Path(comm.bcast(tempfile.mkdtemp(prefix="parsph_io_") if comm.Get_rank() == 0 else None))
    n_particles = int(sim.domain.sum([sim.particles.n_owned])[0])
    figures = {}

    def timed(write, *args):
        seconds = []
        for _ in range(repeats):
            comm.Barrier()
            started = time.perf_counter()
            write(*args)
            seconds.append(sim.domain.max(time.perf_counter() - started))
        return seconds

    def pieces_bytes(run_dir):
        return sum(piece.stat().st_size for piece in (run_dir / "vtk").glob("particles_000000_p*.vtp"))

    for mode in ("mpio", "gather") if h5py.get_config().mpi else ("gather",):
        writer = ParticleOutput(folder / mode, 1.0, mode, vtk=False)
        if comm.Get_rank() == 0:
            (folder / mode / "particles").mkdir(parents=True)
        comm.Barrier()
        seconds = timed(writer.write, sim)
        path = folder / mode / "particles" / "particles_000000.h5"
        figures[mode] = {"seconds": seconds, "bytes_per_particle": path.stat().st_size / n_particles}
    pieces = ParticleOutput(folder / "pieces", 1.0, mode, vtk=True)
    if comm.Get_rank() == 0:
        (folder / "pieces" / "vtk").mkdir(parents=True)
    comm.Barrier()
    fields, walls = pieces.contents(sim)
    seconds = timed(pieces.write_vtk, comm, path, fields, walls)
    figures["vtk"] = {"seconds": seconds, "bytes_per_particle": pieces_bytes(folder / "pieces") / n_particles}
    if comm.Get_rank() == 0:
        seconds = []
        for _ in range(repeats):
            started = time.perf_counter()
            export_step(path, folder)
            seconds.append(time.perf_counter() - started)
        figures["export"] = {"seconds": seconds, "bytes_per_particle": pieces_bytes(folder) / n_particles}
        shutil.rmtree(folder)
    return figures


def report(result):
    alongside = f", {result['alongside']} identical run(s) alongside" if result["alongside"] else ""
    print(f"{result['ranks']} rank(s) x {result['threads']} thread(s){alongside}: {result['water']} water + "
          f"{result['particles'] - result['water']} wall particles, h/dx = {result['h_over_dx']}")
    print(f"  first evaluation (JIT compile or cache load): {result['first_evaluation_s']:.2f} s")
    print(f"  particle-steps per second: {result['rate'] / 1e6:.3f} M (median; runs "
          f"{', '.join(f'{r / 1e6:.3f}' for r in result['rates'])})")
    print(f"  neighbour pairs per second: {result['pair_rate'] / 1e6:.2f} M; mean neighbours per water particle "
          f"{result['neighbours']:.1f}; load ratio {result['load_ratio']:.3f}; halo rows {result['halo_rows']}")
    print(f"  peak memory above the warmed-up start: {result['bytes_per_particle']:.0f} B per particle "
          f"(peak resident size {result['peak_rss'] / 2**20:.0f} MiB, all ranks)")
    print(list_line(result))
    print(phase_line(result["phases"]))
    for name, figures in (result["io"] or {}).items():
        what = {"vtk": "VTK pieces from memory, every rank (a run)", "export": "VTK pieces from the file, rank 0 "
                "(parsph export)"}.get(name, f"particle file, hdf5_mode {name}")
        print(f"  {what}: {statistics.median(figures['seconds']):.3f} s (median; runs "
              f"{', '.join(f'{t:.3f}' for t in figures['seconds'])}), "
              f"{figures['bytes_per_particle']:.0f} B per particle")


def summary(results):
    """One line per run: the figures the performance table in the README quotes."""
    print(f"{'particles':>10} {'ranks x threads':>19} {'M part-steps/s':>14} {'M pairs/s':>9} {'neighbours':>10} "
          f"{'B/particle':>10} {'cost vs smallest':>16} {'speedup vs 1 rank':>17}")
    smallest = {}
    one_rank = {}
    for r in results:
        layout = (r["ranks"], r["threads"], r["alongside"])
        cost = r["ranks"] * r["threads"] / r["rate"]
        smallest.setdefault(layout, cost)
        if layout == (1, 1, 0):
            one_rank[r["water"]] = r["rate"]
        speedup = r["rate"] / one_rank[r["water"]] if r["water"] in one_rank else float("nan")
        label = f"{r['ranks']} x {r['threads']}" + (f" (+{r['alongside']} alone)" if r["alongside"] else "")
        print(f"{r['particles']:>10} {label:>19} {r['rate'] / 1e6:>14.3f} "
              f"{r['pair_rate'] / 1e6:>9.2f} {r['neighbours']:>10.1f} {r['bytes_per_particle']:>10.0f} "
              f"{cost / smallest[layout]:>16.2f} {speedup:>17.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--water", type=int, nargs="+", default=[20000], help="water particles (about), one or more")
    parser.add_argument("--steps", type=int, default=200, help="steps per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--h-over-dx", type=float, default=1.0)
    parser.add_argument("--threads", type=int, default=0, help="Numba threads per rank (default: cores / ranks)")
    parser.add_argument("--ranks", type=int, nargs="+", help="scaling mode: run each rank count under mpiexec")
    parser.add_argument("--strain-halo", default="exchange", choices=["exchange", "wide"],
                        help="[parallel] strain_halo: a second exchange after pass 1, or a 4h halo")
    parser.add_argument("--io", action="store_true",
                        help="also time writing a particle file in each HDF5 mode and its VTK pieces")
    parser.add_argument("--independent", action="store_true",
                        help="with --ranks N: N single-rank runs at once instead of one N-rank run")
    parser.add_argument("--case", help="time this case file's full run loop instead of the dam break")
    parser.add_argument("--checkpoint", help="with --case: start from this checkpoint of the case (a flowing state)")
    parser.add_argument("--span", type=float, default=0.02, help="with --case: seconds of flow to time")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override a value of the case (repeatable): the dam break's or --case's")
    parser.add_argument("--json", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if (args.case or args.checkpoint) and args.ranks:
        parser.error("--ranks is the dam break's scaling mode; time a case on N ranks with "
                     "mpiexec -n N python run_scripts/benchmark.py --case CASE")
    if args.case or args.checkpoint:
        result = measure_case(args)
        if MPI.COMM_WORLD.Get_rank() == 0:
            report_case(result)
        return
    if args.ranks:
        results = []
        for water in args.water:
            for ranks in args.ranks:
                with tempfile.TemporaryDirectory() as tmp:
                    out = Path(tmp) / "result.json"
                    mpiexec = (shutil.which("mpiexec", path=str(Path(sys.executable).parent))
                               or shutil.which("mpiexec"))
                    # each rank pinned to its cores, as on a cluster: 2-rank rates were 1-3 % higher and steadier
                    cores = args.threads or max(1, (os.cpu_count() or 1) // ranks)
                    command = [mpiexec, "-bind-to", f"core:{cores}", "-n", str(ranks), sys.executable, __file__,
                               "--json", str(out),
                               "--water", str(water), "--steps", str(args.steps), "--repeats", str(args.repeats),
                               "--h-over-dx", str(args.h_over_dx), "--threads", str(args.threads),
                               "--strain-halo", args.strain_halo] + ["--io"] * args.io
                    command += ["--independent"] * args.independent
                    command += [option for text in args.set for option in ("--set", text)]
                    subprocess.run(command, check=True)
                    results.append(json.loads(out.read_text()))
                report(results[-1])
        summary(results)
        return
    args.water = args.water[0]
    result = measure(args)
    if MPI.COMM_WORLD.Get_rank() == 0:
        if args.json:
            Path(args.json).write_text(json.dumps(result))
        else:
            report(result)


if __name__ == "__main__":
    main()
