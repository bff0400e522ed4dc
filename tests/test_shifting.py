"""Particle shifting: the concentration gradient and divergence of position of pass 1, and the shift they give."""
import numpy as np
import pytest
from helpers import pass_one_sums

from parsph.integrator import shift
from parsph.particles import FLUID

DX = 0.01
SURFACE = 1.5  # the default [sph] shifting_surface


def lattice(side=20):
    ix, iy = np.meshgrid(np.arange(side), np.arange(side))
    return ix.ravel() * DX, iy.ravel() * DX


def sums(x, y, h_over_dx=1.0):
    n = len(x)
    return pass_one_sums(x, y, np.zeros(n), np.zeros(n), np.full(n, 1000.0), np.full(n, 1000.0 * DX * DX),
                         h_over_dx * DX)


def shifted(x, y, out, length, limit=0.1 * DX):
    x, y = x.copy(), y.copy()
    shift(len(x), np.full(len(x), FLUID, np.int8), x, y, out["grad_c_x"], out["grad_c_y"], out["div_r"], length,
          limit, SURFACE)
    return x, y


def test_a_lattice_has_no_concentration_gradient_inside_and_its_free_surface_is_recognised():
    # at h = dx (the paper's) only the outermost row lacks neighbours; at h = 1.3 dx the second row has a gradient
    # too and is shifted outward (a limit stated with the [sph] shifting key)
    x, y = lattice()
    out = sums(x, y)
    div_r = out["div_r"].reshape(20, 20)
    # the divergence of position of a 2-D lattice is the dimension, 2, to the kernel's discretisation error
    assert div_r[10, 10] == pytest.approx(2.0, abs=0.03)
    assert div_r[19, 10] < SURFACE < div_r[17, 10] and div_r[19, 19] < SURFACE
    interior = (div_r >= SURFACE).ravel()
    assert np.abs(out["grad_c_x"][interior]).max() * DX < 1e-12 and np.abs(out["grad_c_y"][interior]).max() * DX < 1e-12
    moved_x, moved_y = shifted(x, y, out, length=1e-3 * DX * DX)
    assert np.array_equal(moved_x, x) or np.abs(moved_x - x).max() < 1e-15
    assert np.abs(moved_y - y).max() < 1e-15  # the surface row, pulled inward by its gradient, stays put


def test_a_particle_pushed_towards_its_neighbour_is_shifted_back_and_no_further_than_the_limit():
    x, y = lattice()
    i = 10 * 20 + 10
    x[i] += 0.3 * DX  # towards its right-hand neighbour, into the clump that pairing would make
    out = sums(x, y)
    moved_x, moved_y = shifted(x, y, out, length=0.01 * DX * DX)
    assert moved_x[i] < x[i] and moved_x[i] > x[i] - 0.3 * DX and abs(moved_y[i] - y[i]) < 1e-15
    assert moved_x[i + 1] > x[i + 1]  # the neighbour it crowded moves away too
    capped_x, _ = shifted(x, y, out, length=10.0 * DX * DX, limit=0.05 * DX)
    assert x[i] - capped_x[i] == pytest.approx(0.05 * DX, rel=1e-12)
