"""Drag and lift histories from forces.csv: raw and the 0.1 s moving average, one run or several on one figure,
with the bore's arrival and the peaks of the average marked.

Usage: python postprocessing/plot_forces.py RUN_DIR [RUN_DIR ...] [--out forces.png] [--window 0.1]
                                            [--threshold 0.5] [--no-annotate] [--full-range]
Reads only the runs' output files (forces.csv, run.json, diagnostics.csv).

Bore arrival: the first time the raw drag magnitude |Fx| exceeds --threshold (default IMPACT_FORCE =
0.5 N/m, well above the still-flume noise, about 2 % of the coarse run's surge peak) and the mean of |Fx| over
the CONTACT_WINDOW (0.1 s) from then on does too: sustained contact, so a lone particle running ahead of the bore
(a 1 ms spike of 16 N/m averages to 0.16 N/m) is not taken for the bore; if there is no such time, the first
time diagnostics.csv's surge front front_x reaches the girder's upstream face (run_geometry). Both
times are in `summarise_forces`. Peaks: the largest drag and the largest and smallest lift of the
centred moving average over --window seconds (the paper's Figs. 9 and 10 compare 0.1 s averages).
"""
import argparse
import json
from pathlib import Path

import matplotlib
import numpy as np
import run_geometry

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

IMPACT_FORCE = 0.5  # N/m: the first sustained |Fx| above this marks the bore's arrival at the girder
CONTACT_WINDOW = 0.1  # s over which |Fx| must stay above IMPACT_FORCE on average for the crossing to count


def read_forces(run_dir):
    data = np.genfromtxt(Path(run_dir) / "forces.csv", delimiter=",", names=True)
    return data["t_s"], data["Fx_Nm"], data["Fy_Nm"]


def centred_average(t, values, window):
    """Centred moving average over `window` seconds of evenly sampled values; within half a window of either end,
    the average of the samples there are (not a window padded with zeros)."""
    step = np.median(np.diff(t)) if len(t) > 1 else window
    n = max(1, int(round(window / step)))
    kernel = np.ones(n)
    return np.convolve(values, kernel, mode="same") / np.convolve(np.ones(len(values)), kernel, mode="same")


def read_case(run_dir):
    record = Path(run_dir) / "run.json"
    return json.loads(record.read_text())["case"] if record.exists() else None


def label_of(run_dir):
    case = read_case(run_dir)
    if not case:
        return str(run_dir)
    sph = case["sph"]
    scheme = sph.get("scheme", "paper")
    parts = [f"eps = {sph['xsph_eps']:g}", f"dx = {sph['spacing'] * 1e3:g} mm"]
    if scheme != "paper":
        parts.append(f"{scheme} scheme")
    if sph.get("shifting", "none") != "none":
        # session 7's runs shifted by a threshold on the divergence of position, later ones on the concentration
        if "shifting_surface" in sph:
            parts.append(f"shifting where div r >= {sph['shifting_surface']:g}")
        else:
            parts.append(f"shifting where C >= {sph['shifting_concentration']:g}")
    return f"{case['case']['name']} ({', '.join(parts)})"


def impact_time(t, fx, threshold=IMPACT_FORCE, window=CONTACT_WINDOW):
    """First time |Fx| exceeds `threshold` [N/m] with the mean of |Fx| over the following `window` seconds
    (as far as the record goes) above it too, or None."""
    magnitude = np.abs(fx)
    running = np.concatenate([[0.0], np.cumsum(magnitude)])
    ends = np.searchsorted(t, t + window, side="right")
    forward_mean = (running[ends] - running[:-1]) / np.maximum(ends - np.arange(len(t)), 1)
    hit = np.flatnonzero((magnitude > threshold) & (forward_mean > threshold))
    return float(t[hit[0]]) if len(hit) else None


def front_arrival_time(run_dir: str | Path) -> float | None:
    """First time diagnostics.csv's front_x reaches the girder's upstream face, or None (no girder, no
    diagnostics, or the front never got there)."""
    girder = run_geometry.girder_box(run_geometry.of_run(run_dir))
    path = Path(run_dir) / "diagnostics.csv"
    if girder is None or not path.exists():
        return None
    diag = np.genfromtxt(path, delimiter=",", names=True)
    reached = np.flatnonzero(np.atleast_1d(diag["front_x"]) >= girder[0])
    return float(np.atleast_1d(diag["t"])[reached[0]]) if len(reached) else None


def summarise_forces(run_dir, window=0.1, threshold=IMPACT_FORCE):
    """Arrival times and the peaks of the `window` average (value [N/m] and time [s]) of one run."""
    t, fx, fy = read_forces(run_dir)
    ax, ay = centred_average(t, fx, window), centred_average(t, fy, window)
    impact, front = impact_time(t, fx, threshold), front_arrival_time(run_dir)
    i_fx, i_fy_max, i_fy_min = int(np.argmax(ax)), int(np.argmax(ay)), int(np.argmin(ay))
    return {
        "window_s": window, "threshold_Nm": threshold,
        "impact_time_s": impact, "front_arrival_time_s": front,
        "arrival_time_s": impact if impact is not None else front,
        "arrival_from": "force" if impact is not None else ("front_x" if front is not None else None),
        "drag_avg_max": (float(ax[i_fx]), float(t[i_fx])),
        "lift_avg_max": (float(ay[i_fy_max]), float(t[i_fy_max])),
        "lift_avg_min": (float(ay[i_fy_min]), float(t[i_fy_min])),
        "drag_raw_max": (float(fx.max()), float(t[np.argmax(fx)])),
        "lift_raw_max": (float(fy.max()), float(t[np.argmax(fy)])),
        "lift_raw_min": (float(fy.min()), float(t[np.argmin(fy)])),
        "end_time_s": float(t[-1]) if len(t) else None,
    }


