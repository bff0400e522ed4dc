"""Neighbour-loop kernels: pass 1 (continuity, strain rate, XSPH) and pass 2 (momentum, wall forces)."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

from .formulas import (DIMENSION, SUPPORT, artificial_viscosity, kernel_dwdr, kernel_norm, kernel_w, reciprocals,
                       sound_speed, viscosity_distance2, wall_repulsion)
from .neighbours import row_range, stencil
from .particles import FLUID, WALL

if TYPE_CHECKING:
    from .config import Case


class KernelConstants(NamedTuple):
    """The case's constants the force kernels read, as one argument (Numba takes a typed named tuple)."""

    h: float  # smoothing length
    r0: float  # reach of the wall force (15): the particle spacing
    alpha: float  # artificial viscosity (12)
    beta: float
    strength: float  # D of the wall force (15)
    n1: int
    n2: int
    gx: float  # gravity
    gy: float
    diffusion: float  # the density diffusion's 2 delta h c0, 0 without it
    shifting: bool  # pass 1 sums the particle concentration and its gradient
    renormalise: bool  # pass 1 inverts the kernel gradient's first moment, pass 2 applies it
    rho0: float  # Tait's equation of state
    b_eos: float
    gamma: float
    viscosity: float  # dynamic viscosity mu of the strain-rate term (11)

    @classmethod
    def of_case(cls, case: Case, b_eos: float) -> KernelConstants:
        """A run's constants, built once; b_eos is Tait's B, which the solver computes from the case."""
        s = case.sph
        h = case.smoothing_length
        return cls(h=h, r0=s.spacing, alpha=s.alpha, beta=s.beta, strength=case.repulsion_strength,
                   n1=s.repulsion_n1, n2=s.repulsion_n2, gx=0.0, gy=-case.fluid.gravity,
                   diffusion=(2.0 * s.density_diffusion_delta * h * case.sound_speed
                              if s.density_diffusion != "none" else 0.0),
                   shifting=s.shifting != "none", renormalise=s.gradient_correction == "renormalised",
                   rho0=case.fluid.rho0, b_eos=b_eos, gamma=case.fluid.gamma,
                   viscosity=case.fluid.viscosity)


# det M from which the gradient correction applies in full, and to which it fades out. A free surface's row reads
# 0.43-0.63 at h = dx, from a lattice to a jitter of 0.3 spacings; water inside reads above 0.82 in 95 % of
# particles at a jitter of 0.15 spacings, 1.026 on a square lattice
CORRECTION_FULL = 0.8
CORRECTION_NONE = 0.6
# a distance below any spacing, in smoothing lengths: keeps dW/dr / r finite for a pair at one place (whose terms
# vanish: x_i - x_j = 0)
TINY_SEPARATION = 1e-9


@numba.njit(inline="always", fastmath=True, cache=True)
def gradient_correction(mxx, mxy, myy):
    """The inverse of a symmetric first moment M, blended linearly in det M to the identity between
    CORRECTION_FULL and CORRECTION_NONE."""
    det = mxx * myy - mxy * mxy
    weight = min(max((det - CORRECTION_NONE) / (CORRECTION_FULL - CORRECTION_NONE), 0.0), 1.0)
    if weight == 0.0:
        return 1.0, 0.0, 1.0
    inv_det = 1.0 / det
    rest = 1.0 - weight
    return rest + weight * myy * inv_det, -weight * mxy * inv_det, rest + weight * mxx * inv_det


