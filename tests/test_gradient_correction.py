"""The renormalised kernel gradient: pass 1's correction inverts the gradient's first moment, pass 2 then gets a
linear pressure field's gradient exact on any lattice, and a still tank's pressure meets the weight above it."""
import numpy as np
import pytest
from helpers import kernel_constants, mean_pressure_over_weight_above, pass_one_sums

from parsph.formulas import kernel_dwdr, kernel_norm
from parsph.interactions import CORRECTION_FULL, CORRECTION_NONE, particle_factors, pass_two
from parsph.particles import FLUID

DX = 0.01
RHO = 1000.0


def square_lattice(side=16):
    ix, iy = np.meshgrid(np.arange(side), np.arange(side))
    return ix.ravel() * DX, iy.ravel() * DX


def hexagonal_lattice(side=16):
    """Rows offset by half a spacing, each particle's area still DX^2."""
    pitch = DX * np.sqrt(2.0 / np.sqrt(3.0))
    ix, iy = np.meshgrid(np.arange(side), np.arange(side))
    return (ix + 0.5 * (iy % 2)).ravel() * pitch, iy.ravel() * pitch * np.sqrt(3.0) / 2.0


def interior(x, y, margin=3 * DX):
    return ((x > x.min() + margin) & (x < x.max() - margin) & (y > y.min() + margin) & (y < y.max() - margin))


def pressure_accelerations(x, y, p, renormalise, rho=None):
    """Pass 2's acceleration of still water (at uniform density unless given) under the pressures p, less gravity."""
    n = len(x)
    rho = np.full(n, RHO) if rho is None else rho
    m, still = np.full(n, RHO * DX * DX), np.zeros(n)
    out = pass_one_sums(x, y, still, still, rho, m, DX, renormalise=renormalise)
    constants = kernel_constants(DX, renormalise=renormalise)
    factors = [np.zeros(n) for _ in range(5)]
    particle_factors(constants, n, p, rho, out["sxx"], out["sxy"], out["syy"], *factors)
    ax, ay = np.zeros(n), np.zeros(n)
    pass_two(constants, n, x, y, still, still, rho, m, np.full(n, FLUID, np.int8), np.zeros(n, np.int16),
             out["candidates"], out["n_candidates"], *factors, out["correction_xx"], out["correction_xy"],
             out["correction_yy"], np.zeros((1, 2)), ax, ay, np.zeros((n, 1, 3)))
    return ax - constants.gx, ay - constants.gy


# the moment's lattice sums at h = dx for the cubic spline (summed to 5 spacings, a scratch script of session 11):
# 1.0131 on a square lattice, 0.9783 on a hexagonal one; a linear pressure's gradient reads that much off without
# the fix
SQUARE_MOMENT = 1.0131
HEXAGONAL_MOMENT = 0.9783


@pytest.mark.parametrize("lattice, moment", [(square_lattice, SQUARE_MOMENT), (hexagonal_lattice, HEXAGONAL_MOMENT)])
def test_a_linear_pressure_field_gets_its_exact_gradient_on_either_lattice(lattice, moment):
    x, y = lattice()
    gradient = np.array([300.0, -2000.0])  # Pa/m
    p = 5000.0 + gradient[0] * x + gradient[1] * y
    inside = interior(x, y)
    exact = -gradient / RHO
    plain = pressure_accelerations(x, y, p, renormalise=False)
    fixed = pressure_accelerations(x, y, p, renormalise=True)
    for axis in range(2):
        assert plain[axis][inside] / exact[axis] == pytest.approx(moment, abs=2e-4)
        assert fixed[axis][inside] == pytest.approx(exact[axis], rel=1e-9)


