"""Drag and lift histories from forces.csv: raw and the 0.1 s moving average, one run or several on one figure.

Usage: python postprocessing/plot_forces.py RUN_DIR [RUN_DIR ...] [--out forces.png] [--window 0.1]
Reads only the runs' output files (forces.csv, run.json).
"""
import argparse
import json
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read_forces(run_dir):
    data = np.genfromtxt(Path(run_dir) / "forces.csv", delimiter=",", names=True)
    return data["t_s"], data["Fx_Nm"], data["Fy_Nm"]


def centred_average(t, values, window):
    """Centred moving average over `window` seconds of evenly sampled values."""
    step = np.median(np.diff(t)) if len(t) > 1 else window
    n = max(1, int(round(window / step)))
    kernel = np.ones(n) / n
    return np.convolve(values, kernel, mode="same")


def label_of(run_dir):
    record = Path(run_dir) / "run.json"
    if record.exists():
        case = json.loads(record.read_text())["case"]
        return f"{case['case']['name']} (eps = {case['sph']['xsph_eps']:g}, dx = {case['sph']['spacing'] * 1e3:g} mm)"
    return str(run_dir)


def plot(run_dirs, out, window=0.1):
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for run_dir in run_dirs:
        t, fx, fy = read_forces(run_dir)
        label = label_of(run_dir)
        for ax, values, name in ((axes[0], fx, "drag Fx"), (axes[1], fy, "lift Fy")):
            line, = ax.plot(t, values, lw=0.4, alpha=0.35)
            average = centred_average(t, values, window)
            ax.plot(t, average, color=line.get_color(), lw=1.5, label=f"{label}, {window:g} s average")
            peak = int(np.argmax(average))
            ax.annotate(f"{average[peak]:.1f} N/m at {t[peak]:.2f} s", (t[peak], average[peak]), fontsize=7,
                        xytext=(5, 5), textcoords="offset points", color=line.get_color())
            ax.set_ylabel(f"{name} [N/m]")
    axes[1].set_xlabel("t [s] after the gate starts to lift")
    axes[0].legend(fontsize=7)
    axes[0].set_title("Forces on the girder per metre of span (raw: thin lines)")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", default=None, help="image file (default RUN_DIR/forces.png)")
    parser.add_argument("--window", type=float, default=0.1)
    args = parser.parse_args()
    out = args.out or str(Path(args.runs[0]) / "forces.png")
    print(plot(args.runs, out, args.window))


if __name__ == "__main__":
    main()
