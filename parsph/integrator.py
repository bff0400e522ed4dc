"""Kick-drift-kick leapfrog kernels for water, the XSPH velocity smoothing, and the prescribed motion of walls.

Why kick-drift-kick: it is second order and time-reversible for the conservative forces, needs one force
evaluation per step (a predictor-corrector needs two), and is the integrator of the large SPH codes
(Gadget's KDK). Velocity-dependent terms (artificial viscosity, viscous stress, continuity, XSPH) are
evaluated with the velocity and density predicted to the end of the step, v^n+1/2 + dt/2 a^n, as Gadget
and Springel (2010) do, which keeps the scheme second order for them too; the viscous stress, with [sph]
viscous_strain = "previous" (the default), takes the strain rate of the step before's prediction, a first-order lag
in a term about 1e-5 of the largest acceleration (docs/method.md, section 7.2). One step:

    kick:    v^{n+1/2} = v^n + dt/2 a^n,           rho^{n+1/2} = rho^n + dt/2 drho^n
    drift:   x^{n+1}   = x^n + dt v^{n+1/2}        ('position' XSPH: + dt eps xsph^n)
    shift:   x^{n+1}  += -A h U dt grad C^n         (with [sph] shifting, U = c0 or |v^{n+1/2}|, see shift)
    predict: v*        = v^{n+1/2} + dt/2 a^n,     rho* likewise; then evaluate a^{n+1}, drho^{n+1}, xsph^{n+1}
    kick:    v^{n+1}   = v^{n+1/2} + dt/2 a^{n+1}, rho^{n+1} likewise
    smooth:  v^{n+1}  += eps xsph^{n+1}             ('velocity' XSPH, the paper's (13))

Why the velocity smoothing comes last: the paper's (13) updates the velocity from the forces, then replaces
it by its smoothed value, then moves the particle with that; at the end of step n it is exactly the
velocity the drift of step n+1 uses (through the first kick), and it is what the step's outputs and
checkpoint see. The sum xsph^{n+1} is taken in the one force evaluation, at x^{n+1} with the predicted v*;
it differs from the sum over v^{n+1} by dt/2 (a^{n+1} - a^n), second order, and a second pass over the
neighbours to remove that would double the cost of pass 1. Among water particles the pair term
m_j/rho_ij (v_j - v_i) W_ij is antisymmetric, so the smoothing conserves momentum exactly whatever
velocity the sum was taken with; near a wall the ghosts (normal velocity reversed, tangential kept) make it
damp the motion toward the wall, not along it.
"""
import math

import numba

from .particles import FLUID, WALL


# The helpers below choose by kind with selects, not branches, and the loops keep each row's values in registers
# rather than reading back what they stored: the compiler then works four rows at once (kick_drift_predict took
# 0.14 against 0.24 ms for 50 000 rows on one core, docs/performance.md, session 25)


@numba.njit(inline="always", fastmath=True, cache=True)
def kick_of(i, kind, ax, ay, drho, half_dt):
    """Row i's change of (vx, vy, rho) in a kick of half_dt: water by its rates; a wall row none (it keeps its
    prescribed values)."""
    water = kind[i] == FLUID
    return (half_dt * ax[i] if water else 0.0, half_dt * ay[i] if water else 0.0,
            half_dt * drho[i] if water else 0.0)


@numba.njit(inline="always", fastmath=True, cache=True)
def kicked(i, kind, vx, vy, rho, ax, ay, drho, half_dt):
    """Row i's (vx, vy, rho) after a kick of half_dt (see kick_of)."""
    kick_x, kick_y, kick_rho = kick_of(i, kind, ax, ay, drho, half_dt)
    return vx[i] + kick_x, vy[i] + kick_y, rho[i] + kick_rho


@numba.njit(inline="always", fastmath=True, cache=True)
def move(i, kind, x, y, vxi, vyi, xsph_x, xsph_y, eps, dt):
    """Row i moved over dt: water with v + eps xsph (Monaghan's XSPH; eps = 0 for the velocity smoothing), a wall
    particle with its own velocity, a ghost not at all."""
    water = kind[i] == FLUID
    moving = water or kind[i] == WALL
    smoothing_x = eps * xsph_x[i] if water else 0.0
    smoothing_y = eps * xsph_y[i] if water else 0.0
    x[i] += dt * (vxi + smoothing_x) if moving else 0.0
    y[i] += dt * (vyi + smoothing_y) if moving else 0.0


@numba.njit(parallel=True, fastmath=True, cache=True)
def kick(n, kind, vx, vy, rho, ax, ay, drho, half_dt, vx_out, vy_out, rho_out):
    """v_out = v + half_dt a, rho_out = rho + half_dt drho for water; wall rows keep their prescribed values."""
    for i in numba.prange(n):
        vx_out[i], vy_out[i], rho_out[i] = kicked(i, kind, vx, vy, rho, ax, ay, drho, half_dt)


