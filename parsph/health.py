"""The run's health: the water's extremes in one pass, and the blow-up the health check stops on."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numba
import numpy as np

from .particles import FLUID

if TYPE_CHECKING:
    from .solver import Simulation


class BlowUp(RuntimeError):
    """The run produced a non-finite value or a water speed above the case's bound."""


@numba.njit(cache=True)
def water_extremes(n, kind, vx, vy, rho, ax, ay, rho0):
    """Largest speed^2, smallest and largest density (rho0 if larger / smaller) and largest acceleration^2
    of the water among the first n rows, in one pass; a NaN velocity or density makes the speed^2 and the
    smallest density NaN."""
    v2_max = 0.0
    a2_max = 0.0
    rho_min = rho0
    rho_max = rho0
    nan_seen = False
    for i in range(n):
        if kind[i] == FLUID:
            v2 = vx[i] * vx[i] + vy[i] * vy[i]
            nan_seen = nan_seen or v2 != v2 or rho[i] != rho[i]
            v2_max = max(v2_max, v2)
            rho_min = min(rho_min, rho[i])
            rho_max = max(rho_max, rho[i])
            a2_max = max(a2_max, ax[i] * ax[i] + ay[i] * ay[i])
    if nan_seen:
        return math.nan, math.nan, rho_max, a2_max
    return v2_max, rho_min, rho_max, a2_max


def blow_up_message(sim: Simulation, bad_here: bool, rho_min: float) -> str:
    """What a BlowUp says: the step and time, and where this rank saw it blow up (if it did, `bad_here`): its
    fastest water particle (a NaN counts as fastest) and its smallest density."""
    detail = ""
    if bad_here:
        P = sim.particles
        water = P.fluid_mask()
        speed = np.hypot(P.owned("vx")[water], P.owned("vy")[water])
        worst = int(np.argmax(np.where(np.isfinite(speed), speed, np.inf)))
        detail = (f" (rank {sim.domain.rank}: particle gid {int(P.owned('gid')[water][worst])} at "
                  f"x = {P.owned('x')[water][worst]:.4g}, y = {P.owned('y')[water][worst]:.4g} m has speed "
                  f"{speed[worst]:.4g} m/s, minimum density {rho_min:.4g} kg/m^3)")
    return (f"the run blew up at step {sim.step_count}, t = {sim.time:.6g} s: a water speed above the bound "
            f"{sim.case.max_speed:.4g} m/s ([output] max_speed) or a non-finite value{detail}")
