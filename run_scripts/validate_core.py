"""Validation of the core solver at finer resolution than CI: hydrostatic tank, buoyancy of a girder, Martin & Moyce,
Buchner's dam-break wall pressure.

Runs each case through the Python API, prints the error figures and writes validation_*.png into `--out`.
Usage: python run_scripts/validate_core.py [--out DIR] [--columns 20 40 80] [--xsph velocity|position]
                                           [--checks hydrostatic buoyancy martin_moyce buchner]
                                           [--schemes paper modern] [--set SECTION.KEY=VALUE ...]
(`--xsph` sets [sph] xsph for every case: the paper's velocity smoothing, the default, or Monaghan's form. Every
check runs each of `--schemes` side by side: "paper" with the wall layouts named in each check, "modern" with
its own, surface-fitted walls, Fourtakas density diffusion, particle shifting, the gradient correction and the
start's mass rho dx^2.)
"""
import argparse
import math
import sys
import tempfile
from pathlib import Path

import matplotlib
import numpy as np
from mpi4py import MPI

from parsph.config import load_case
from parsph.gauges import Gauges
from parsph.outputs import Cadence, Plugin
from parsph.solver import Simulation

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "postprocessing"))
from plot_forces import centred_average  # noqa: E402
VALIDATION = HERE.parent / "docs" / "validation" / "data"
G = 9.81
A = 0.05715


class FrontRecorder(Plugin):
    def __init__(self, interval):
        super().__init__()
        self.interval = interval
        self.rows = []

    def write(self, sim):
        self.rows.append((sim.time, sim.probes.global_diagnostics()["front_x"]))


class FloorLoad(Plugin):
    """The floor's load over the water's weight at every step from `since` on: a still tank's pressure rings
    about its mean, and one instant's load reads the ringing as well as the mean."""

    def __init__(self, since):
        super().__init__(cadence=Cadence(steps=1))
        self.since = since
        self.samples = []
        self.weight = None  # the closed tank's water, weighed once

    def write(self, sim):
        if sim.time >= self.since:
            if self.weight is None:
                self.weight = sim.probes.global_diagnostics()["mass"] * G
            self.samples.append(-sim.probes.body_forces()[0][1] / self.weight)


def centre_pressure(sim, heights):
    """The tank's pressure at `heights` on its centre line."""
    centre = np.full_like(heights, 0.5 * sim.case.geometry.length)
    return sim.probes.interpolate(centre, heights, ["p"])[:, 0]


class ColumnPressure(Plugin):
    """A still tank's pressure at `heights` on its centre line every 10 steps from `since` on (by steps, so the
    time step is not cut to land on output times), beside the weight of the water above each height per unit
    length (each water particle a square of its own volume, m / rho): a pressure that rings reads its ringing at
    one instant, and the water's weight is what the pressure must carry wherever the particles stand."""

    def __init__(self, heights, since):
        super().__init__(cadence=Cadence(steps=10))
        self.heights = np.asarray(heights, float)
        self.since = since
        self.pressure, self.weight_above = [], []

    def write(self, sim):
        if sim.time < self.since:
            return
        self.weight_above.append(sim.probes.weight_above(self.heights, sim.case.geometry.length))
        self.pressure.append(centre_pressure(sim, self.heights))


def scheme_settings(scheme, layout, overrides=()):
    """The overrides that select a scheme, and the paper scheme's wall layout (the modern scheme brings its own),
    then the user's `overrides` (--set)."""
    return [f'sph.scheme="{scheme}"'] + ([f'sph.wall_layout="{layout}"'] if scheme == "paper" else []) + list(overrides)