@numba.njit(parallel=True, fastmath=True, cache=True)
def drift(n, kind, x, y, vx, vy, xsph_x, xsph_y, eps, dt):
    """The rows moved over dt with the velocities vx, vy (see move)."""
    for i in numba.prange(n):
        move(i, kind, x, y, vx[i], vy[i], xsph_x, xsph_y, eps, dt)


@numba.njit(parallel=True, fastmath=True, cache=True)
def kick_drift_predict(n, kind, x, y, vx, vy, rho, ax, ay, drho, xsph_x, xsph_y, eps, dt, vx_half, vy_half,
                       rho_half):
    """A step's first kick (into the _half arrays), drift and prediction (v, rho <- the half step's plus another
    half kick) in one loop over the rows, for a step without shifting between the drift and the prediction: one pass
    over the arrays where three took 0.5 ms of condition I's step."""
    half_dt = 0.5 * dt
    for i in numba.prange(n):
        kick_x, kick_y, kick_rho = kick_of(i, kind, ax, ay, drho, half_dt)
        vxi = vx[i] + kick_x
        vyi = vy[i] + kick_y
        rhoi = rho[i] + kick_rho
        vx_half[i] = vxi
        vy_half[i] = vyi
        rho_half[i] = rhoi
        move(i, kind, x, y, vxi, vyi, xsph_x, xsph_y, eps, dt)
        vx[i] = vxi + kick_x
        vy[i] = vyi + kick_y
        rho[i] = rhoi + kick_rho


@numba.njit(parallel=True, fastmath=True, cache=True)
def kick_and_smooth(n, kind, vx_half, vy_half, rho_half, ax, ay, drho, half_dt, vx, vy, rho, xsph_x, xsph_y, eps):
    """A step's last kick, v, rho <- the half step's plus half_dt times the new rates, then for water the paper's
    XSPH (13) as a velocity smoothing, v <- v + eps xsph (eps = 0: none)."""
    for i in numba.prange(n):
        vxi, vyi, rho[i] = kicked(i, kind, vx_half, vy_half, rho_half, ax, ay, drho, half_dt)
        if kind[i] == FLUID:
            vxi += eps * xsph_x[i]
            vyi += eps * xsph_y[i]
        vx[i] = vxi
        vy[i] = vyi


@numba.njit(parallel=True, fastmath=True, cache=True)
def shift(n, kind, x, y, vx, vy, rho, grad_c_x, grad_c_y, concentration, density_along_shift, length,
          length_per_speed, limit, least, convex_corners, corner_reach, corner_least):
    """Fickian particle shifting: water moves by -D grad C with D = length + length_per_speed |v| (coefficient
    h c0 dt, or coefficient h dt times the particle's own speed), at most `limit`, where its concentration C is at
    least `least`, and takes the density of where it lands, to first order (rho += delta x . grad rho).

    Why the density: in still water the density grows with depth while a lattice's spacing does not, so the
    particles' volumes m / rho shrink downward and grad C points up: the shift moves the water down, and a
    particle that kept its density would carry a pressure from higher up (the still tank at 2.5 mm read 1.9 %
    low at mid-depth without this).

    Why not below: there the kernel is cut off by air (a free surface, where grad C points into the water
    whatever the order) or the particles stand sparser than their volumes, and a shift down grad C moves water
    outward: it swells, and its continuity-equation density does not see it. A crowded particle has C above 1
    and is shifted.

    Why only a crowded particle (C at least `corner_least`) within `corner_reach` of a convex corner (the
    girder's): there the two faces' mirror images meet on the corner's bisector, and an image comes or goes as
    its parent crosses the line that maps onto it, so C jumps with the particles' order. Shifted on those
    jumps, the still water round a submerged girder rang at 14-31 % of the hydrostatic pressure over 0.3-0.6 s.
    A particle stacked on another, which the shift must part, has C of about 1 + W(0) dx^2 = 1.45 at h = dx.
    """
    n_corners = convex_corners.shape[0]
    reach2 = corner_reach * corner_reach
    for i in numba.prange(n):
        if kind[i] == FLUID and concentration[i] >= least:
            if concentration[i] < corner_least:
                near_corner = False
                for k in range(n_corners):
                    cx = x[i] - convex_corners[k, 0]
                    cy = y[i] - convex_corners[k, 1]
                    near_corner |= cx * cx + cy * cy < reach2
                if near_corner:
                    continue
            d = length + length_per_speed * math.sqrt(vx[i] * vx[i] + vy[i] * vy[i])
            sx = -d * grad_c_x[i]
            sy = -d * grad_c_y[i]
            size = math.sqrt(sx * sx + sy * sy)
            scale = min(1.0, limit / size) if size > 0.0 else 1.0
            x[i] += scale * sx
            y[i] += scale * sy
            rho[i] += scale * d * density_along_shift[i]