@numba.njit(inline="always", fastmath=True, cache=True)
def pair_sums(sums, j, dx, dy, r2, vxi, vyi, rhoi, fi, vx, vy, rho, m, volume, rho_diffused, h, norm, r_tiny,
              diffusing, shifting, renormalise):
    """Pass 1's sums with the water or ghost candidate j at offset (dx, dy) = x_i - x_j added: (laplacian, gxx, gxy,
    gyx, gyy, sx, sy, cx, cy, rx, ry, mxx, mxy, myy, filled), in pass_one's notation. Beyond the kernel's reach
    every term is an exact zero (the kernel and its derivative are)."""
    laplacian, gxx, gxy, gyx, gyy, sx, sy, cx, cy, rx, ry, mxx, mxy, myy, filled = sums
    r = max(math.sqrt(r2), r_tiny)
    dvx = vx[j] - vxi
    dvy = vy[j] - vyi
    rho_sum = rhoi + rho[j]
    inverse_r, inverse_rho_sum, _ = reciprocals(r, rho_sum, 1.0)
    f = kernel_dwdr(r, h, norm) * inverse_r * volume[j]
    if diffusing:
        laplacian += (fi - rho_diffused[j]) * f
    wx = f * dx
    wy = f * dy
    wk = kernel_w(r, h, norm)
    if shifting:
        cx += wx
        cy += wy
        rx += (rho[j] - rhoi) * wx
        ry += (rho[j] - rhoi) * wy
        filled += wk * volume[j]
    if renormalise:
        mxx -= dx * wx
        mxy -= dx * wy
        myy -= dy * wy
    w = 2.0 * wk * m[j] * inverse_rho_sum
    return (laplacian, gxx + dvx * wx, gxy + dvy * wx, gyx + dvx * wy, gyy + dvy * wy, sx + w * dvx, sy + w * dvy,
            cx, cy, rx, ry, mxx, mxy, myy, filled)


@numba.njit(inline="always", fastmath=True, cache=True)
def water_sums(sums, i, candidates, n_water, xi, yi, vxi, vyi, rhoi, fi, x, y, vx, vy, rho, m, volume, rho_diffused,
               h, norm, r_tiny, reach2, n_neigh, diffusing, shifting, renormalise):
    """pair_sums over the n_water water candidates of row i, with how many of them lie within the kernel's reach
    written to n_neigh[i] (not returned beside the sums: Numba 0.68's parfor analysis rejects the nested tuple). Those
    beyond it add exact zeros: summing them costs less than listing the neighbours apart (pass 1 and pass 2
    together took 0.71-0.83 of their time with a list: docs/performance.md, session 21)."""
    count = 0
    for k in range(n_water):
        j = candidates[i, k]
        dx = xi - x[j]
        dy = yi - y[j]
        r2 = dx * dx + dy * dy
        count += r2 < reach2
        sums = pair_sums(sums, j, dx, dy, r2, vxi, vyi, rhoi, fi, vx, vy, rho, m, volume, rho_diffused, h, norm,
                         r_tiny, diffusing, shifting, renormalise)
    n_neigh[i] = count
    return sums


@numba.njit(inline="always", fastmath=True, cache=True)
def ghost_sums(sums, i, candidates, n_other, last, xi, yi, vxi, vyi, rhoi, fi, x, y, vx, vy, rho, m, volume, kind,
               rho_diffused, h, norm, r_tiny, reach2, n_neigh, diffusing, shifting, renormalise):
    """pair_sums over the ghosts within the kernel's reach among the n_other candidates at the back of row i (its
    virtual particles take no part), each counted in n_neigh[i]."""
    count = 0
    for k in range(last - n_other, last):
        j = candidates[i, k]
        dx = xi - x[j]
        dy = yi - y[j]
        r2 = dx * dx + dy * dy
        if kind[j] != WALL and r2 < reach2:
            sums = pair_sums(sums, j, dx, dy, r2, vxi, vyi, rhoi, fi, vx, vy, rho, m, volume, rho_diffused, h, norm,
                             r_tiny, diffusing, shifting, renormalise)
            count += 1
    n_neigh[i] += count
    return sums


