"""Scalar SPH formulas of the paper (kernel, EOS, artificial viscosity, wall repulsion), each defined once."""
import math

import numba

inline = numba.njit(inline="always", fastmath=True, cache=True)

# the space the kernels work in, and the cubic spline's support in smoothing lengths (W = 0 from 2h on): every
# neighbour reach, halo depth and grid cell of the solver is derived from these two
DIMENSION = 2
SUPPORT = 2.0


@inline
def kernel_norm(h, dim):
    """Cubic-spline normalisation a_d: 1/h (1-D), 15/(7 pi h^2) (2-D), 3/(2 pi h^3) (3-D), eq. (4) corrected."""
    if dim == 1:
        return 1.0 / h
    if dim == 2:
        return 15.0 / (7.0 * math.pi * h * h)
    return 3.0 / (2.0 * math.pi * h * h * h)


@inline
def kernel_w(r, h, norm):
    """Cubic spline W(r, h) of Monaghan & Lattanzio, eq. (3); support 2h; `norm` is kernel_norm(h, dim).

    Written as (norm / 6) [(2 - q)+^3 - 4 (1 - q)+^3]: both pieces and the zero beyond 2h in one expression
    without a branch (max() compiles to a select).
    """
    q = r / h
    s = max(2.0 - q, 0.0)
    t = max(1.0 - q, 0.0)
    return norm / 6.0 * (s * s * s - 4.0 * t * t * t)


@inline
def kernel_dwdr(r, h, norm):
    """Radial derivative dW/dr of the cubic spline (negative inside the support, 0 at r = 0 and beyond 2h),
    branch-free like kernel_w: (norm / h) [2 (1 - q)+^2 - (2 - q)+^2 / 2]."""
    q = r / h
    s = max(2.0 - q, 0.0)
    t = max(1.0 - q, 0.0)
    return norm / h * (2.0 * t * t - 0.5 * s * s)


@inline
def tait_pressure(rho, rho0, b, gamma):
    """Tait equation of state p = B ((rho/rho0)^gamma - 1), eq. (9).

    A whole gamma is raised by multiplications: pow() took the equation of state 4-5 times as long (1.7-2.7 against
    0.35-0.65 ms for condition I's particles on one core). The paper's 7 is written out, in the order of the
    squarings that a whole power takes: the loop of those squarings kept the compiler from working four particles
    at once (134 against 45 us for 50 000 particles).
    """
    ratio = rho / rho0
    if gamma == 7.0:
        square = ratio * ratio
        power = (ratio * square) * (square * square)
    else:
        power = ratio ** int(gamma) if gamma == math.floor(gamma) else ratio ** gamma
    return b * (power - 1.0)


@inline
def sound_speed(p, rho, b, gamma):
    """Local sound speed c = sqrt(dp/drho) of the Tait equation at pressure p and density rho.

    dp/drho = (b gamma / rho0) (rho / rho0)^(gamma - 1) = gamma (p + b) / rho: the same value without a power,
    which cost pass 2 a tenth of its time when taken per particle.
    """
    return math.sqrt(gamma * (p + b) / rho)


@inline
def reciprocals(a, b, c):
    """1/a, 1/b and 1/c from one division. A division costs a pair loop more than the multiplications that replace
    it: pass 1 took 0.83-0.88 of its time with one division a pair instead of two, pass 2 0.95 with one instead of
    three (docs/performance.md, session 20)."""
    inverse = 1.0 / (a * b * c)
    return inverse * b * c, inverse * a * c, inverse * a * b


@inline
def viscosity_distance2(r2, h):
    """The softened squared distance r^2 + eta^2 of eq. (12), eta^2 = 0.01 h^2."""
    return r2 + 0.01 * h * h


@inline
def artificial_viscosity(vdotx, inverse_distance2, h, c_mean, inverse_rho_mean, alpha, beta):
    """Monaghan's Pi_ij, eq. (12), from 1 / viscosity_distance2 and 1 / rho_ij: positive for approaching pairs
    (vdotx < 0), so it repels them; else 0."""
    # min() rather than a branch: whether a pair approaches is a coin toss the processor mispredicts
    phi = h * min(vdotx, 0.0) * inverse_distance2
    return (-alpha * c_mean * phi + beta * phi * phi) * inverse_rho_mean


@inline
def wall_repulsion(r, r0, strength, n1, n2):
    """Magnitude factor of the virtual-particle force, eqs. (15)-(16): f = factor * x_ij (r <= r0, else 0).

    The force per unit mass is D [(r0/r)^n1 - (r0/r)^n2] x_ij / r^2, directed from the virtual particle
    to the water particle; the returned factor is D [(r0/r)^n1 - (r0/r)^n2] / r^2.
    """
    if r > r0 or r <= 0.0:
        return 0.0
    ratio = r0 / r
    return strength * (ratio ** n1 - ratio ** n2) / (r * r)


def tait_coefficient(rho0, gravity, height, gamma):
    """B = 200 rho0 g H / gamma, eq. (10) corrected, so that c0 = sqrt(200 g H)."""
    return 200.0 * rho0 * gravity * height / gamma


@inline
def tait_density(pressure, rho0, b, gamma):
    """Inverse of the Tait equation: the density that carries `pressure` (a number or an array)."""
    return rho0 * (1.0 + pressure / b) ** (1.0 / gamma)
