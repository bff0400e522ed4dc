"""Particle shifting's threshold against the swelling of the water: Buchner's dam break with the modern scheme.

Each argument (one run's overrides, quoted; the modern scheme with shifting at 5 mm otherwise) gives the wall
probe's plateau 3 < T < 5 against the experiment's, the highest water on the downstream wall (run-up), and at
T = 6 the share of the 0.1 x 0.1 m corner at the wall's foot that the water particles fill (count times
spacing squared over the area) with their mean concentration C. Water that swells runs higher and fills the
corner less: a shift that moves particles outward shows in both, and its continuity-equation density does not.
Usage: python run_scripts/shifting_study.py 'sph.shifting="none"' 'sph.shifting_concentration=0.95' ''
(overrides separated by spaces inside the quotes; '' or no argument: shifting at its default threshold).
Runs on one core; a 5 mm run takes about 3 minutes here.
"""
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
from mpi4py import MPI

from parsph.config import load_case
from parsph.gauges import Gauges
from parsph.outputs import Plugin
from parsph.particles import FLUID
from parsph.solver import Simulation
from validate_core import HERE, G, buchner_reference, pressure_measures

CORNER = 0.1  # m: the corner's side, and the band beside the wall in which the run-up is read


class WallWater(Plugin):
    """The highest water particle within CORNER of the downstream wall, and at the last call the corner's fill
    and its mean concentration."""

    def __init__(self, interval, length, spacing):
        super().__init__(interval)
        self.length, self.spacing = length, spacing
        self.runup, self.fill, self.concentration = 0.0, math.nan, math.nan

    def write(self, sim):
        P = sim.particles
        water = P.owned("kind") == FLUID
        x, y = P.owned("x")[water], P.owned("y")[water]
        beside = x > self.length - CORNER
        self.runup = max(self.runup, float(y[beside].max(initial=0.0)))
        corner = beside & (y < CORNER)
        self.fill = corner.sum() * self.spacing ** 2 / CORNER ** 2
        self.concentration = float(P.owned("concentration")[water][corner].mean()) if corner.any() else math.nan


def run(overrides):
    case = load_case(HERE / "dam_break_buchner.toml", ['sph.scheme="modern"', 'sph.shifting="fickian"',
                                                       "sph.spacing=0.005", "output.progress=false", *overrides])
    height = case.geometry.water_height
    wall_water = WallWater(0.005, case.geometry.length, case.sph.spacing)
    with tempfile.TemporaryDirectory() as folder:
        Simulation(case, MPI.COMM_SELF, [Gauges(folder, case.gauges), wall_water]).run()
        rows = np.genfromtxt(Path(folder) / "gauges.csv", delimiter=",", skip_header=1)
    t, p = rows[:, 0] * math.sqrt(G / height), np.nan_to_num(rows[:, 1]) / (case.fluid.rho0 * G * height)
    _, _, plateau, _ = pressure_measures(t, p, p)
    concentration = wall_water.concentration if case.sph.shifting != "none" else math.nan
    return plateau, wall_water.runup, wall_water.fill, concentration


def main(args):
    t_ref, p_ref = buchner_reference()
    _, _, plateau_ref, _ = pressure_measures(t_ref, p_ref, p_ref)
    print(f"Buchner's dam break, modern scheme, dx = 5 mm; experiment's plateau {plateau_ref:.3f} rho g H")
    print("| overrides | plateau 3 < T < 5 | run-up on the wall [m] | corner filled at T = 6 | mean C there |")
    print("|---|---|---|---|---|")
    for overrides in args or [""]:
        plateau, runup, fill, concentration = run(overrides.split())
        print(f"| {overrides or '(defaults)'} | {plateau:.3f} ({100 * (plateau / plateau_ref - 1):+.1f} %) | "
              f"{runup:.3f} | {fill:.3f} | {concentration:.3f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
