"""The paper's XSPH study: compare runs that differ in eps, spacing or round-off (impact, speed, drag, lift, disorder).

Usage:
  python postprocessing/eps_study.py table RUN_DIR [RUN_DIR ...] [--markdown] [--json OUT]
  python postprocessing/eps_study.py forces RUN_DIR [RUN_DIR ...] --out PREFIX   (PREFIX_drag.png, PREFIX_lift.png:
                                                                            the paper's Figs. 9 and 10)
  python postprocessing/eps_study.py snapshots RUN_DIR [RUN_DIR ...] --out PNG [--time 1.6]   (Figs. 5-7)
  python postprocessing/eps_study.py convergence --literal RUN_DIR ... --scaled RUN_DIR ... --out PNG
  python postprocessing/eps_study.py spread RUN_DIR RUN_DIR [RUN_DIR ...]   (runs that differ by round-off only)

Reads each run's forces.csv, diagnostics.csv and run.json, and for the disorder and the snapshots its particle
file nearest the asked time. The measures, per run (README, "The eps study"):
- impact: the bore's arrival, the first |Fx| above 0.5 N/m that the next 0.1 s sustains on average
  (plot_forces.impact_time);
- speed before impact: the largest water speed in diagnostics.csv over the 0.2 s before the impact;
- drag peak: the largest 0.1 s centred average of Fx; mean drag: the mean of that average over the second
  after impact (the paper's "drag overall");
- lift: the largest and smallest 0.1 s average of Fy and when;
- overtopping: the first time water stands above the girder's top within its width, and the most water there
  at once (kg per metre of span);
- disorder: the coefficient of variation (standard deviation / mean) of the nearest-neighbour distance of the
  water within 0.15 m of the girder, at --disorder-time (0 on a lattice; about 0.5 for random positions).
"""
import argparse
import json
from pathlib import Path

import matplotlib
import numpy as np
from plot_forces import centred_average, summarise_forces
from run_geometry import from_record, girder_box, zoom_bounds
from snapshots import output_files, read_snapshot

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

AFTER_IMPACT = 1.0  # s after impact over which the mean drag is taken
BEFORE_IMPACT = 0.2  # s before impact over which the peak speed is taken
DISORDER_REACH = 0.15  # m around the girder whose water the disorder measure takes
DISORDER_TIME = 1.6  # s, the paper's snapshot time


def read_run(run_dir):
    run_dir = Path(run_dir)
    record = json.loads((run_dir / "run.json").read_text())
    forces = np.genfromtxt(run_dir / "forces.csv", delimiter=",", names=True)
    diag = np.genfromtxt(run_dir / "diagnostics.csv", delimiter=",", names=True)
    return record, forces, diag


def nearest_particle_file(run_dir, time):
    """(time, path) of the run's particle file nearest `time`, or None when it has none."""
    try:
        files = output_files(run_dir)
    except FileNotFoundError:
        return None
    return min(files, key=lambda item: abs(item[0] - time))


