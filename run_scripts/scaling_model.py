"""Projected step time and parallel efficiency of the slab decomposition on 16 to 256 ranks, from measured figures.

Run on 2 ranks: it measures this machine's MPI latency, bandwidth and Allreduce time by ping-pong, then
projects, for the paper's 2.5 mm girder case and for a case ten times larger, with the latency and bandwidth
measured here (shared memory) and with those of a cluster interconnect (--cluster-latency-us and
--cluster-bandwidth-gbs, assumptions to set for the machine at hand):
  mpiexec -n 2 .venv/bin/python run_scripts/scaling_model.py --rate 2.24e6
--rate is the measured particle-steps per second of one core on the case (benchmark.py --case on 2 ranks, over
the ranks). The model, per rank and step (README, "Scaling model"):
  compute = (N / P + 2 halo_rows x HALO_ROW_COST) / rate + fixed
  exchange = 6 latencies (halo counts, halo rows, strain rows, to each of 2 partners)
             + 2 x halo_rows x (10 + 3 fields) x 8 B / bandwidth
  reductions = 2 Allreduce per step, each 2 log2(P) latencies (recursive doubling)
halo_rows = (water depth / dx) x (reach / dx), the particles within the halo's reach of a cut at the reservoir's
full depth; a slab holds at least that many (narrower slabs widen a rank's partners), which bounds P. `fixed`
(--fixed-ms) is the step's cost that does not shrink with the particles (Python and about 25 kernel launches).
"""
import argparse
import math
import statistics
import time

import numpy as np
from mpi4py import MPI

from parsph.particles import HALO_FIELDS, STRAIN_FIELDS

MESSAGES_PER_STEP = 6
ALLREDUCES_PER_STEP = 2
# a halo row costs what an owned row costs in the phases that touch it (grid, ghosts, packing): 2.44 of the 22.6 ms
# of a step of girder_condition_I.toml on 2 ranks (benchmark.py --case, 2026-12-15)
HALO_ROW_COST = 0.11


def ping_pong(comm, n_bytes, repeats):
    """Median one-way time of an n_bytes message between ranks 0 and 1."""
    buffer = np.zeros(max(n_bytes // 8, 1))
    times = []
    for _ in range(repeats):
        comm.Barrier()
        started = time.perf_counter()
        if comm.Get_rank() == 0:
            comm.Send(buffer, dest=1)
            comm.Recv(buffer, source=1)
        elif comm.Get_rank() == 1:
            comm.Recv(buffer, source=0)
            comm.Send(buffer, dest=0)
        times.append((time.perf_counter() - started) / 2)
    return statistics.median(times)


def allreduce_time(comm, repeats):
    values = np.zeros(5)
    out = np.empty_like(values)
    times = []
    for _ in range(repeats):
        comm.Barrier()
        started = time.perf_counter()
        comm.Allreduce(values, out, op=MPI.MAX)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def project(n_particles, depth, dx, reach, rate, fixed, latency, bandwidth, ranks):
    """Step time [s], its parts and the efficiency on `ranks` ranks (None past the slab limit)."""
    halo_rows = (depth / dx) * (reach / dx)
    owned = n_particles / ranks
    if owned < halo_rows:
        return None
    compute = (owned + 2 * halo_rows * HALO_ROW_COST) / rate + fixed
    exchange = MESSAGES_PER_STEP * latency + 2 * halo_rows * (len(HALO_FIELDS) + len(STRAIN_FIELDS)) * 8 / bandwidth
    reductions = ALLREDUCES_PER_STEP * 2 * math.log2(ranks) * latency
    step = compute + exchange + reductions
    return {"step": step, "compute": compute, "communication": exchange + reductions,
            "efficiency": (n_particles / rate) / (ranks * step), "halo_over_owned": 2 * halo_rows / owned}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, required=True, help="measured particle-steps per second of one core")
    parser.add_argument("--fixed-ms", type=float, default=0.25,
                        help="measured fixed cost of a step (benchmark.py's step time for a few hundred particles)")
    parser.add_argument("--cluster-latency-us", type=float, default=1.5, help="assumed interconnect latency")
    parser.add_argument("--cluster-bandwidth-gbs", type=float, default=10.0, help="assumed interconnect bandwidth")
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    if comm.Get_size() != 2:
        raise SystemExit("run on 2 ranks: mpiexec -n 2 python run_scripts/scaling_model.py --rate R")
    latency = ping_pong(comm, 8, args.repeats)
    big = 1 << 20
    bandwidth = big / (ping_pong(comm, big, args.repeats // 4) - latency)
    reduce_2 = allreduce_time(comm, args.repeats)
    if comm.Get_rank() != 0:
        return
    print(f"measured here, 2 ranks: latency {latency * 1e6:.2f} us, bandwidth {bandwidth / 1e9:.2f} GB/s, "
          f"Allreduce of 5 doubles {reduce_2 * 1e6:.2f} us; compute rate {args.rate / 1e6:.2f} M particle-steps/s "
          f"per core and a fixed {args.fixed_ms:.2f} ms a step (given)")
    # the paper's case, and the same flume ten times finer in particles (dx / sqrt(10))
    cases = [("paper's 2.5 mm case", 98_786, 0.30, 0.0025),
             ("10 x: dx = 0.79 mm", 987_860, 0.30, 0.0025 / math.sqrt(10))]
    networks = [("shared memory, measured", latency, bandwidth),
                ("cluster, assumed", args.cluster_latency_us * 1e-6, args.cluster_bandwidth_gbs * 1e9)]
    print("| case | network | ranks | particles per rank | step [ms] | compute and fixed [ms] | communication [ms] | "
          "efficiency | halo rows / owned |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, n, depth, spacing in cases:
        reach = 2.25 * spacing  # 2h + the migration skin dx / 4, h = dx ([parallel] strain_halo = "exchange")
        limit = n / ((depth / spacing) * (reach / spacing))
        for network, lat, bw in networks:
            for ranks in (16, 64, 256):
                p = project(n, depth, spacing, reach, args.rate, 1e-3 * args.fixed_ms, lat, bw, ranks)
                if p is None:
                    print(f"| {name} | {network} | {ranks} | {n / ranks:.0f} | past the slab limit of {limit:.0f} "
                          f"ranks | | | | |")
                    continue
                print(f"| {name} | {network} | {ranks} | {n / ranks:.0f} | {p['step'] * 1e3:.3f} | "
                      f"{p['compute'] * 1e3:.3f} | {p['communication'] * 1e3:.3f} | {p['efficiency']:.2f} | "
                      f"{p['halo_over_owned']:.2f} |")
    for name, n, depth, spacing in cases:
        rows = (depth / spacing) * 2.25
        print(f"{name}: a slab of the full-depth reservoir holds at least {rows:.0f} particles (the halo's reach), "
              f"so at "
              f"most {n / rows:.0f} ranks keep two partners each")


if __name__ == "__main__":
    main()
