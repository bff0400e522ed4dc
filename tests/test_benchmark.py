"""run_scripts/benchmark.py runs on 1 and 2 ranks and reports every figure issue 7 asks for (no speed is asserted)."""
import re
import subprocess
import sys
from pathlib import Path

BENCHMARK = Path(__file__).resolve().parents[1] / "run_scripts" / "benchmark.py"


def test_the_benchmark_reports_rates_pairs_neighbours_memory_and_every_phase_on_one_and_two_ranks():
    run = subprocess.run([sys.executable, str(BENCHMARK), "--ranks", "1", "2", "--water", "2000", "--steps", "5",
                          "--repeats", "2", "--h-over-dx", "1.3", "--threads", "1"],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    out = run.stdout
    rows = re.findall(r"^\s+(\d+)\s+(\d) x (\d)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)$",
                      out, re.M)
    assert [(r[1], r[2]) for r in rows] == [("1", "1"), ("2", "1")], out
    for particles, _, _, rate, pairs, neighbours, memory, _, speedup in rows:
        assert int(particles) == int(rows[0][0]) > 2000  # water and wall particles, the same case on both
        assert float(rate) > 0 and float(pairs) > 0 and int(memory) > 0
        # h = 1.3 dx holds about 20 neighbours within 2h in the bulk; a 2 000-particle block has much surface
        assert 12.0 < float(neighbours) < 21.0
        assert float(speedup) > 0
    for phase in ("neighbour search", "pass 1", "pass 2", "ghosts", "halo", "strain exchange", "migration",
                  "integration", "reductions"):
        assert len(re.findall(rf"per step: .*\b{phase} [\d.]+ ms", out)) == 2, phase
    assert out.count("first evaluation (JIT compile or cache load)") == 2