def test_the_correction_inverts_the_moment_of_a_disordered_block_and_leaves_a_free_surface_alone():
    rng = np.random.default_rng(4)
    x, y = square_lattice(20)
    x, y = x + rng.uniform(-0.15, 0.15, x.size) * DX, y + rng.uniform(-0.15, 0.15, y.size) * DX
    n = len(x)
    rho = RHO * (1.0 + rng.uniform(-0.01, 0.01, n))
    m = RHO * DX * DX * np.ones(n)
    out = pass_one_sums(x, y, np.zeros(n), np.zeros(n), rho, m, DX, renormalise=True)
    # the moment summed here directly, over every pair
    dx, dy = x[:, None] - x[None, :], y[:, None] - y[None, :]
    r = np.hypot(dx, dy)
    np.fill_diagonal(r, 1.0)
    f = np.vectorize(kernel_dwdr)(r, DX, kernel_norm(DX, 2)) / r * (m / rho)[None, :]
    moment = np.stack([np.stack([-(f * dx * dx).sum(1), -(f * dx * dy).sum(1)], -1),
                       np.stack([-(f * dy * dx).sum(1), -(f * dy * dy).sum(1)], -1)], -2)
    correction = np.stack([np.stack([out["correction_xx"], out["correction_xy"]], -1),
                           np.stack([out["correction_xy"], out["correction_yy"]], -1)], -2)
    det = np.linalg.det(moment)
    inverse = np.linalg.inv(moment)
    full, none = det >= CORRECTION_FULL, det <= CORRECTION_NONE
    inside = interior(x, y)
    assert np.count_nonzero(full & inside) > 0.9 * np.count_nonzero(inside)
    assert np.abs(correction[full] @ moment[full] - np.eye(2)).max() < 1e-9
    assert np.abs(moment[full & inside] - np.eye(2)).max() > 0.02  # the disorder's error, which the correction removes
    # between, blended linearly in det M
    weight = ((det - CORRECTION_NONE) / (CORRECTION_FULL - CORRECTION_NONE))[:, None, None]
    between = ~full & ~none
    blend = (1.0 - weight) * np.eye(2) + weight * inverse
    assert np.count_nonzero(between) > 0 and np.abs(correction[between] - blend[between]).max() < 1e-9
    # the top row's kernel is cut off by the air (det M about 1/2): never corrected in full, mostly left as it was
    top = (y > y.max() - 0.5 * DX) & (x > x.min() + 3 * DX) & (x < x.max() - 3 * DX)
    assert not np.any(full[top]) and np.count_nonzero(none[top]) >= 0.8 * np.count_nonzero(top)
    assert np.all(correction[none] == np.eye(2))


def test_the_corrected_pair_forces_stay_opposite_so_the_waters_momentum_is_kept():
    rng = np.random.default_rng(5)
    x, y = square_lattice(20)
    x, y = x + rng.uniform(-0.15, 0.15, x.size) * DX, y + rng.uniform(-0.15, 0.15, y.size) * DX
    rho = RHO * (1.0 + rng.uniform(-0.01, 0.01, x.size))
    p = rng.uniform(0.0, 2000.0, x.size)
    ax, ay = pressure_accelerations(x, y, p, renormalise=True, rho=rho)
    mass = RHO * DX * DX
    # the particles' accelerations differ from the uncorrected ones, yet their momentum rates still sum to nought
    plain_ax, _ = pressure_accelerations(x, y, p, renormalise=False, rho=rho)
    assert np.abs(ax - plain_ax).max() > 0.05 * np.abs(plain_ax).max()
    assert abs(np.sum(mass * ax)) < 1e-12 * np.sum(mass * np.abs(ax))
    assert abs(np.sum(mass * ay)) < 1e-12 * np.sum(mass * np.abs(ay))


def test_a_still_tank_with_the_renormalised_gradient_carries_the_weight_of_the_water_above(comm):
    # measured at 5 mm, mid-depth / near the bed: with the correction +0.02 % / +0.04 % (session 12, shifting at c0:
    # -0.02 % / -0.10 %); without it (session 12) -1.36 % / -1.43 %, the square lattice's moment (1.0131 at h = dx,
    # so 1 / M - 1 = -1.29 %) read as it is
    fixed = mean_pressure_over_weight_above(comm, gradient_correction="renormalised")
    plain = mean_pressure_over_weight_above(comm, gradient_correction="none")
    assert np.all(np.abs(fixed) < 0.003)
    assert plain == pytest.approx(np.full(2, 1.0 / SQUARE_MOMENT - 1.0), abs=0.003)


def test_a_still_tank_whose_particle_volumes_tile_the_water_is_hydrostatic_in_the_mean(comm):
    """Without shifting, which rearranges the start: with mass rho dx^2 the column carries its weight to the acoustic
    noise; with rho0 dx^2 the volumes m / rho shrink with depth as the hydrostatic density grows, and the pressure
    reads high by about g (H - y) / c0^2, the artificial compressibility."""
    # measured at 5 mm: +0.015 % / +0.04 % (mid-depth / near the bed, standard deviations 0.11 % / 0.09 %) with mass
    # rho dx^2; +0.27 % / +0.49 % with rho0 dx^2, where g (H - y) / c0^2 = (H - y) / 200 H is 0.25 % / 0.45 %
    tiled = mean_pressure_over_weight_above(comm, shifting="none", particle_mass="initial_density")
    uniform = mean_pressure_over_weight_above(comm, shifting="none", particle_mass="rho0")
    compressibility = (1.0 - np.array([0.5, 0.1])) / 200.0
    assert np.all(np.abs(tiled) < 0.001)
    assert uniform == pytest.approx(compressibility, abs=0.001)
