"""The lift on the girder and the pressure along its underside, runs side by side: does the lift turn to suction?

Usage: python postprocessing/suction.py RUN_DIR [RUN_DIR ...] --out PNG [--array underside] [--after 0.3]
                                       [--labels NAME ...]

For each run, from forces.csv and gauges.csv (the girder cases' `pressure_array` named --array, probes half a
spacing below the underside): the lift Fy raw and as its 0.1 s centred average (top panel), and beneath it the
underside pressure, the mean over the probes that are wet and the lowest probe, each as a 10 ms centred average
(the raw probes ring at the artificial sound speed). Printed per run: the bore's arrival (plot_forces), the
smallest 0.1 s lift within --after seconds of it and whether it is negative, the smallest 10 ms underside
pressure (mean and lowest probe), the share of the probe samples after impact below zero, and the noise of the
raw forces after impact: the standard deviation of Fx and Fy about their 0.1 s averages. A run without the
array (the eps study's, from before the girder cases had one) is drawn and printed by its lift alone.
The paper's finding 4 (docs/reference/SPEC.md): in the experiment the lift turns negative right after impact,
suction under the girder, which the paper's SPH did not capture.
"""
import argparse
from pathlib import Path

import matplotlib
import numpy as np
from plot_forces import centred_average, impact_time, label_of, read_forces, save_figure

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PRESSURE_WINDOW = 0.01  # s, the running mean of the underside pressure


def read_array(run_dir, name):
    """(t, p[n_samples, n_probes]) of a pressure array in gauges.csv; a dry probe reads NaN."""
    path = Path(run_dir) / "gauges.csv"
    data = np.genfromtxt(path, delimiter=",", names=True)
    columns = [c for c in data.dtype.names if c.startswith(f"p_{name}_")]
    if not columns:
        raise KeyError(f"{path}: no pressure array {name!r} (columns p_{name}_N)")
    columns.sort(key=lambda c: int(c[len(f"p_{name}_"):].split("_")[0]))
    return data[data.dtype.names[0]], np.column_stack([data[c] for c in columns])


def summarise(run_dir, array="underside", after=0.3):
    """The lift and underside pressure measures of one run (module docstring); a run without the array (from
    before the girder cases had one) gives its lift and force noise alone, "tp" None."""
    t, fx, fy = read_forces(run_dir)
    lift = centred_average(t, fy, 0.1)
    impact = impact_time(t, fx)
    row = {"run": Path(run_dir).name, "impact_s": impact, "t": t, "fy": fy, "lift": lift, "tp": None}
    if impact is not None:
        soon = (t >= impact) & (t <= impact + after)
        i = np.flatnonzero(soon)[np.argmin(lift[soon])]
        row.update(lift_min_after=float(lift[i]), lift_min_after_t=float(t[i]),
                   drag_noise=float(np.std((fx - centred_average(t, fx, 0.1))[t >= impact])),
                   lift_noise=float(np.std((fy - lift)[t >= impact])))
    try:
        tp, p = read_array(run_dir, array)
    except KeyError:
        return row
    wet = np.isfinite(p)
    mean = np.where(wet.any(axis=1), np.nansum(p, axis=1) / np.maximum(wet.sum(axis=1), 1), 0.0)
    lowest = np.where(wet.any(axis=1), np.nanmin(np.where(wet, p, np.inf), axis=1), 0.0)
    mean_avg, lowest_avg = centred_average(tp, mean, PRESSURE_WINDOW), centred_average(tp, lowest, PRESSURE_WINDOW)
    row.update(tp=tp, p_mean=mean_avg, p_lowest=lowest_avg)
    if impact is None:
        return row
    later = tp >= impact
    row.update(p_mean_min=float(mean_avg[later].min()), p_mean_min_t=float(tp[later][np.argmin(mean_avg[later])]),
               p_lowest_min=float(lowest_avg[later].min()),
               below_zero=float(np.mean(p[later][wet[later]] < 0.0)) if wet[later].any() else float("nan"))
    return row


def plot(rows, labels, out):
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for k, (row, label) in enumerate(zip(rows, labels)):
        colour = f"C{k}"
        top.plot(row["t"], row["fy"], color=colour, lw=0.3, alpha=0.3)
        top.plot(row["t"], row["lift"], color=colour, lw=1.5, label=f"{label}, 0.1 s average")
        if row["tp"] is not None:
            bottom.plot(row["tp"], row["p_mean"], color=colour, lw=1.2, label=f"{label}: mean of the wet probes")
            bottom.plot(row["tp"], row["p_lowest"], color=colour, lw=0.7, ls="--", label=f"{label}: lowest probe")
        if row["impact_s"] is not None:
            for ax in (top, bottom):
                ax.axvline(row["impact_s"], color=colour, ls=":", lw=0.8)
    lows = [min(r["lift"].min(), 0.0) for r in rows]
    highs = [r["lift"].max() for r in rows]
    top.set_ylim(min(lows) - 5.0, max(highs) + 10.0)
    top.axhline(0.0, color="k", lw=0.5)
    bottom.axhline(0.0, color="k", lw=0.5)
    top.set_ylabel("lift Fy [N/m]")
    bottom.set_ylabel(f"underside pressure, {PRESSURE_WINDOW * 1e3:g} ms mean [Pa]")
    bottom.set_xlabel("t [s] after the gate starts to lift")
    top.set_title("Lift on the girder (raw: thin) and the pressure under it; dotted: bore arrival", fontsize=10)
    if all(row["tp"] is None for row in rows):
        bottom.text(0.5, 0.5, "no underside pressure_array in these runs", transform=bottom.transAxes, ha="center")
    for ax in (top, bottom):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper left")
        ax.grid(alpha=0.3)
    return save_figure(fig, out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", required=True)
    parser.add_argument("--array", default="underside", help="name of the pressure_array gauge")
    parser.add_argument("--after", type=float, default=0.3, help="s after impact in which the lift minimum is read")
    parser.add_argument("--labels", nargs="+", help="the runs' names in the legend, one each (default: from run.json)")
    args = parser.parse_args(argv)
    if args.labels and len(args.labels) != len(args.runs):
        parser.error(f"--labels names {len(args.labels)} runs, {len(args.runs)} are given")
    rows = [summarise(r, args.array, args.after) for r in args.runs]
    print(plot(rows, args.labels or [label_of(r) for r in args.runs], args.out))
    for row in rows:
        if row["impact_s"] is None:
            print(f"{row['run']}: no bore arrival")
            continue
        underside = (f"no pressure array {args.array!r}" if row["tp"] is None else
                     f"underside pressure ({PRESSURE_WINDOW * 1e3:g} ms): mean of the probes down to "
                     f"{row['p_mean_min']:.0f} Pa at {row['p_mean_min_t']:.3f} s, lowest probe down to "
                     f"{row['p_lowest_min']:.0f} Pa; {100 * row['below_zero']:.1f} % of the wet samples after impact "
                     "below zero")
        print(f"{row['run']}: impact {row['impact_s']:.3f} s; lift minimum (0.1 s) within {args.after:g} s "
              f"{row['lift_min_after']:.1f} N/m at {row['lift_min_after_t']:.3f} s "
              f"({'negative: suction' if row['lift_min_after'] < 0 else 'not negative'}); {underside}; raw force "
              f"noise after impact (std about the 0.1 s average): Fx {row['drag_noise']:.1f}, "
              f"Fy {row['lift_noise']:.1f} N/m")


if __name__ == "__main__":
    main()
