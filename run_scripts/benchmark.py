"""Throughput of the solver on a 2-D dam break: particle-steps and neighbour pairs per second, memory.

Prints medians of several repeats of a fixed number of steps; the first force evaluation (JIT compile
or cache load) is timed apart. Usage: python run_scripts/benchmark.py [--water 20000] [--steps 200]
"""
import argparse
import math
import resource
import statistics
import time

import numba
import numpy as np
from mpi4py import MPI

from parsph.config import validate
from parsph.particles import FLUID


def dam_break_case(n_water, h_over_dx):
    """Water block 2:1 (length:height) of about n_water particles in a tank four times its length."""
    height = 0.25
    length = 2 * height
    spacing = math.sqrt(length * height / n_water)
    return validate({
        "case": {"name": "benchmark"},
        "geometry": {"type": "tank", "length": 4 * length, "wall_height": 2 * height, "water_length": length,
                     "water_height": height},
        "sph": {"spacing": spacing, "h_over_dx": h_over_dx},
        "time": {"end_time": 10.0},
        "output": {"progress": False},
    }, "<benchmark>")


def rss_bytes():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--water", type=int, default=20000, help="water particles (about)")
    parser.add_argument("--steps", type=int, default=200, help="steps per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--h-over-dx", type=float, default=1.0)
    parser.add_argument("--threads", type=int, default=0, help="Numba threads (default: Numba's)")
    args = parser.parse_args()
    if args.threads:
        numba.set_num_threads(args.threads)
    from parsph.solver import Simulation

    rss_before = rss_bytes()
    case = dam_break_case(args.water, args.h_over_dx)
    started = time.perf_counter()
    sim = Simulation(case, MPI.COMM_WORLD)
    first = time.perf_counter() - started
    P = sim.particles
    n_particles = P.n_owned
    n_water = int(np.count_nonzero(P.fluid_mask()))
    rates, pair_rates = [], []
    for _ in range(args.repeats):
        pairs = 0
        elapsed = 0.0
        for _ in range(args.steps):
            dt = sim.next_dt()
            t0 = time.perf_counter()
            sim.step(dt)
            elapsed += time.perf_counter() - t0
            pairs += int(P.n_neigh[: P.n_owned][P.kind[: P.n_owned] == FLUID].sum())
        rates.append(n_particles * args.steps / elapsed)
        pair_rates.append(pairs / elapsed)
    peak = rss_bytes()
    print(f"dam break: {n_water} water + {n_particles - n_water} wall particles, h/dx = {args.h_over_dx}, "
          f"{numba.get_num_threads()} Numba threads, {MPI.COMM_WORLD.Get_size()} rank(s)")
    print(f"first evaluation (JIT compile or cache load): {first:.2f} s")
    print(f"particle-steps per second: {statistics.median(rates) / 1e6:.3f} M "
          f"(median of {args.repeats} x {args.steps} steps; runs {', '.join(f'{r / 1e6:.3f}' for r in rates)})")
    print(f"neighbour pairs per second: {statistics.median(pair_rates) / 1e6:.2f} M, "
          f"mean neighbours per water particle {statistics.median(pair_rates) / statistics.median(rates) * n_particles / n_water:.1f}")
    print(f"peak memory: {(peak - rss_before) / n_particles:.0f} B per particle above start-up "
          f"({peak / 2**20:.0f} MiB resident)")


if __name__ == "__main__":
    main()
