"""run_scripts/benchmark.py runs on 1 and 2 ranks and reports every figure issue 7 asks for (no speed is asserted)."""
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from parsph.ownership import SORT_INTERVAL

BENCHMARK = Path(__file__).resolve().parents[1] / "run_scripts" / "benchmark.py"

pytestmark = [pytest.mark.mpi, pytest.mark.slow]


def test_the_benchmark_reports_rates_pairs_neighbours_memory_and_every_phase_on_one_and_two_ranks():
    run = subprocess.run([sys.executable, str(BENCHMARK), "--ranks", "1", "2", "--water", "5000", "--steps", "5",
                          "--repeats", "2", "--h-over-dx", "1.3", "--threads", "1"],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    out = run.stdout
    rows = re.findall(r"^\s+(\d+)\s+(\d) x (\d)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)$",
                      out, re.M)
    assert [(r[1], r[2]) for r in rows] == [("1", "1"), ("2", "1")], out
    for particles, _, _, rate, pairs, neighbours, memory, _, speedup in rows:
        # water and wall particles, the same case on both; larger than the 2 000-particle warm-up, whose peak
        # memory the figure is measured above
        assert int(particles) == int(rows[0][0]) > 5000
        assert float(rate) > 0 and float(pairs) > 0 and int(memory) > 0
        # h = 1.3 dx holds about 20 neighbours within 2h in the bulk; a 5 000-particle block has much surface
        assert 12.0 < float(neighbours) < 21.0
        assert float(speedup) > 0
    # the paper's scheme walks the pairs once (viscous_strain = "previous"): no strain rate travels in between
    for phase in ("neighbour search", "pass 1 and 2", "ghosts", "halo", "migration", "integration", "reductions"):
        assert len(re.findall(rf"per step: .*\b{phase} [\d.]+ ms", out)) == 2, phase
    assert out.count("first evaluation (JIT compile or cache load)") == 2
    # the default skin's list, built at the start and then within the skin
    assert len(re.findall(r"neighbour list within a skin of 0.2 dx: built [1-9]\d* times in 10 steps", out)) == 2, out


def test_the_case_mode_times_a_case_files_whole_loop_on_two_ranks_and_extrapolates_to_its_end_time():
    from helpers import MPIEXEC
    case = Path(__file__).resolve().parents[1] / "run_scripts" / "girder_coarse.toml"
    before = set(Path(tempfile.gettempdir()).glob("parsph_case_*"))
    run = subprocess.run([MPIEXEC, "-n", "2", sys.executable, str(BENCHMARK), "--case", str(case), "--span", "0.004",
                          "--repeats", "2", "--threads", "1", "--set", "time.end_time=0.4"],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    out = run.stdout
    header = re.search(r"on 2 rank\(s\) x 1 thread\(s\): (\d+) particles, t = ([\d.e-]+) to ([\d.e-]+) s in (\d+) "
                       r"steps", out)
    assert header, out
    t_start, t_end = float(header[2]), float(header[3])
    # a tenth of the span warms up, then the two stretches of half the span each
    assert t_start == pytest.approx(0.0004, abs=1e-4) and t_end - t_start == pytest.approx(0.004, rel=1e-3)
    per_second = re.search(r"wall seconds per second of flow: (\d+) \(median; runs (\d+), (\d+)\); ([\d.]+) ms a step",
                           out)
    assert per_second, out
    minutes = float(re.search(r"extrapolated to the end time 0.4 s: ([\d.]+) minutes", out)[1])
    # the median of two is their mean; 0.4 s less the warm-up at that cost (both figures printed rounded)
    mean = (int(per_second[2]) + int(per_second[3])) / 2
    assert minutes == pytest.approx(mean * (0.4 - t_start) / 60, rel=0.02, abs=0.06)
    for phase in ("pass 1 and 2", "ghosts", "halo", "integration"):
        assert re.search(rf"per step: .*\b{phase} [\d.]+ ms", out), phase
    built = re.search(r"neighbour list within a skin of 0.2 dx: built (\d+) times in (\d+) steps, every ([\d.]+) steps",
                      out)
    # built again at each reordering by cell, or sooner
    assert built and int(built[2]) == int(header[4]) and int(built[1]) >= max(int(built[2]) // SORT_INTERVAL, 1), out
    assert set(Path(tempfile.gettempdir()).glob("parsph_case_*")) == before, "the temporary outputs were left behind"


# what kernel_benchmark.py times: the two passes, the one walk that replaces them, the candidates' build
KERNELS = ("pass 1", "candidates' table", "pass 2", "pass 1 and 2")


def test_the_kernel_benchmark_times_each_kernel_against_another_checkout_on_the_same_state_in_both_build_orders():
    root = Path(__file__).resolve().parents[1]
    script = root / "run_scripts" / "kernel_benchmark.py"
    run = subprocess.run([sys.executable, str(script), "--water", "2000", "--steps", "20", "--rounds", "3",
                          "--against", str(root)], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    out = run.stdout
    orders = re.split(r"^\[(this|against) built first\]$", out, flags=re.M)
    assert orders[1::2] == ["this", "against"], out
    for first, section in zip(orders[1::2], orders[2::2]):
        states = re.findall(r"^(this|against): (\d+) particles at t = ([\d.e-]+) s, (\d+) neighbours within 2h$",
                            section, re.M)
        # each side ran its own copy of the dam break to the same state, in the order the process names
        assert [s[0] for s in states] == ["this", "against"] and states[0][1:] == states[1][1:], section
        assert int(states[0][3]) > 10 * int(states[0][1])
        for kernel in KERNELS:
            line = re.search(rf"^{kernel}: this ([\d.]+) ms \(median ([\d.]+)\); against ([\d.]+) ms \(median "
                             rf"([\d.]+)\); this / against, median of 3 rounds: ([\d.]+)$", section, re.M)
            assert line, (first, kernel, section)
            assert all(float(value) > 0 for value in line.groups())
    for kernel in KERNELS:
        ratios = [float(re.search(rf"^{kernel}: this .* this / against, median of 3 rounds: ([\d.]+)$", section,
                                  re.M)[1]) for section in orders[2::2]]
        both = re.search(rf"^{kernel}: this / against ([\d.]+) with this built first, ([\d.]+) with the other built "
                         rf"first; geometric mean ([\d.]+)$", out, re.M)
        assert both and [float(both[1]), float(both[2])] == ratios, (kernel, out)
        assert float(both[3]) == pytest.approx((ratios[0] * ratios[1]) ** 0.5, abs=1.5e-3)
    missing = subprocess.run([sys.executable, str(script), "--against", str(root / "docs")], capture_output=True,
                             text=True, timeout=60)
    assert missing.returncode == 2 and "no parsph package in that folder" in missing.stderr
