"""Each scalar formula of SPEC.md against its definition: kernel, EOS, artificial viscosity, wall force."""
import math

import numba
import numpy as np
import pytest

from parsph.formulas import (artificial_viscosity, kernel_dwdr, kernel_norm, kernel_w, reciprocals, sound_speed,
                             tait_coefficient, tait_density, tait_pressure, viscosity_distance2, wall_repulsion)


@numba.njit
def lattice_sums(h, dx, dim):
    """Sum of W dV and of grad W dV over a lattice around the origin (offset so no point sits on it)."""
    norm = kernel_norm(h, dim)
    n = int(2 * h / dx) + 2
    total = 0.0
    grad = np.zeros(3)
    offset = 0.37 * dx
    ny = n if dim >= 2 else 0
    nz = n if dim == 3 else 0
    for i in range(-n, n + 1):
        for j in range(-ny, ny + 1):
            for k in range(-nz, nz + 1):
                x = i * dx + offset
                y = j * dx + offset if dim >= 2 else 0.0
                z = k * dx + offset if dim == 3 else 0.0
                r = math.sqrt(x * x + y * y + z * z)
                total += kernel_w(r, h, norm) * dx ** dim
                if r > 0:
                    f = kernel_dwdr(r, h, norm) / r * dx ** dim
                    grad[0] += f * x
                    grad[1] += f * y
                    grad[2] += f * z
    return total, grad


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_integrates_to_one_and_its_gradient_to_zero(dim):
    h = 0.01
    total, grad = lattice_sums(h, h / 20, dim)
    assert total == pytest.approx(1.0, abs=2e-3)
    # a lattice shifted off the origin is not symmetric, so the gradient sum vanishes only to O(dx/h)
    assert np.max(np.abs(grad)) * h < 5e-3


def test_kernel_norm_2d_is_15_over_7_pi_h2():
    h = 0.0025
    assert kernel_norm(h, 2) == pytest.approx(15 / (7 * math.pi * h * h))
    assert kernel_w(0.0, h, kernel_norm(h, 2)) == pytest.approx(15 / (7 * math.pi * h * h) * 2 / 3)


def test_kernel_derivative_matches_finite_difference_and_support_is_2h():
    h = 0.003
    norm = kernel_norm(h, 2)
    for r in np.linspace(0.05 * h, 1.95 * h, 23):
        step = 1e-7 * h
        fd = (kernel_w(r + step, h, norm) - kernel_w(r - step, h, norm)) / (2 * step)
        assert kernel_dwdr(r, h, norm) == pytest.approx(fd, rel=1e-5, abs=1e-6 * norm / h)
    assert kernel_w(2.0 * h, h, norm) == 0.0 and kernel_dwdr(2.0 * h, h, norm) == 0.0
    assert kernel_w(2.5 * h, h, norm) == 0.0


def test_tait_eos_zero_at_rho0_and_sound_speed_is_ten_times_sqrt_2gh():
    rho0, g, height, gamma = 1000.0, 9.81, 0.30, 7.0
    b = tait_coefficient(rho0, g, height, gamma)
    assert b == pytest.approx(200 * rho0 * g * height / gamma)
    assert tait_pressure(rho0, rho0, b, gamma) == 0.0
    c0 = sound_speed(0.0, rho0, b, gamma)
    assert c0 == pytest.approx(math.sqrt(200 * g * height)) and c0 == pytest.approx(24.26, abs=0.01)
    assert c0 == pytest.approx(10 * math.sqrt(2 * g * height))
    p = tait_pressure(1010.0, rho0, b, gamma)
    assert p == pytest.approx(b * (1.01 ** 7 - 1))
    assert tait_density(p, rho0, b, gamma) == pytest.approx(1010.0)
    dp_drho = (tait_pressure(1010.0 + 1e-3, rho0, b, gamma) - tait_pressure(1010.0 - 1e-3, rho0, b, gamma)) / 2e-3
    assert sound_speed(p, 1010.0, b, gamma) == pytest.approx(math.sqrt(dp_drho), rel=1e-9)
    # another whole gamma takes the squarings' loop, one that is not whole the power itself
    assert tait_pressure(1010.0, rho0, b, 6.0) == pytest.approx(b * (1.01 ** 6 - 1), rel=1e-13)
    assert tait_pressure(1010.0, rho0, b, 7.5) == pytest.approx(b * (1.01 ** 7.5 - 1), rel=1e-13)
    assert tait_pressure(1010.0, rho0, b, 1.4) == pytest.approx(b * (1.01 ** 1.4 - 1), rel=1e-13)


def test_artificial_viscosity_repels_approaching_pairs_only():
    h, c, rho = 0.0025, 24.0, 1000.0
    r2 = (0.8 * h) ** 2
    inverse_distance2 = 1.0 / viscosity_distance2(r2, h)
    assert inverse_distance2 == pytest.approx(1.0 / (r2 + 0.01 * h * h), rel=1e-15)
    approaching = artificial_viscosity(-0.5 * 0.8 * h, inverse_distance2, h, c, 1.0 / rho, 0.01, 0.0)
    receding = artificial_viscosity(+0.5 * 0.8 * h, inverse_distance2, h, c, 1.0 / rho, 0.01, 0.0)
    assert approaching > 0.0 and receding == 0.0
    phi = h * (-0.5 * 0.8 * h) / (r2 + 0.01 * h * h)
    assert approaching == pytest.approx(-0.01 * c * phi / rho)
    assert artificial_viscosity(-0.4 * h, inverse_distance2, h, c, 1.0 / rho, 0.0, 1.0) == pytest.approx(
        (h * -0.4 * h / (r2 + 0.01 * h * h)) ** 2 / rho)


@pytest.mark.parametrize("a, b, c", [(2.5e-3, 6.3e-6, 1000.0), (2.5e-12, 6.25e-8, 2050.0), (1.0, 3.0, 1.0)])
def test_three_reciprocals_from_one_division_match_three_divisions(a, b, c):
    # the extremes of pass 2's pair: a separation of TINY_SEPARATION h beside a typical one at h = 2.5 mm
    assert reciprocals(a, b, c) == pytest.approx((1.0 / a, 1.0 / b, 1.0 / c), rel=1e-15)


def test_wall_repulsion_acts_only_inside_r0_and_pushes_away():
    r0, strength = 0.0025, 5 * 9.81 * 0.3
    assert wall_repulsion(1.01 * r0, r0, strength, 12, 4) == 0.0
    assert wall_repulsion(r0, r0, strength, 12, 4) == 0.0  # (r0/r)^12 - (r0/r)^4 vanishes at r0
    for q in (0.5, 0.8, 0.99):
        r = q * r0
        factor = wall_repulsion(r, r0, strength, 12, 4)
        assert factor == pytest.approx(strength * ((1 / q) ** 12 - (1 / q) ** 4) / r ** 2)
        # the force is factor * x_ij with x_ij from the virtual particle to the water: away from the wall
        assert factor > 0.0