def _mark(ax, t, value, colour, below=False):
    ax.plot([t], [value], marker="v" if below else "^", color=colour, ms=6, mec="black", mew=0.5, ls="none")


def plot(run_dirs, out, window=0.1, threshold=IMPACT_FORCE, annotate=True, full_range=False):
    """Drag (top) and lift (bottom) of each run: raw (thin) and centred `window` average (thick).

    With `annotate`, the bore's arrival is a dashed line and the average's peaks are triangles, their
    values and times in the legend. Unless `full_range`, the y axes fit the averages (the raw signal,
    which at coarse resolution spikes to several times the average, is clipped)."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    spans = [[], []]
    for run_dir in run_dirs:
        t, fx, fy = read_forces(run_dir)
        label = label_of(run_dir)
        s = summarise_forces(run_dir, window, threshold)
        notes = ["", ""]
        if annotate:
            arrival = s["arrival_time_s"]
            how = f"|Fx| > {threshold:g} N/m" if s["arrival_from"] == "force" else "front at girder"
            notes[0] = (f"\nmax {s['drag_avg_max'][0]:.1f} N/m at {s['drag_avg_max'][1]:.2f} s; "
                        + ("no arrival" if arrival is None else f"arrival {arrival:.3f} s ({how})"))
            notes[1] = (f"\nmax {s['lift_avg_max'][0]:.1f} N/m at {s['lift_avg_max'][1]:.2f} s, "
                        f"min {s['lift_avg_min'][0]:.1f} N/m at {s['lift_avg_min'][1]:.2f} s")
        for k, (ax, values, name) in enumerate(((axes[0], fx, "drag Fx"), (axes[1], fy, "lift Fy"))):
            line, = ax.plot(t, values, lw=0.4, alpha=0.35)
            colour = line.get_color()
            average = centred_average(t, values, window)
            spans[k] += [average.min(), average.max()]
            ax.plot(t, average, color=colour, lw=1.5, label=f"{label}, {window:g} s average{notes[k]}")
            ax.set_ylabel(f"{name} [N/m]")
            if not annotate:
                continue
            if s["arrival_time_s"] is not None:
                ax.axvline(s["arrival_time_s"], color=colour, ls="--", lw=0.8)
            if k == 0:
                _mark(ax, s["drag_avg_max"][1], s["drag_avg_max"][0], colour)
            else:
                _mark(ax, s["lift_avg_max"][1], s["lift_avg_max"][0], colour)
                _mark(ax, s["lift_avg_min"][1], s["lift_avg_min"][0], colour, below=True)
    clipped = False
    if not full_range:
        for ax, span in zip(axes, spans):
            lo, hi = min(span + [0.0]), max(span + [0.0])
            pad = 0.25 * (hi - lo) or 1.0
            raw_lo, raw_hi = ax.get_ylim()
            clipped |= raw_lo < lo - pad or raw_hi > hi + pad
            ax.set_ylim(lo - pad, hi + pad)
    axes[1].set_xlabel("t [s] after the gate starts to lift")
    for ax in axes:
        ax.legend(fontsize=6.5, loc="upper left")
        ax.grid(alpha=0.3)
    axes[0].set_title("Forces on the girder per metre of span (raw: thin lines"
                      + (", clipped to the averages' range)" if clipped else ")")
                      + ("\ndashed: bore arrival; triangles: peaks of the average" if annotate else ""), fontsize=10)
    return save_figure(fig, out)


def save_figure(fig, out):
    """Lay the figure out, write it at the force plots' 130 dpi and close it; returns `out`."""
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", default=None, help="image file (default RUN_DIR/forces.png)")
    parser.add_argument("--window", type=float, default=0.1, help="moving-average window [s]")
    parser.add_argument("--threshold", type=float, default=IMPACT_FORCE,
                        help="bore arrival: first sustained |Fx| above this [N/m]")
    parser.add_argument("--no-annotate", action="store_true", help="no arrival line or peak labels")
    parser.add_argument("--full-range", action="store_true", help="y axes fit the raw signal, not the averages")
    args = parser.parse_args(argv)
    out = args.out or str(Path(args.runs[0]) / "forces.png")
    print(plot(args.runs, out, args.window, args.threshold, not args.no_annotate, args.full_range))
    for run in args.runs:
        s = summarise_forces(run, args.window, args.threshold)
        arrival = "never" if s["arrival_time_s"] is None else f"{s['arrival_time_s']:.3f} s ({s['arrival_from']})"
        print(f"{run}: bore arrival {arrival}; {args.window:g} s average: drag max {s['drag_avg_max'][0]:.2f} N/m "
              f"at {s['drag_avg_max'][1]:.3f} s, lift max {s['lift_avg_max'][0]:.2f} N/m at "
              f"{s['lift_avg_max'][1]:.3f} s, lift min {s['lift_avg_min'][0]:.2f} N/m at {s['lift_avg_min'][1]:.3f} s")


if __name__ == "__main__":
    main()