@numba.njit(inline="always", fastmath=True, cache=True)
def store_sums(i, sums, rhoi, diffusion, shifting, renormalise, drho, sxx, sxy, syy, xsph_x, xsph_y, grad_c_x,
               grad_c_y, concentration, density_along_shift, correction_xx, correction_xy, correction_yy):
    """Row i's continuity rate, strain rate, XSPH sum and the options' outputs from its pass 1 sums."""
    laplacian, gxx, gxy, gyx, gyy, sx, sy, cx, cy, rx, ry, mxx, mxy, myy, filled = sums
    div = gxx + gyy
    drho[i] = -rhoi * div + diffusion * laplacian
    sxx[i] = 2.0 * gxx - 2.0 / 3.0 * div
    syy[i] = 2.0 * gyy - 2.0 / 3.0 * div
    sxy[i] = gxy + gyx
    xsph_x[i] = sx
    xsph_y[i] = sy
    if shifting:
        grad_c_x[i] = cx
        grad_c_y[i] = cy
        concentration[i] = filled
        density_along_shift[i] = -(cx * rx + cy * ry)
    lxx, lxy, lyy = gradient_correction(mxx, mxy, myy) if renormalise else (1.0, 0.0, 1.0)
    correction_xx[i] = lxx
    correction_xy[i] = lxy
    correction_yy[i] = lyy


@numba.njit(parallel=True, fastmath=True, cache=True)
def pass_one(constants, targets, x, y, vx, vy, rho, m, volume, kind, candidates, n_candidates, drho, sxx, sxy, syy,
             xsph_x, xsph_y, grad_c_x, grad_c_y, concentration, density_along_shift, correction_xx, correction_xy,
             correction_yy, n_neigh, rho_diffused):
    """Velocity gradient sums over water and ghost neighbours, for the water particles among the rows
    `targets`, over their candidates (neighbours.list_candidates: row i of `candidates` holds n_candidates[i, 0]
    water candidates from its front and n_candidates[i, 1] ghosts and virtual particles from its back, before the
    last slot). The water is summed without asking who lies within the kernel's reach (the rest add exact
    zeros); the ghosts within it are summed, the virtual particles are not (they act only in pass 2).
    n_neigh[i] counts the water and ghost neighbours within 2h.

    G^ab = sum_j (m_j/rho_j) (v_j - v_i)^b dW_ij/dx_i^a gives the continuity equation (5),
    drho_i = -rho_i tr(G), and the strain rate (7), S = G + G^T - (2/3) tr(G) I. The XSPH sum (13)
    sum_j m_j / rho_ij (v_j - v_i) W_ij is returned without its factor eps. `volume` holds each row's m / rho,
    worked out once an evaluation rather than for every pair (pass 1 ran 7-10 % faster).

    With `constants.diffusion` = 2 delta h c0 > 0, drho_i gains the density diffusion
    diffusion * sum_j (m_j/rho_j) (f_i - f_j) (dW/dr)_ij / r_ij over water and ghost neighbours j, with f = rho_diffused
    (the density, or its part above the hydrostatic): 2 sum_j V_j (f_i - f_j) x_ij . grad W_ij / r_ij^2 is
    the SPH Laplacian of f, and its pair terms are antisymmetric, so sum_i V_i drho_i is unchanged.

    With `constants.shifting`: the particle concentration C = V_i W(0) + sum_j V_j W_ij
    (1 inside the water, about 1/2 on a free surface, above 1 where particles crowd) and its gradient
    grad C = sum_j V_j grad_i W_ij, both over water and ghosts, and the density's rate of change along the shift's
    direction -grad C, -grad C . grad rho with grad rho = sum_j V_j (rho_j - rho_i) grad_i W_ij; left untouched
    without.

    With `constants.renormalise`: the kernel gradient's first moment M = sum_j V_j (x_j - x_i) grad_i W_ij over
    water and ghosts, and the correction L = M^-1 that pass 2 applies at both ends of a pair. On a lattice M is not
    the identity at h = dx: 1.013 on a square one and 0.978 on a hexagonal one (cubic spline), so a still column's
    pressure settled 0.8 % below the weight of the water above as laid out and 1.9 % above it once shifting had
    moved it towards a hexagonal order. Where the kernel is cut off (a free surface: det M about 1/2) M^-1 would
    amplify a one-sided sum, so L is blended to the identity as det M falls from CORRECTION_FULL to
    CORRECTION_NONE. Without: L = I.
    """
    h = constants.h
    diffusion = constants.diffusion
    diffusing = diffusion > 0.0
    shifting = constants.shifting
    renormalise = constants.renormalise
    norm = kernel_norm(h, DIMENSION)
    reach2 = (SUPPORT * h) ** 2
    r_tiny = TINY_SEPARATION * h
    last = candidates.shape[1] - 1
    for t in numba.prange(len(targets)):
        i = targets[t]
        if kind[i] != FLUID:
            continue
        xi = x[i]
        yi = y[i]
        vxi = vx[i]
        vyi = vy[i]
        rhoi = rho[i]
        fi = rho_diffused[i]
        n_water = n_candidates[i, 0]
        own_volume = volume[i] * kernel_w(0.0, h, norm)
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, own_volume)
        # the loop over the water compiled with the options as constants for the paper's scheme and the modern one:
        # asked every pair, they cost the loop a third of its time
        if not (diffusing or shifting or renormalise):
            sums = water_sums(sums, i, candidates, n_water, xi, yi, vxi, vyi, rhoi, fi, x, y, vx, vy, rho, m, volume,
                              rho_diffused, h, norm, r_tiny, reach2, n_neigh, False, False, False)
        elif diffusing and shifting and renormalise:
            sums = water_sums(sums, i, candidates, n_water, xi, yi, vxi, vyi, rhoi, fi, x, y, vx, vy, rho, m, volume,
                              rho_diffused, h, norm, r_tiny, reach2, n_neigh, True, True, True)
        else:
            sums = water_sums(sums, i, candidates, n_water, xi, yi, vxi, vyi, rhoi, fi, x, y, vx, vy, rho, m, volume,
                              rho_diffused, h, norm, r_tiny, reach2, n_neigh, diffusing, shifting, renormalise)
        sums = ghost_sums(sums, i, candidates, n_candidates[i, 1], last, xi, yi, vxi, vyi, rhoi, fi, x, y, vx, vy, rho,
                          m, volume, kind, rho_diffused, h, norm, r_tiny, reach2, n_neigh, diffusing, shifting,
                          renormalise)
        store_sums(i, sums, rhoi, diffusion, shifting, renormalise, drho, sxx, sxy, syy, xsph_x, xsph_y, grad_c_x,
                   grad_c_y, concentration, density_along_shift, correction_xx, correction_xy, correction_yy)


