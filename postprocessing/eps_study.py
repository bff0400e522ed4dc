"""The paper's XSPH study: compare runs that differ in eps (impact time, speed before impact, drag, overtopping).

Usage: python postprocessing/eps_study.py RUN_DIR [RUN_DIR ...] [--out eps_study.png]
Reads only each run's forces.csv, diagnostics.csv and run.json; prints one row per run and overlays the
forces (postprocessing/plot_forces.py).
"""
import argparse
import json
from pathlib import Path

import numpy as np

from plot_forces import centred_average, impact_time, plot

WINDOW = 1.0  # s after impact over which the mean drag is taken


def summarise(run_dir):
    run_dir = Path(run_dir)
    forces = np.genfromtxt(run_dir / "forces.csv", delimiter=",", names=True)
    diag = np.genfromtxt(run_dir / "diagnostics.csv", delimiter=",", names=True)
    case = json.loads((run_dir / "run.json").read_text())["case"]
    t, fx = forces["t_s"], forces["Fx_Nm"]
    impact = impact_time(t, fx)  # the bore's arrival as plot_forces marks it: first |Fx| above 0.5 N/m
    impact = float("nan") if impact is None else impact
    before = (diag["t"] >= impact - 0.2) & (diag["t"] <= impact)
    during = (t >= impact) & (t <= impact + WINDOW)
    over = np.flatnonzero(diag["n_over_girder"] > 0)
    average = centred_average(t, fx, 0.1)
    return {"run": run_dir.name, "eps": case["sph"]["xsph_eps"], "impact_s": impact,
            "speed_before_impact": float(diag["max_speed"][before].max()) if before.any() else float("nan"),
            "mean_drag": float(fx[during].mean()) if during.any() else float("nan"),
            "peak_drag_avg": float(average.max()), "peak_drag_avg_t": float(t[np.argmax(average)]),
            "overtops_at": float(diag["t"][over[0]]) if len(over) else float("nan"),
            "max_over_girder": int(diag["n_over_girder"].max())}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", default="eps_study.png")
    args = parser.parse_args()
    rows = [summarise(r) for r in args.runs]
    print(f"{'run':24s} {'eps':>6s} {'impact [s]':>10s} {'max speed 0.2 s before [m/s]':>28s} "
          f"{'mean drag over 1 s [N/m]':>24s} {'peak 0.1 s drag [N/m] at [s]':>28s} {'overtops at [s]':>15s}")
    for r in rows:
        print(f"{r['run']:24s} {r['eps']:6.3f} {r['impact_s']:10.3f} {r['speed_before_impact']:28.3f} "
              f"{r['mean_drag']:24.2f} {r['peak_drag_avg']:18.2f} at {r['peak_drag_avg_t']:5.2f} "
              f"{r['overtops_at']:15.3f}")
    print(plot(args.runs, args.out))


if __name__ == "__main__":
    main()
