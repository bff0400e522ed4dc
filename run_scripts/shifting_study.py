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

from parsph.outputs import Plugin
from parsph.particles import FLUID
from validate_core import buchner, buchner_reference, pressure_measures

CORNER = 0.1  # m: the corner's side, and the band beside the wall in which the run-up is read


class WallWater(Plugin):
    """The highest water particle within CORNER of the downstream wall, and at the last call the corner's fill
    and, for a run that shifts, its mean concentration."""

    def __init__(self, interval):
        super().__init__(interval)
        self.runup, self.fill, self.concentration = 0.0, math.nan, math.nan

    def write(self, sim):
        P = sim.particles
        length, spacing = sim.case.geometry.length, sim.case.sph.spacing
        water = P.owned("kind") == FLUID
        x, y = P.owned("x")[water], P.owned("y")[water]
        beside = x > length - CORNER
        self.runup = max(self.runup, float(y[beside].max(initial=0.0)))
        corner = beside & (y < CORNER)
        self.fill = corner.sum() * spacing ** 2 / CORNER ** 2
        if sim.case.sph.shifting != "none" and corner.any():
            self.concentration = float(P.owned("concentration")[water][corner].mean())


def run(overrides):
    wall_water = WallWater(0.005)
    t, p = buchner("modern", 0.005, "velocity", ['sph.shifting="fickian"', *overrides], [wall_water])
    _, _, plateau, _ = pressure_measures(t, p, p)
    return plateau, wall_water.runup, wall_water.fill, wall_water.concentration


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