@numba.njit(parallel=True, fastmath=True, cache=True)
def particle_factors(constants, n, p, rho, sxx, sxy, syy, c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy):
    """Per particle, once, what pass 2 would otherwise recompute for every pair: the sound speed, p / rho^2
    and the viscous stress over density squared, tau = mu S / rho^2."""
    b_eos = constants.b_eos
    gamma = constants.gamma
    mu = constants.viscosity
    for i in numba.prange(n):
        inv_rho2 = 1.0 / (rho[i] * rho[i])
        c_sound[i] = sound_speed(p[i], rho[i], b_eos, gamma)
        p_over_rho2[i] = p[i] * inv_rho2
        tau_xx[i] = mu * inv_rho2 * sxx[i]
        tau_xy[i] = mu * inv_rho2 * sxy[i]
        tau_yy[i] = mu * inv_rho2 * syy[i]


@numba.njit(inline="always", fastmath=True, cache=True)
def pair_force(i, j, dx, dy, r2, x, y, vx, vy, rho, m, c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy, lxx, lxy, lyy,
               correction_xx, correction_xy, correction_yy, h, norm, r_tiny, alpha, beta, renormalise):
    """The acceleration of water particle i from water or ghost neighbour j at offset (dx, dy) = x_i - x_j: pressure,
    artificial viscosity and viscous stress, with the gradient correction L_i = (lxx, lxy, lyy) when renormalising
    (see pass_two). A neighbour at i's very place (a ghost of a particle on its wall line) adds nothing, and so
    does one beyond the kernel's reach."""
    r = max(math.sqrt(r2), r_tiny)
    distance2 = viscosity_distance2(r2, h)
    rho_mean = 0.5 * (rho[i] + rho[j])
    inverse_r, inverse_distance2, inverse_rho_mean = reciprocals(r, distance2, rho_mean)
    f = kernel_dwdr(r, h, norm) * inverse_r
    dvx = vx[i] - vx[j]
    dvy = vy[i] - vy[j]
    visc = artificial_viscosity(dvx * dx + dvy * dy, inverse_distance2, h, 0.5 * (c_sound[i] + c_sound[j]),
                                inverse_rho_mean, alpha, beta)
    if renormalise:
        # the gradient corrected at either end; each end's pressure takes the other end's
        ix = f * (lxx * dx + lxy * dy)
        iy = f * (lxy * dx + lyy * dy)
        jx = f * (correction_xx[j] * dx + correction_xy[j] * dy)
        jy = f * (correction_xy[j] * dx + correction_yy[j] * dy)
        wx = 0.5 * (ix + jx)
        wy = 0.5 * (iy + jy)
        push_x = p_over_rho2[i] * jx + p_over_rho2[j] * ix + visc * wx
        push_y = p_over_rho2[i] * jy + p_over_rho2[j] * iy + visc * wy
    else:
        wx = f * dx
        wy = f * dy
        scalar = p_over_rho2[i] + p_over_rho2[j] + visc
        push_x = scalar * wx
        push_y = scalar * wy
    txx = tau_xx[i] + tau_xx[j]
    txy = tau_xy[i] + tau_xy[j]
    tyy = tau_yy[i] + tau_yy[j]
    return m[j] * (-push_x + txx * wx + txy * wy), m[j] * (-push_y + txy * wx + tyy * wy)


