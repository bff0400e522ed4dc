"""Kick-drift-kick leapfrog kernels for water and the prescribed motion of wall particles.

Why kick-drift-kick: it is second order and time-reversible for the conservative forces, needs one force
evaluation per step (a predictor-corrector needs two), and is the integrator of the large SPH codes
(Gadget's KDK). Velocity-dependent terms (artificial viscosity, viscous stress, continuity, XSPH) are
evaluated with the velocity and density predicted to the end of the step, v^n+1/2 + dt/2 a^n, as Gadget
and Springel (2010) do, which keeps the scheme second order for them too. One step:

    kick:    v^{n+1/2} = v^n + dt/2 a^n,           rho^{n+1/2} = rho^n + dt/2 drho^n
    drift:   x^{n+1}   = x^n + dt (v^{n+1/2} + eps xsph^n)
    predict: v*        = v^{n+1/2} + dt/2 a^n,     rho* likewise; then evaluate a^{n+1}, drho^{n+1}
    kick:    v^{n+1}   = v^{n+1/2} + dt/2 a^{n+1}, rho^{n+1} likewise
"""
import numba

from .particles import FLUID, WALL


@numba.njit(parallel=True, fastmath=True, cache=True)
def kick(n, kind, vx, vy, rho, ax, ay, drho, half_dt, vx_out, vy_out, rho_out):
    """v_out = v + half_dt a, rho_out = rho + half_dt drho for water; wall rows keep their prescribed values."""
    for i in numba.prange(n):
        if kind[i] == FLUID:
            vx_out[i] = vx[i] + half_dt * ax[i]
            vy_out[i] = vy[i] + half_dt * ay[i]
            rho_out[i] = rho[i] + half_dt * drho[i]
        else:
            vx_out[i] = vx[i]
            vy_out[i] = vy[i]
            rho_out[i] = rho[i]


@numba.njit(parallel=True, fastmath=True, cache=True)
def drift(n, kind, x, y, vx, vy, xsph_x, xsph_y, eps, dt):
    """Water moves with its XSPH velocity v + eps xsph (13)-(14); wall particles with their own velocity."""
    for i in numba.prange(n):
        if kind[i] == FLUID:
            x[i] += dt * (vx[i] + eps * xsph_x[i])
            y[i] += dt * (vy[i] + eps * xsph_y[i])
        elif kind[i] == WALL:
            x[i] += dt * vx[i]
            y[i] += dt * vy[i]