def hydrostatic(scheme, layout, spacing, xsph, overrides=()):
    """The still tank after 0.5 s: heights, the pressure at 0.5 s and its mean and standard deviation over the last
    0.1 s, the weight of the water above over that time, rho0 g (H - y), and the floor's load over the weight."""
    case = load_case(HERE / "hydrostatic_tank.toml", scheme_settings(scheme, layout, overrides) + [
        f"sph.spacing={spacing}", f'sph.xsph="{xsph}"', "output.progress=false"])
    layout = case.sph.wall_layout
    since = case.time.end_time - 0.1
    surface = case.geometry.water_height + (0.5 * spacing if layout == "paper" else 0.0)
    y = np.linspace(2 * spacing, surface - 2 * spacing, 40)
    floor = FloorLoad(since=since)
    column = ColumnPressure(y, since=since)
    sim = Simulation(case, MPI.COMM_SELF, [floor, column])
    sim.run()
    p = centre_pressure(sim, y)
    history = np.array(column.pressure)
    exact = case.fluid.rho0 * G * (surface - y)
    return (y, p, history.mean(axis=0), history.std(axis=0), np.mean(column.weight_above, axis=0), exact,
            np.array(floor.samples))


def buoyancy(scheme, layout, water_height, xsph, overrides=()):
    """Mean (Fx, Fy) over 0.4-0.6 s on a 0.10 x 0.03 m girder, underside 0.05 m up, in still water, dx = 5 mm."""
    case = load_case(HERE / "hydrostatic_tank.toml", scheme_settings(scheme, layout, overrides) + [
        "geometry.length=0.3", "geometry.wall_height=0.2", "geometry.water_length=0.3",
        f"geometry.water_height={water_height}", "geometry.girder=true", "geometry.girder_x=0.1",
        "geometry.girder_width=0.1", "geometry.girder_depth=0.03", "geometry.girder_bottom=0.05",
        "sph.spacing=0.005", f'sph.xsph="{xsph}"', "time.end_time=0.6",
        "output.progress=false"])
    sim = Simulation(case, MPI.COMM_SELF)
    girder = sim.walls.bodies.index("girder")
    samples = []
    while sim.time < 0.6:
        sim.step(sim.next_dt())
        if sim.time > 0.4:
            samples.append(sim.probes.body_forces()[girder][:2])
    return np.mean(samples, axis=0)


def dam_break(columns, h_over_dx, scheme, layout, xsph, overrides=()):
    case = load_case(HERE / "dam_break_martin_moyce.toml", scheme_settings(scheme, layout, overrides) + [
        f"sph.spacing={A / columns}", f"sph.h_over_dx={h_over_dx}", f'sph.xsph="{xsph}"', "output.progress=false"])
    recorder = FrontRecorder(0.001)
    Simulation(case, MPI.COMM_SELF, [recorder]).run()
    t, x = np.array(recorder.rows).T
    return t * math.sqrt(2 * G / A), x / A


def buchner(scheme, spacing, xsph, overrides=(), plugins=()):
    """The wall probe's pressure of Buchner's dam break as (T, p / (rho g H)), T = t sqrt(g / H); `overrides` of
    the case after the scheme's, `plugins` run beside the gauges."""
    case = load_case(HERE / "dam_break_buchner.toml", [f'sph.scheme="{scheme}"', f"sph.spacing={spacing}",
                                                       f'sph.xsph="{xsph}"', "output.progress=false", *overrides])
    height = case.geometry.water_height
    with tempfile.TemporaryDirectory() as folder:
        Simulation(case, MPI.COMM_SELF, [Gauges(folder, case.gauges), *plugins]).run()
        rows = np.genfromtxt(Path(folder) / "gauges.csv", delimiter=",", skip_header=1)
    return rows[:, 0] * math.sqrt(G / height), np.nan_to_num(rows[:, 1]) / (case.fluid.rho0 * G * height)