@numba.njit(inline="always", fastmath=True, cache=True)
def water_forces(i, candidates, n_water, x, y, vx, vy, rho, m, c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy, lxx,
                 lxy, lyy, correction_xx, correction_xy, correction_yy, h, norm, r_tiny, alpha, beta, renormalise):
    """The sum of pair_force over the n_water water candidates of row i (those beyond the kernel's reach add exact
    zeros)."""
    accx = 0.0
    accy = 0.0
    for k in range(n_water):
        j = candidates[i, k]
        dx = x[i] - x[j]
        dy = y[i] - y[j]
        fx, fy = pair_force(i, j, dx, dy, dx * dx + dy * dy, x, y, vx, vy, rho, m, c_sound, p_over_rho2, tau_xx,
                            tau_xy, tau_yy, lxx, lxy, lyy, correction_xx, correction_xy, correction_yy, h, norm,
                            r_tiny, alpha, beta, renormalise)
        accx += fx
        accy += fy
    return accx, accy


@numba.njit(inline="always", fastmath=True, cache=True)
def clear_reaction(i, reaction):
    """Row i's share of the reaction on every wall body, zeroed before its wall forces add to it. Only a water row with
    ghost or virtual candidates has a share: the other rows are left as they were, and whoever sums the shares reads
    the rows with such candidates (clearing every row wrote 3.6 MB a step on each of condition I's 2 ranks)."""
    for b in range(reaction.shape[1]):
        reaction[i, b, 0] = 0.0
        reaction[i, b, 1] = 0.0
        reaction[i, b, 2] = 0.0