def nearest_neighbour_distances(x, y):
    """Distance from each point to its nearest other point (brute force in blocks: a few thousand points)."""
    points = np.column_stack([x, y])
    nearest = np.empty(len(points))
    for start in range(0, len(points), 512):
        block = points[start:start + 512]
        d2 = ((block[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
        d2[np.arange(len(block)), start + np.arange(len(block))] = np.inf
        nearest[start:start + 512] = np.sqrt(d2.min(axis=1))
    return nearest


def disorder(run_dir: str | Path, description: dict, time: float = DISORDER_TIME) -> tuple[float, float, int]:
    """(time of the file, coefficient of variation of nearest-neighbour distances near the girder, count)."""
    import h5py
    found = nearest_particle_file(run_dir, time)
    if found is None:
        return float("nan"), float("nan"), 0
    x0, x1, _, top = girder_box(description)
    with h5py.File(found[1], "r") as f:
        water = f["kind"][...] == description["kinds"]["water"]
        x, y = f["x"][...][water], f["y"][...][water]
    near = (x > x0 - DISORDER_REACH) & (x < x1 + DISORDER_REACH) & (y < top + DISORDER_REACH)
    if np.count_nonzero(near) < 10:
        return found[0], float("nan"), int(np.count_nonzero(near))
    d = nearest_neighbour_distances(x[near], y[near])
    return found[0], float(d.std() / d.mean()), int(np.count_nonzero(near))


def summarise(run_dir, disorder_time=DISORDER_TIME, recorded=None):
    """The study's measures of one run (module docstring), with what the run applied. A run whose particle files
    are gone takes its disorder from `recorded` (rows of an earlier `table --json`, by run name), if it is there."""
    record, forces, diag = read_run(run_dir)
    case = record["case"]
    t = forces["t_s"]
    drag = centred_average(t, forces["Fx_Nm"], 0.1)
    peaks = summarise_forces(run_dir)
    impact = float("nan") if peaks["impact_time_s"] is None else peaks["impact_time_s"]
    before = (diag["t"] >= impact - BEFORE_IMPACT) & (diag["t"] <= impact)
    after = (t >= impact) & (t <= impact + AFTER_IMPACT)
    over = np.flatnonzero(diag["n_over_girder"] > 0)
    particle_mass = case["fluid"]["rho0"] * case["sph"]["spacing"] ** 2
    xsph = record.get("xsph", {})
    applied = xsph.get("eps_applied_per_step")
    disorder_at, disorder_cv, disorder_n = disorder(run_dir, from_record(record), disorder_time)
    earlier = (recorded or {}).get(Path(run_dir).name)
    if disorder_n == 0 and earlier is not None and abs(earlier["disorder_t"] - disorder_time) < 0.01:
        disorder_at, disorder_cv, disorder_n = earlier["disorder_t"], earlier["disorder_cv"], earlier["disorder_n"]
    return {
        "run": Path(run_dir).name, "spacing_mm": case["sph"]["spacing"] * 1e3, "dt": case["time"]["dt"],
        "ranks": record["ranks"], "eps_given": case["sph"]["xsph_eps"], "xsph": case["sph"].get("xsph", "position"),
        "rule": case["sph"].get("xsph_rule", "literal"), "eps_applied": applied[1] if applied else float("nan"),
        "jitter": case["sph"].get("initial_jitter", 0.0), "status": record["status"], "end_time": float(t[-1]),
        "impact_s": impact,
        "speed_before_impact": float(diag["max_speed"][before].max()) if before.any() else float("nan"),
        "drag_peak": peaks["drag_avg_max"][0], "drag_peak_t": peaks["drag_avg_max"][1],
        "mean_drag": float(drag[after].mean()) if after.any() and t[-1] >= impact + AFTER_IMPACT else float("nan"),
        "lift_max": peaks["lift_avg_max"][0], "lift_max_t": peaks["lift_avg_max"][1],
        "lift_min": peaks["lift_avg_min"][0], "lift_min_t": peaks["lift_avg_min"][1],
        "overtops_at": float(diag["t"][over[0]]) if len(over) else float("nan"),
        "over_girder_kg_per_m": float(diag["n_over_girder"].max() * particle_mass),
        "disorder_t": disorder_at, "disorder_cv": disorder_cv, "disorder_n": disorder_n,
    }


COLUMNS = (("run", "run", "{}"), ("dx [mm]", "spacing_mm", "{:g}"), ("dt [s]", "dt", "{}"),
           ("eps applied", "eps_applied", "{:.4g}"), ("ranks", "ranks", "{}"), ("to t [s]", "end_time", "{:.2f}"),
           ("impact [s]", "impact_s", "{:.3f}"), ("max speed 0.2 s before [m/s]", "speed_before_impact", "{:.2f}"),
           ("drag peak (0.1 s) [N/m]", "drag_peak", "{:.1f}"), ("at [s]", "drag_peak_t", "{:.2f}"),
           ("mean drag, 1 s after impact [N/m]", "mean_drag", "{:.1f}"),
           ("lift max (0.1 s) [N/m]", "lift_max", "{:.1f}"), ("at [s]", "lift_max_t", "{:.2f}"),
           ("lift min [N/m]", "lift_min", "{:.1f}"), ("at [s]", "lift_min_t", "{:.2f}"),
           ("overtops at [s]", "overtops_at", "{:.3f}"), ("most water over girder [kg/m]", "over_girder_kg_per_m",
                                                          "{:.2f}"),
           ("disorder (CV of NN distance)", "disorder_cv", "{:.3f}"))


def print_table(rows, markdown):
    cells = [[fmt.format(r[key]) for _, key, fmt in COLUMNS] for r in rows]
    heads = [head for head, _, _ in COLUMNS]
    if markdown:
        print("| " + " | ".join(heads) + " |")
        print("|" + "---|" * len(heads))
        for row in cells:
            print("| " + " | ".join(row) + " |")
        return
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(heads)]
    print("  ".join(h.rjust(w) for h, w in zip(heads, widths)))
    for row in cells:
        print("  ".join(c.rjust(w) for c, w in zip(row, widths)))


def label(run_dir):
    record = json.loads((Path(run_dir) / "run.json").read_text())
    s = record["case"]["sph"]
    applied = (record.get("xsph") or {}).get("eps_applied_per_step")
    scaled = applied and applied[1] != s["xsph_eps"]
    eps = f"eps = {s['xsph_eps']:g}" + (f" (applied {applied[1]:.3g})" if scaled else "")
    return f"{Path(run_dir).name}: {eps}, dx = {s['spacing'] * 1e3:g} mm"


def plot_forces(run_dirs, prefix):
    """PREFIX_drag.png (the paper's Fig. 9) and PREFIX_lift.png (Fig. 10): 0.1 s centred averages of every run."""
    outs = []
    for column, name, figure in (("Fx_Nm", "drag", "Fig. 9"), ("Fy_Nm", "lift", "Fig. 10")):
        fig, ax = plt.subplots(figsize=(9, 4.2))
        for run_dir in run_dirs:
            _, forces, _ = read_run(run_dir)
            t = forces["t_s"]
            ax.plot(t, centred_average(t, forces[column], 0.1), lw=1.3, label=label(run_dir))
        ax.set_ylabel(f"{name} {'Fx' if name == 'drag' else 'Fy'}, 0.1 s average [N/m]")
        ax.set_xlabel("t [s] after the gate starts to lift")
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="black", lw=0.5)
        ax.legend(fontsize=7, loc="upper left")
        ax.set_title(f"{name.capitalize()} on the girder per metre of span (the paper's {figure})", fontsize=10)
        fig.tight_layout()
        out = f"{prefix}_{name}.png"
        fig.savefig(out, dpi=130)
        plt.close(fig)
        outs.append(out)
    return outs


def plot_snapshots(run_dirs, out, time=DISORDER_TIME, vmax=None):
    """The water around the girder coloured by speed at `time`, one panel per run on one colour scale."""
    snaps = []
    for run_dir in run_dirs:
        found = nearest_particle_file(run_dir, time)
        if found is None:
            raise FileNotFoundError(f"{run_dir}: no particle files")
        snaps.append((run_dir, read_snapshot(found[1])))
    top = vmax or max(float(s["speed"].max()) for _, s in snaps)
    x0, x1, y0, y1 = zoom_bounds(snaps[0][1]["description"])
    fig, axes = plt.subplots(len(snaps), 1, figsize=(10, len(snaps) * (8.5 * (y1 - y0) / (x1 - x0) + 0.8)),
                             squeeze=False)
    for ax, (run_dir, snap) in zip(axes[:, 0], snaps):
        x0, x1, y0, y1 = zoom_bounds(snap["description"])
        inside = (snap["x"] > x0) & (snap["x"] < x1) & (snap["y"] < y1)
        size = (72.0 * 8.5 / (x1 - x0) * snap["case"]["sph"]["spacing"]) ** 2 * 0.8
        image = ax.scatter(snap["x"][inside], snap["y"][inside], c=snap["speed"][inside], s=size, cmap="jet",
                           vmin=0.0, vmax=top, linewidths=0)
        for start, end in zip(snap["start"], snap["end"]):
            ax.plot([start[0], end[0]], [start[1], end[1]], color="black", lw=1.2)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_title(f"{label(run_dir)}, t = {snap['time']:.3f} s", fontsize=9)
        fig.colorbar(image, ax=ax, label="speed [m/s]", fraction=0.025, pad=0.01)
    axes[-1, 0].set_xlabel("x [m]")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


def plot_convergence(literal, scaled, out):
    """Drag peak, mean drag and impact time against spacing, for the literal and the scaled eps."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    for runs, name, marker in ((literal, "paper's eps and dt = 1e-5 s at every spacing", "o-"),
                               (scaled, "eps h^2/dt held at the paper's (scaled)", "s-")):
        rows = sorted((summarise(r) for r in runs), key=lambda r: r["spacing_mm"])
        dx = [r["spacing_mm"] for r in rows]
        for ax, key in zip(axes, ("drag_peak", "mean_drag", "impact_s")):
            # a run whose bore never reached the girder has no load to converge: left out, not drawn as 0
            ax.plot(dx, [r[key] if r["impact_s"] == r["impact_s"] else np.nan for r in rows], marker, label=name)
    for ax, title in zip(axes, ("drag peak, 0.1 s average [N/m]", "mean drag over 1 s after impact [N/m]",
                                "impact time [s]")):
        ax.set_xscale("log")
        ax.minorticks_off()
        ax.set_xticks([2.5, 5, 10])
        ax.set_xticklabels(["2.5", "5", "10"])
        ax.set_xlabel("particle spacing [mm]")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Condition I (eps = 0.010 at 2.5 mm): convergence of the girder loads", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


SPREAD_MEASURES = ("impact_s", "speed_before_impact", "drag_peak", "drag_peak_t", "mean_drag", "lift_max",
                   "lift_max_t", "overtops_at", "over_girder_kg_per_m", "disorder_cv")


def print_spread(rows):
    """Mean, sample standard deviation and range over runs that differ by round-off only, per measure, over the
    runs that have it (a run that ends too early has no mean drag)."""
    print(f"{len(rows)} runs: " + ", ".join(r["run"] for r in rows))
    print("| measure | runs | mean | standard deviation | min | max |")
    print("|---|---|---|---|---|---|")
    for key in SPREAD_MEASURES:
        values = np.array([r[key] for r in rows], float)
        values = values[np.isfinite(values)]
        if len(values) == 0:
            print(f"| {key} | 0 | | | | |")
            continue
        sd = f"{values.std(ddof=1):.3g}" if len(values) > 1 else ""
        print(f"| {key} | {len(values)} | {values.mean():.4g} | {sd} | {values.min():.4g} | {values.max():.4g} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = table = sub.add_parser("table", help="the measures of each run")
    p.add_argument("runs", nargs="+")
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--json", help="also write the rows to this JSON file")
    p.add_argument("--disorder-time", type=float, default=DISORDER_TIME)
    p = sub.add_parser("forces", help="0.1 s averaged drag of the runs on one figure, their lift on another")
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", required=True, help="file name prefix")
    p = sub.add_parser("snapshots", help="the flow around the girder at one time, a panel per run")
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", required=True)
    p.add_argument("--time", type=float, default=DISORDER_TIME)
    p.add_argument("--vmax", type=float, default=None, help="top of the speed colour scale [m/s]")
    p = sub.add_parser("convergence", help="girder loads against spacing")
    p.add_argument("--literal", nargs="+", required=True)
    p.add_argument("--scaled", nargs="+", required=True)
    p.add_argument("--out", required=True)
    spread = sub.add_parser("spread", help="mean and spread of the measures over runs that differ by round-off")
    spread.add_argument("runs", nargs="+")
    for p in (table, spread):
        p.add_argument("--recorded", help="an earlier `table --json` file: the disorder of runs whose particle files "
                                          "are gone")
    args = parser.parse_args(argv)
    recorded = {}
    if getattr(args, "recorded", None) and Path(args.recorded).exists():
        recorded = {row["run"]: row for row in json.loads(Path(args.recorded).read_text())}
    if args.command == "table":
        rows = [summarise(r, args.disorder_time, recorded) for r in args.runs]
        print_table(rows, args.markdown)
        if args.json:
            Path(args.json).write_text(json.dumps(rows, indent=1))
    elif args.command == "forces":
        print(*plot_forces(args.runs, args.out))
    elif args.command == "snapshots":
        print(plot_snapshots(args.runs, args.out, args.time, args.vmax))
    elif args.command == "spread":
        print_spread([summarise(r, recorded=recorded) for r in args.runs])
    else:
        print(plot_convergence(args.literal, args.scaled, args.out))


if __name__ == "__main__":
    main()