def pressure_measures(t, p, smoothed):
    """Impact (first p > 0.3, above the digitised record's noise before it), the first peak of the smoothed signal
    within 0.5 after impact, the plateau 3 < T < 5 (mean, and the raw signal's standard deviation over it relative
    to its mean)."""
    impact = t[np.argmax(p > 0.3)]
    first = (t >= impact) & (t <= impact + 0.5)
    plateau = (t > 3.0) & (t < 5.0)
    mean = p[plateau].mean()
    return impact, smoothed[first].max(), mean, p[plateau].std() / mean


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/validation")
    parser.add_argument("--columns", type=int, nargs="+", default=[20, 40, 80])
    parser.add_argument("--h-over-dx", type=float, default=1.0)
    parser.add_argument("--layout", default="paper", help="[sph] wall_layout of the dam breaks")
    parser.add_argument("--xsph", default="velocity", choices=("velocity", "position"), help="[sph] xsph of every case")
    checks = ("hydrostatic", "buoyancy", "martin_moyce", "buchner")
    parser.add_argument("--checks", nargs="+", default=list(checks), choices=checks)
    parser.add_argument("--schemes", nargs="+", default=["paper", "modern"], choices=("paper", "modern"))
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override a value of every case (repeatable), e.g. --set 'sph.shifting=\"fickian\"'")
    parser.add_argument("--buchner-spacing", type=float, default=0.005, help="spacing of Buchner's dam break [m]")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.set:
        print("every case with", " ".join(args.set))
    if "buchner" in args.checks:
        validate_buchner(args, out)
    if "hydrostatic" in args.checks:
        validate_hydrostatic(args, out)
    if "buoyancy" in args.checks:
        validate_buoyancy(args)
    if "martin_moyce" in args.checks:
        validate_martin_moyce(args, out)


def buchner_reference():
    """Buchner's digitised wall pressure as (T, p / (rho g H)), sorted by T."""
    lines = (VALIDATION / "buchner2002_dam_break_wall_pressure.csv").read_text().splitlines()
    rows = [line for line in lines if line and not line.startswith("#")][1:]  # comments, then the header
    ref = np.array([[float(v) for v in row.split(",")] for row in rows])
    ref = ref[np.argsort(ref[:, 0])]
    return ref[:, 0], ref[:, 1]