@numba.njit(inline="always", fastmath=True, cache=True)
def wall_forces(constants, i, candidates, n_other, last, accx, accy, x, y, vx, vy, rho, m, kind, body, c_sound,
                p_over_rho2, tau_xx, tau_xy, tau_yy, correction_xx, correction_xy, correction_yy, body_center, reaction,
                renormalise):
    """(accx, accy) with the forces of the ghosts within 2h and the virtual particles within r0 among the n_other
    candidates at the back of row i added, and their reaction on each wall body added to reaction[i]. (The case's
    constants come as one argument: Python hands a call of 30 arguments or more over as a tuple, which Numba cannot
    inline.)"""
    h = constants.h
    r0 = constants.r0
    norm = kernel_norm(h, DIMENSION)
    r_tiny = TINY_SEPARATION * h
    reach2 = (SUPPORT * h) ** 2
    r0_2 = r0 * r0
    xi = x[i]
    yi = y[i]
    lxx, lxy, lyy = (correction_xx[i], correction_xy[i], correction_yy[i]) if renormalise else (1.0, 0.0, 1.0)
    for k in range(last - n_other, last):
        j = candidates[i, k]
        dx = xi - x[j]
        dy = yi - y[j]
        r2 = dx * dx + dy * dy
        if not r2 < (r0_2 if kind[j] == WALL else reach2):
            continue
        if kind[j] == WALL:
            fr = wall_repulsion(math.sqrt(r2), r0, constants.strength, constants.n1, constants.n2)
            fx = fr * dx
            fy = fr * dy
            px = x[j]
            py = y[j]
        else:
            fx, fy = pair_force(i, j, dx, dy, r2, x, y, vx, vy, rho, m, c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy,
                                lxx, lxy, lyy, correction_xx, correction_xy, correction_yy, h, norm, r_tiny,
                                constants.alpha, constants.beta, renormalise)
            # a ghost: its force on i is reacted by the wall line, midway to the parent's image
            px = 0.5 * (xi + x[j])
            py = 0.5 * (yi + y[j])
        accx += fx
        accy += fy
        bj = body[j]
        rfx = -m[i] * fx
        rfy = -m[i] * fy
        reaction[i, bj, 0] += rfx
        reaction[i, bj, 1] += rfy
        reaction[i, bj, 2] += (px - body_center[bj, 0]) * rfy - (py - body_center[bj, 1]) * rfx
    return accx, accy


@numba.njit(parallel=True, fastmath=True, cache=True)
def pass_two(constants, n_targets, x, y, vx, vy, rho, m, kind, body, candidates, n_candidates, c_sound, p_over_rho2,
             tau_xx, tau_xy, tau_yy, correction_xx, correction_xy, correction_yy, body_center, ax, ay, reaction):
    """Momentum equation (6)+(11) with gravity and the virtual-particle force (15) for water particles,
    over their candidates as pass_one walks them: the water first, then the ghosts and virtual particles.

    Pressure, artificial viscosity and viscous stress act between water and water or ghost neighbours;
    virtual (WALL) neighbours act only through the repulsive force within r0. `reaction[i, b]` collects
    (Fx, Fy, Mz about body_center[b]) of the force particle i exerts on body b through its ghosts
    and virtual particles: the negative of their force on i, times m_i, applied on the wall line (written for the
    water rows with ghost or virtual candidates only, see clear_reaction).
    `c_sound`, `p_over_rho2` and `tau_*` come from particle_factors.

    With `constants.renormalise`, pass 1's corrections L (a ghost's is its parent's, mirrored) enter the pressure
    term as sum_j m_j (p_i / rho_i^2 L_j + p_j / rho_j^2 L_i) grad_i W_ij, the cross-weighted form SPHinXsys
    documents: its part in p_j - p_i carries L_i alone, so a linear pressure field's gradient is exact whatever the
    neighbours' corrections, and the pair term stays antisymmetric, so the water's internal forces cancel and the
    walls carry its whole weight (with L_i alone the still girder's lift read 1.075 of its buoyancy). The
    viscous terms take the mean of the two corrected gradients.
    """
    h = constants.h
    alpha = constants.alpha
    beta = constants.beta
    gx = constants.gx
    gy = constants.gy
    renormalise = constants.renormalise
    norm = kernel_norm(h, DIMENSION)
    r_tiny = TINY_SEPARATION * h
    last = candidates.shape[1] - 1
    for i in numba.prange(n_targets):
        if kind[i] != FLUID:
            continue
        if n_candidates[i, 1] > 0:
            clear_reaction(i, reaction)
        lxx = correction_xx[i]
        lxy = correction_xy[i]
        lyy = correction_yy[i]
        # the water: no kind to ask and nothing stored, and the option compiled in as a constant (asked every pair,
        # it cost the loop a third of its time)
        if renormalise:
            accx, accy = water_forces(i, candidates, n_candidates[i, 0], x, y, vx, vy, rho, m, c_sound, p_over_rho2,
                                      tau_xx, tau_xy, tau_yy, lxx, lxy, lyy, correction_xx, correction_xy,
                                      correction_yy, h, norm, r_tiny, alpha, beta, True)
        else:
            accx, accy = water_forces(i, candidates, n_candidates[i, 0], x, y, vx, vy, rho, m, c_sound, p_over_rho2,
                                      tau_xx, tau_xy, tau_yy, lxx, lxy, lyy, correction_xx, correction_xy,
                                      correction_yy, h, norm, r_tiny, alpha, beta, False)
        accx, accy = wall_forces(constants, i, candidates, n_candidates[i, 1], last, accx, accy, x, y, vx, vy, rho, m,
                                 kind, body, c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy, correction_xx,
                                 correction_xy, correction_yy, body_center, reaction, renormalise)
        ax[i] = accx + gx
        ay[i] = accy + gy


