"""Neighbour-loop kernels: pass 1 (continuity, strain rate, XSPH) and pass 2 (momentum, wall forces)."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

from .formulas import (DIMENSION, SUPPORT, artificial_viscosity, kernel_dwdr, kernel_norm, kernel_w, sound_speed,
                       wall_repulsion)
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
                   shifting=s.shifting != "none", rho0=case.fluid.rho0, b_eos=b_eos, gamma=case.fluid.gamma,
                   viscosity=case.fluid.viscosity)


@numba.njit(parallel=True, fastmath=True, cache=True)
def pass_one(constants, targets, x, y, vx, vy, rho, m, kind, cell_of, cell_start, order, ncx, ncy, span,
             drho, sxx, sxy, syy, xsph_x, xsph_y, grad_c_x, grad_c_y, concentration, density_along_shift, n_neigh,
             listed, n_listed, rho_diffused):
    """Velocity gradient sums over water and ghost neighbours, for the water particles among the rows
    `targets`.

    G^ab = sum_j (m_j/rho_j) (v_j - v_i)^b dW_ij/dx_i^a gives the continuity equation (5),
    drho_i = -rho_i tr(G), and the strain rate (7), S = G + G^T - (2/3) tr(G) I. The XSPH sum (13)
    sum_j m_j / rho_ij (v_j - v_i) W_ij is returned without its factor eps.

    With `constants.diffusion` = 2 delta h c0 > 0, drho_i gains the density diffusion
    diffusion * sum_j (m_j/rho_j) (f_i - f_j) (dW/dr)_ij / r_ij over water and ghost neighbours j, with f = rho_diffused
    (the density, or its part above the hydrostatic): 2 sum_j V_j (f_i - f_j) x_ij . grad W_ij / r_ij^2 is
    the SPH Laplacian of f, and its pair terms are antisymmetric, so sum_i V_i drho_i is unchanged.

    With `constants.shifting`: the particle concentration C = V_i W(0) + sum_j V_j W_ij
    (1 inside the water, about 1/2 on a free surface, above 1 where particles crowd) and its gradient
    grad C = sum_j V_j grad_i W_ij, both over water and ghosts, and the density's rate of change along the shift's
    direction -grad C, -grad C . grad rho with grad rho = sum_j V_j (rho_j - rho_i) grad_i W_ij; left untouched
    without.

    The same scan lists, for pass 2, the neighbours each particle interacts with: water and ghosts within
    2h, virtual (WALL) particles within r0. Row i of `listed` holds the first of them and n_listed[i] their
    number; the row's last slot takes every candidate's write once the row is full, so when n_listed[i]
    reaches the row's length the caller widens the table and repeats the pass.
    """
    h = constants.h
    r0 = constants.r0
    diffusion = constants.diffusion
    shifting = constants.shifting
    norm = kernel_norm(h, DIMENSION)
    reach2 = (SUPPORT * h) ** 2
    r0_2 = r0 * r0
    # below any spacing: keeps dW/dr / r finite for a particle and itself (whose terms vanish: v_j - v_i = 0)
    r_tiny = 1e-9 * h
    last = listed.shape[1] - 1
    for t in numba.prange(len(targets)):
        i = targets[t]
        n_listed[i] = 0
        if kind[i] != FLUID:
            continue
        xi = x[i]
        yi = y[i]
        vxi = vx[i]
        vyi = vy[i]
        rhoi = rho[i]
        fi = rho_diffused[i]
        laplacian = 0.0
        gxx = 0.0
        gxy = 0.0
        gyx = 0.0
        gyy = 0.0
        sx = 0.0
        sy = 0.0
        cx = 0.0
        cy = 0.0
        rx = 0.0
        ry = 0.0
        filled = m[i] / rhoi * kernel_w(0.0, h, norm)
        count = 0
        n_list = 0
        c = cell_of[i]
        first_row, end_row, first_col, last_col = stencil(c, ncx, ncy, span)
        for row in range(first_row, end_row):
            start, end = row_range(row, first_col, last_col, ncx, cell_start)
            for k in range(start, end):
                j = order[k]
                dx = xi - x[j]
                dy = yi - y[j]
                r2 = dx * dx + dy * dy
                wall = kind[j] == WALL
                near = (r2 < (r0_2 if wall else reach2)) & (j != i)
                # every candidate is written at the list's end, which moves on only for a neighbour: no branch
                listed[i, min(n_list, last)] = j
                n_list += near
                if wall or not near:
                    continue
                count += 1
                r = max(math.sqrt(r2), r_tiny)
                dvx = vx[j] - vxi
                dvy = vy[j] - vyi
                f = kernel_dwdr(r, h, norm) / r * m[j] / rho[j]
                if diffusion > 0.0:
                    laplacian += (fi - rho_diffused[j]) * f
                wx = f * dx
                wy = f * dy
                if shifting:
                    cx += wx
                    cy += wy
                    rx += (rho[j] - rhoi) * wx
                    ry += (rho[j] - rhoi) * wy
                gxx += dvx * wx
                gxy += dvy * wx
                gyx += dvx * wy
                gyy += dvy * wy
                wk = kernel_w(r, h, norm)
                if shifting:
                    filled += wk * m[j] / rho[j]
                w = wk * m[j] / (0.5 * (rhoi + rho[j]))
                sx += w * dvx
                sy += w * dvy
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
        n_neigh[i] = count
        n_listed[i] = n_list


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


@numba.njit(parallel=True, fastmath=True, cache=True)
def pass_two(constants, n_targets, x, y, vx, vy, rho, m, kind, body, listed, n_listed, c_sound, p_over_rho2,
             tau_xx, tau_xy, tau_yy, body_center, ax, ay, reaction):
    """Momentum equation (6)+(11) with gravity and the virtual-particle force (15) for water particles,
    over the neighbours pass 1 listed.

    Pressure, artificial viscosity and viscous stress act between water and water or ghost neighbours;
    virtual (WALL) neighbours act only through the repulsive force within r0. `reaction[i, b]` collects
    (Fx, Fy, Mz about body_center[b]) of the force particle i exerts on body b through its ghosts
    and virtual particles: the negative of their force on i, times m_i, applied on the wall line.
    `c_sound`, `p_over_rho2` and `tau_*` come from particle_factors.
    """
    h = constants.h
    alpha = constants.alpha
    beta = constants.beta
    r0 = constants.r0
    strength = constants.strength
    n1 = constants.n1
    n2 = constants.n2
    gx = constants.gx
    gy = constants.gy
    norm = kernel_norm(h, DIMENSION)
    n_bodies = reaction.shape[1]
    for i in numba.prange(n_targets):
        for b in range(n_bodies):
            reaction[i, b, 0] = 0.0
            reaction[i, b, 1] = 0.0
            reaction[i, b, 2] = 0.0
        if kind[i] != FLUID:
            continue
        xi = x[i]
        yi = y[i]
        accx = 0.0
        accy = 0.0
        for k in range(n_listed[i]):
            j = listed[i, k]
            dx = xi - x[j]
            dy = yi - y[j]
            r2 = dx * dx + dy * dy
            if kind[j] == WALL:
                fr = wall_repulsion(math.sqrt(r2), r0, strength, n1, n2)
                fx = fr * dx
                fy = fr * dy
                px = x[j]
                py = y[j]
            elif r2 > 0.0:
                r = math.sqrt(r2)
                f = kernel_dwdr(r, h, norm) / r
                wx = f * dx
                wy = f * dy
                dvx = vx[i] - vx[j]
                dvy = vy[i] - vy[j]
                visc = artificial_viscosity(dvx * dx + dvy * dy, r2, h, 0.5 * (c_sound[i] + c_sound[j]),
                                            0.5 * (rho[i] + rho[j]), alpha, beta)
                scalar = p_over_rho2[i] + p_over_rho2[j] + visc
                txx = tau_xx[i] + tau_xx[j]
                txy = tau_xy[i] + tau_xy[j]
                tyy = tau_yy[i] + tau_yy[j]
                fx = m[j] * (-scalar * wx + txx * wx + txy * wy)
                fy = m[j] * (-scalar * wy + txy * wx + tyy * wy)
                if kind[j] == FLUID:
                    accx += fx
                    accy += fy
                    continue
                # a ghost: its force on i is reacted by the wall line, midway to the parent's image
                px = 0.5 * (xi + x[j])
                py = 0.5 * (yi + y[j])
            else:
                continue
            accx += fx
            accy += fy
            bj = body[j]
            rfx = -m[i] * fx
            rfy = -m[i] * fy
            reaction[i, bj, 0] += rfx
            reaction[i, bj, 1] += rfy
            reaction[i, bj, 2] += (px - body_center[bj, 0]) * rfy - (py - body_center[bj, 1]) * rfx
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