def validate_buchner(args, out):
    t_ref, p_ref = buchner_reference()
    # the digitised curve is already smooth: its measures are read without a running mean
    impact_ref, peak_ref, plateau_ref, _ = pressure_measures(t_ref, p_ref, p_ref)
    window = 0.0025 * math.sqrt(G / 0.3)  # 2.5 ms in T
    print(f"Buchner (2002) dam break, H = 0.3 m, dx = {args.buchner_spacing} m, probe 0.2 H up the downstream wall, "
          f"xsph {args.xsph}; running mean {window:.4f} in T (2.5 ms)")
    print(f"  experiment: impact T = {impact_ref:.3f}, first peak {peak_ref:.3f}, plateau 3 < T < 5 {plateau_ref:.3f}")
    fig, axes = plt.subplots(len(args.schemes), 1, figsize=(7, 3 * len(args.schemes)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for ax in axes:
        ax.plot(t_ref, p_ref, "ko", ms=3, label="Buchner (2002)")
    axes = axes[: len(args.schemes)]
    for ax, scheme in zip(axes, args.schemes):
        t, p = buchner(scheme, args.buchner_spacing, args.xsph, args.set)
        smoothed = centred_average(t, p, window)
        impact, peak, plateau, noise = pressure_measures(t, p, smoothed)
        print(f"  scheme {scheme:6s}: impact T = {impact:.3f} ({100 * (impact / impact_ref - 1):+.1f} %), first peak "
              f"(2.5 ms mean) {peak:.3f} ({peak / peak_ref:.2f} x), raw maximum {p.max():.2f}, plateau {plateau:.3f} "
              f"({100 * (plateau / plateau_ref - 1):+.1f} %), noise over the plateau (std / mean of the raw signal) "
              f"{noise:.2f}")
        ax.plot(t, p, color="0.7", lw=0.5, label=f"parsph, scheme {scheme}, raw")
        ax.plot(t, smoothed, "C0", lw=1.2, label="2.5 ms running mean")
        ax.set_ylim(-0.5, 3.0)
        ax.set_ylabel(r"$p / \rho g H$")
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel(r"T = t $\sqrt{g/H}$")
    axes[-1].set_xlim(0, 6)
    fig.tight_layout()
    fig.savefig(out / "validation_buchner.png", dpi=120)


def validate_hydrostatic(args, out):

    fig, ax = plt.subplots(figsize=(5, 4))
    print(f"hydrostatic tank, 0.1 m of water, after 0.5 s, xsph {args.xsph}")
    runs = {"paper": (("paper", 0.005), ("surface_fitted", 0.005), ("surface_fitted", 0.0025)),
            "modern": ((None, 0.005), (None, 0.0025))}
    for scheme in args.schemes:
        for layout, spacing in runs[scheme]:
            y, p, mean, std, weight_above, exact, loads = hydrostatic(scheme, layout, spacing, args.xsph, args.set)
            name = f"{scheme}, {layout or 'surface_fitted'}"
            for label, k in (("mid-depth", np.argmin(np.abs(y - 0.5 * y.max()))), ("near bed", 0)):
                print(f"  {name:22s} dx {spacing:.4f} {label:9s}: pressure error at 0.5 s "
                      f"{100 * (p[k] / exact[k] - 1):+.2f} %, mean over the last 0.1 s "
                      f"{100 * (mean[k] / exact[k] - 1):+.2f} % (std {100 * std[k] / exact[k]:.2f} %), mean against "
                      f"the weight of the water above {100 * (mean[k] / weight_above[k] - 1):+.2f} %")
            print(f"  {name:22s} dx {spacing:.4f}: largest error at 0.5 s {100 * np.abs(p / exact - 1).max():.2f} %; "
                  f"floor load / weight {loads[-1]:.4f}, over the last 0.1 s {loads.mean():.4f} "
                  f"(std {loads.std():.4f})")
            ax.plot(p, y, label=f"{name}, dx = {spacing * 1e3:g} mm")
    ax.plot(exact, y, "k--", label=r"$\rho g (H - y)$")
    ax.set_xlabel("pressure [Pa]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "validation_hydrostatic.png", dpi=120)


def validate_buoyancy(args):
    print(f"girder 0.10 x 0.03 m in still water, dx = 5 mm, mean over 0.4-0.6 s, xsph {args.xsph}")
    runs = {"paper": ("paper", "surface_fitted"), "modern": (None,)}
    for scheme in args.schemes:
        for layout in runs[scheme]:
            for water_height, submerged in ((0.15, 0.03), (0.065, 0.015)):
                fx, fy = buoyancy(scheme, layout, water_height, args.xsph, args.set)
                weight = 1000.0 * G * 0.10 * submerged
                print(f"  {scheme + ', ' + (layout or 'surface_fitted'):22s} water {water_height} m: lift / buoyancy "
                      f"{fy / weight:.3f}, drag / buoyancy {fx / weight:+.4f}")


def validate_martin_moyce(args, out):
    ref = np.genfromtxt(VALIDATION / "martin_moyce1952_n2_2_front_table2.csv", delimiter=",", skip_header=5)
    t_ref, z_ref = ref[:, 0], ref[:, 1]
    window = (t_ref >= 1.0) & (t_ref <= 3.0)
    grid = np.linspace(1.0, 3.0, 41)
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(t_ref, z_ref, "ko", label="Martin & Moyce (1952) Table 2")
    ax.plot(t_ref, 1 + 2 * t_ref, "k:", label="Ritter, Z = 1 + 2T")
    print(f"dam break, Martin & Moyce n^2 = 2, h/dx = {args.h_over_dx}, xsph {args.xsph}; scheme paper with wall "
          f"layout {args.layout}, modern with its own")
    for scheme in args.schemes:
        previous = None
        for columns in args.columns:
            t, z = dam_break(columns, args.h_over_dx, scheme, args.layout, args.xsph, args.set)
            error = np.interp(t_ref[window], t, z) / z_ref[window] - 1
            line = (f"  {scheme:6s} a/dx = {columns:3d}: front error over 1 <= T <= 3: max "
                    f"{100 * np.max(np.abs(error)):.1f} %, mean {100 * np.mean(error):+.1f} %")
            z_grid = np.interp(grid, t, z)
            if previous is not None:
                line += f"; max gap to a/dx = {previous[0]}: {np.max(np.abs(z_grid - previous[1])):.3f}"
            previous = (columns, z_grid)
            print(line)
            ax.plot(t, z, ls="-" if scheme == "paper" else "--", label=f"parsph {scheme}, a/dx = {columns}")
    ax.set_xlim(0, 3.5)
    ax.set_ylim(1, 5)
    ax.set_xlabel(r"T = t $\sqrt{2g/a}$")
    ax.set_ylabel("Z = x / a")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "validation_dam_break.png", dpi=120)
    print(f"plots in {out}")


if __name__ == "__main__":
    main()