@numba.njit(inline="always", fastmath=True, cache=True)
def water_sums_and_forces(constants, sums, i, candidates, n_water, x, y, vx, vy, rho, m, volume, rho_diffused,
                          c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy, n_neigh, ax, ay, diffusing, shifting):
    """water_sums and water_forces (without the gradient correction) in one loop over row i's water candidates,
    which reads each neighbour once: the sums returned, the neighbours within reach in n_neigh[i], the acceleration
    in (ax[i], ay[i])."""
    h = constants.h
    norm = kernel_norm(h, DIMENSION)
    r_tiny = TINY_SEPARATION * h
    reach2 = (SUPPORT * h) ** 2
    xi = x[i]
    yi = y[i]
    vxi = vx[i]
    vyi = vy[i]
    rhoi = rho[i]
    fi = rho_diffused[i]
    count = 0
    accx = 0.0
    accy = 0.0
    for k in range(n_water):
        j = candidates[i, k]
        dx = xi - x[j]
        dy = yi - y[j]
        r2 = dx * dx + dy * dy
        count += r2 < reach2
        sums = pair_sums(sums, j, dx, dy, r2, vxi, vyi, rhoi, fi, vx, vy, rho, m, volume, rho_diffused, h, norm,
                         r_tiny, diffusing, shifting, False)
        # without the gradient correction pair_force reads no corrections: the stress arrays stand in for them
        fx, fy = pair_force(i, j, dx, dy, r2, x, y, vx, vy, rho, m, c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy,
                            1.0, 0.0, 1.0, tau_xx, tau_xy, tau_yy, h, norm, r_tiny, constants.alpha, constants.beta,
                            False)
        accx += fx
        accy += fy
    n_neigh[i] = count
    ax[i] = accx
    ay[i] = accy
    return sums


@numba.njit(parallel=True, fastmath=True, cache=True)
def one_pass(constants, n_targets, x, y, vx, vy, rho, m, volume, kind, body, candidates, n_candidates, c_sound,
             p_over_rho2, tau_xx, tau_xy, tau_yy, drho, sxx, sxy, syy, xsph_x, xsph_y, grad_c_x, grad_c_y,
             concentration, density_along_shift, correction_xx, correction_xy, correction_yy, n_neigh, rho_diffused,
             body_center, ax, ay, reaction):
    """pass_one's sums and pass_two's accelerations and reactions of the water among the first n_targets rows, in one
    walk over their candidates, for a scheme without the gradient correction ([sph] viscous_strain = 'previous').

    The viscous stress tau_* comes from the strain rate the previous evaluation left (particle_factors of the sxx,
    sxy, syy this one then overwrites for its rows), so that nothing of this evaluation's first sums is needed by a
    neighbour's momentum: each neighbour's fields are read once for both, and no strain rate travels between the
    ranks in the middle of the evaluation (a prototype took 0.56-0.60 of the two passes' time on condition I's tank
    and 0.53 on the dam break; docs/performance.md, session 21). The stress is that of the velocities one step
    earlier, a first-order lag in a term that was at most 1.4e-5 of the largest acceleration in the coarse girder
    case's impact (README, The method).
    """
    h = constants.h
    gx = constants.gx
    gy = constants.gy
    diffusion = constants.diffusion
    diffusing = diffusion > 0.0
    shifting = constants.shifting
    norm = kernel_norm(h, DIMENSION)
    reach2 = (SUPPORT * h) ** 2
    r_tiny = TINY_SEPARATION * h
    last = candidates.shape[1] - 1
    for i in numba.prange(n_targets):
        if kind[i] != FLUID:
            continue
        n_other = n_candidates[i, 1]
        if n_other > 0:
            clear_reaction(i, reaction)
        xi = x[i]
        yi = y[i]
        vxi = vx[i]
        vyi = vy[i]
        rhoi = rho[i]
        fi = rho_diffused[i]
        n_water = n_candidates[i, 0]
        own_volume = volume[i] * kernel_w(0.0, h, norm)
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, own_volume)
        # the paper's scheme compiled with its options as constants (see pass_one)
        if not (diffusing or shifting):
            sums = water_sums_and_forces(constants, sums, i, candidates, n_water, x, y, vx, vy, rho, m, volume,
                                         rho_diffused, c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy, n_neigh, ax, ay,
                                         False, False)
        else:
            sums = water_sums_and_forces(constants, sums, i, candidates, n_water, x, y, vx, vy, rho, m, volume,
                                         rho_diffused, c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy, n_neigh, ax, ay,
                                         diffusing, shifting)
        sums = ghost_sums(sums, i, candidates, n_other, last, xi, yi, vxi, vyi, rhoi, fi, x, y, vx, vy, rho, m, volume,
                          kind, rho_diffused, h, norm, r_tiny, reach2, n_neigh, diffusing, shifting, False)
        store_sums(i, sums, rhoi, diffusion, shifting, False, drho, sxx, sxy, syy, xsph_x, xsph_y, grad_c_x,
                   grad_c_y, concentration, density_along_shift, correction_xx, correction_xy, correction_yy)
        accx, accy = wall_forces(constants, i, candidates, n_other, last, ax[i], ay[i], x, y, vx, vy, rho, m, kind,
                                 body, c_sound, p_over_rho2, tau_xx, tau_xy, tau_yy, correction_xx, correction_xy,
                                 correction_yy, body_center, reaction, False)
        ax[i] = accx + gx
        ay[i] = accy + gy


@numba.njit(parallel=True, fastmath=True, cache=True)
def kernel_sums(px, py, x, y, m, rho, kind, values, n_sources, h, cell_of_point, cell_start, order, ncx, ncy,
                span):
    """Kernel-weighted sums of `values` (rows = particles) at points, over the water among the first
    n_sources rows: sum_j V_j W(x - x_j) values_j and sum_j V_j W(x - x_j), for Shepard interpolation
    once summed over ranks."""
    norm = kernel_norm(h, DIMENSION)
    reach2 = (SUPPORT * h) ** 2
    n_points = px.shape[0]
    n_values = values.shape[1]
    sums = np.zeros((n_points, n_values))
    weight = np.zeros(n_points)
    for q in numba.prange(n_points):
        c = cell_of_point[q]
        first_row, end_row, first_col, last_col = stencil(c, ncx, ncy, span)
        for row in range(first_row, end_row):
            start, end = row_range(row, first_col, last_col, ncx, cell_start)
            for k in range(start, end):
                j = order[k]
                if j >= n_sources or kind[j] != FLUID:
                    continue
                dx = px[q] - x[j]
                dy = py[q] - y[j]
                r2 = dx * dx + dy * dy
                if r2 >= reach2:
                    continue
                w = kernel_w(math.sqrt(r2), h, norm) * m[j] / rho[j]
                weight[q] += w
                for v in range(n_values):
                    sums[q, v] += w * values[j, v]
    return sums, weight
