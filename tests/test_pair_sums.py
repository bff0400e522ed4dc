"""Pass 1 and pass 2 against the paper's sums written out with numpy over every pair of a disordered block: the
continuity equation (5), the strain rate (7), the XSPH sum (13) and the momentum equation (6) + (11) with the
artificial viscosity (12), each to round-off, with the cells scanned and over a skin's table; and pass 1's sums of
the modern scheme (density diffusion, particle concentration, the kernel gradient's moment), whose loop is compiled
apart; and the one walk that gives both passes' results from the strain rate it is handed."""
import numpy as np
import pytest
from helpers import disordered_block, kernel_constants, pass_one_sums

from parsph.formulas import kernel_dwdr, kernel_norm, kernel_w, tait_pressure
from parsph.interactions import CORRECTION_FULL, CORRECTION_NONE, one_pass, particle_factors, pass_two
from parsph.particles import FLUID, GHOST, WALL


def pairs_within_support(x, y, h):
    """Every ordered pair (i, j), j != i, closer than 2h, with x_i - x_j, y_i - y_j and the distance."""
    dx, dy = x[:, None] - x[None, :], y[:, None] - y[None, :]
    r = np.hypot(dx, dy)
    i, j = np.nonzero((r < 2 * h) & ~np.eye(len(x), dtype=bool))
    return i, j, dx[i, j], dy[i, j], r[i, j]


def paper_pass_one(x, y, vx, vy, rho, m, h):
    """drho, the strain rate S = G + G^T - 2/3 tr G I and the XSPH sum, G^ab = sum_j V_j (v_j - v_i)^b dW/dx_i^a."""
    n = len(x)
    i, j, dx, dy, r = pairs_within_support(x, y, h)
    norm = kernel_norm(h, 2)
    grad = np.array([kernel_dwdr(q, h, norm) for q in r]) / r * (m[j] / rho[j])
    wx, wy = grad * dx, grad * dy
    dvx, dvy = vx[j] - vx[i], vy[j] - vy[i]
    g = {name: np.bincount(i, weights=w, minlength=n)
         for name, w in (("xx", dvx * wx), ("xy", dvy * wx), ("yx", dvx * wy), ("yy", dvy * wy))}
    div = g["xx"] + g["yy"]
    smoothing = np.array([kernel_w(q, h, norm) for q in r]) * m[j] / (0.5 * (rho[i] + rho[j]))
    return {"drho": -rho * div, "sxx": 2 * g["xx"] - 2 / 3 * div, "syy": 2 * g["yy"] - 2 / 3 * div,
            "sxy": g["xy"] + g["yx"], "xsph_x": np.bincount(i, weights=smoothing * dvx, minlength=n),
            "xsph_y": np.bincount(i, weights=smoothing * dvy, minlength=n)}


def paper_pass_two(x, y, vx, vy, rho, m, p, strain, constants):
    """The acceleration -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) grad_i W_ij + sum_j m_j (tau_i/rho_i^2 +
    tau_j/rho_j^2) . grad_i W_ij + g, tau = mu S, Pi_ij Monaghan's (12) with the Tait sound speeds."""
    n, h = len(x), constants.h
    i, j, dx, dy, r = pairs_within_support(x, y, h)
    grad = np.array([kernel_dwdr(q, h, kernel_norm(h, 2)) for q in r]) / r
    wx, wy = grad * dx, grad * dy
    c = np.sqrt(constants.gamma * (p + constants.b_eos) / rho)
    approach = np.minimum((vx[i] - vx[j]) * dx + (vy[i] - vy[j]) * dy, 0.0)
    phi = h * approach / (r * r + 0.01 * h * h)
    viscosity = (-constants.alpha * 0.5 * (c[i] + c[j]) * phi + constants.beta * phi ** 2) / (0.5 * (rho[i] + rho[j]))
    push = p[i] / rho[i] ** 2 + p[j] / rho[j] ** 2 + viscosity
    tau = {name: constants.viscosity * s / rho ** 2 for name, s in strain.items()}
    txx, txy, tyy = (tau[k][i] + tau[k][j] for k in ("sxx", "sxy", "syy"))
    ax = np.bincount(i, weights=m[j] * (-push * wx + txx * wx + txy * wy), minlength=n)
    ay = np.bincount(i, weights=m[j] * (-push * wy + txy * wx + tyy * wy), minlength=n)
    return ax + constants.gx, ay + constants.gy


@pytest.mark.parametrize("skin", [0.0, 0.001])
@pytest.mark.parametrize("h_over_dx", [1.0, 1.3])
def test_pass_one_gives_the_papers_continuity_strain_rate_and_xsph_sums(h_over_dx, skin):
    x, y, vx, vy, rho, m, h = disordered_block(7, h_over_dx=h_over_dx)
    expected = paper_pass_one(x, y, vx, vy, rho, m, h)
    out = pass_one_sums(x, y, vx, vy, rho, m, h, skin=skin, shifting=False)
    for name, value in expected.items():
        scale = np.abs(value).max()
        assert scale > 0 and np.allclose(out[name], value, rtol=0.0, atol=1e-12 * scale), name


@pytest.mark.parametrize("skin", [0.0, 0.001])
def test_pass_two_gives_the_papers_momentum_equation_with_its_artificial_viscosity(skin):
    x, y, vx, vy, rho, m, h = disordered_block(9)
    # alpha and beta well above the paper's, so that the viscosity's share shows in the sums
    constants = kernel_constants(h, shifting=False, alpha=0.5, beta=0.3, viscosity=1e-3)
    p = tait_pressure(rho, constants.rho0, constants.b_eos, constants.gamma)
    out = pass_one_sums(x, y, vx, vy, rho, m, h, skin=skin, shifting=False)
    n = len(x)
    factors = [np.zeros(n) for _ in range(5)]
    particle_factors(constants, n, p, rho, out["sxx"], out["sxy"], out["syy"], *factors)
    ax, ay = np.zeros(n), np.zeros(n)
    pass_two(constants, n, x, y, vx, vy, rho, m, np.full(n, FLUID, np.int8), np.zeros(n, np.int16), out["candidates"],
             out["n_candidates"], *factors, out["correction_xx"], out["correction_xy"], out["correction_yy"],
             np.zeros((1, 2)), ax, ay, np.zeros((n, 1, 3)))
    strain = {name: out[name] for name in ("sxx", "sxy", "syy")}
    expected_x, expected_y = paper_pass_two(x, y, vx, vy, rho, m, p, strain, constants)
    scale = np.abs(np.concatenate([expected_x - constants.gx, expected_y - constants.gy])).max()
    assert scale > 100 * abs(constants.gy)
    assert np.allclose(ax, expected_x, rtol=0.0, atol=1e-11 * scale)
    assert np.allclose(ay, expected_y, rtol=0.0, atol=1e-11 * scale)
    # the viscosity is in it: without it the sums part by far more than the round-off
    plain_x, _ = paper_pass_two(x, y, vx, vy, rho, m, p, strain, constants._replace(alpha=0.0, beta=0.0))
    assert np.abs(plain_x - expected_x).max() > 1e-6 * scale


def modern_pass_one(x, y, rho, m, h, diffusion):
    """Pass 1's further sums: drho's diffusion diffusion * sum_j V_j (rho_i - rho_j) (dW/dr)_ij / r_ij, the
    concentration C = V_i W(0) + sum_j V_j W_ij, grad C = sum_j V_j grad_i W_ij, -grad C . grad rho with
    grad rho = sum_j V_j (rho_j - rho_i) grad_i W_ij, and L, the inverse of M = sum_j V_j (x_j - x_i) grad_i W_ij
    blended to the identity as det M falls from CORRECTION_FULL to CORRECTION_NONE."""
    n = len(x)
    i, j, dx, dy, r = pairs_within_support(x, y, h)
    norm = kernel_norm(h, 2)
    volume = m / rho
    f = np.array([kernel_dwdr(q, h, norm) for q in r]) / r * volume[j]
    wx, wy = f * dx, f * dy

    def summed(weights):
        return np.bincount(i, weights=weights, minlength=n)

    grad_c_x, grad_c_y = summed(wx), summed(wy)
    drho_x, drho_y = summed((rho[j] - rho[i]) * wx), summed((rho[j] - rho[i]) * wy)
    mxx, mxy, myy = summed(-dx * wx), summed(-dx * wy), summed(-dy * wy)
    det = mxx * myy - mxy * mxy
    blend = np.clip((det - CORRECTION_NONE) / (CORRECTION_FULL - CORRECTION_NONE), 0.0, 1.0)
    return {"laplacian_part": diffusion * summed((rho[i] - rho[j]) * f),
            "concentration": volume * kernel_w(0.0, h, norm) + summed(np.array([kernel_w(q, h, norm) for q in r])
                                                                      * volume[j]),
            "grad_c_x": grad_c_x, "grad_c_y": grad_c_y,
            "density_along_shift": -(grad_c_x * drho_x + grad_c_y * drho_y),
            "correction_xx": 1 - blend + blend * myy / det, "correction_xy": -blend * mxy / det,
            "correction_yy": 1 - blend + blend * mxx / det}


@pytest.mark.parametrize("skin", [0.0, 0.001])
def test_pass_one_gives_the_modern_schemes_diffusion_concentration_and_corrected_gradient(skin):
    x, y, vx, vy, rho, m, h = disordered_block(5)
    diffusion = 2 * 0.1 * h * 30.0
    expected = modern_pass_one(x, y, rho, m, h, diffusion)
    paper = paper_pass_one(x, y, vx, vy, rho, m, h)
    out = pass_one_sums(x, y, vx, vy, rho, m, h, diffusion=diffusion, renormalise=True, skin=skin)
    drho = paper["drho"] + expected.pop("laplacian_part")
    assert np.abs(drho - paper["drho"]).max() > 1e-3 * np.abs(drho).max()  # the diffusion shows in it
    assert np.allclose(out["drho"], drho, rtol=0.0, atol=1e-12 * np.abs(drho).max())
    for name, value in expected.items():
        scale = np.abs(value).max()
        assert scale > 0 and np.allclose(out[name], value, rtol=0.0, atol=1e-12 * scale), name
    # the block's inner water has det M near 1 and its rim is cut off: both ends of the blend are in it
    assert np.any(expected["correction_xy"] != 0.0) and np.any(out["correction_xx"] == 1.0)


@pytest.mark.parametrize("diffusion", [0.0, 0.3])
def test_one_pass_gives_both_passes_sums_and_accelerations_with_the_strain_rate_it_is_handed(diffusion):
    # water, ghosts and virtual particles mixed, over a skin's table: the fused loop, the ghosts' sums and the wall
    # forces; with density diffusion the loop compiled with the options read at run time
    x, y, vx, vy, rho, m, h = disordered_block(13)
    n = len(x)
    kind = np.random.default_rng(7).choice(np.array([FLUID, GHOST, WALL], np.int8), n, p=[0.8, 0.12, 0.08])
    body = np.zeros(n, np.int16)
    constants = kernel_constants(h, shifting=False, diffusion=diffusion, alpha=0.5, beta=0.3, viscosity=1e-3)
    p = tait_pressure(rho, constants.rho0, constants.b_eos, constants.gamma)
    two = pass_one_sums(x, y, vx, vy, rho, m, h, diffusion=diffusion, kind=kind, skin=0.001, shifting=False)
    # a strain rate of another state, as the previous evaluation would have left it
    previous = {name: 2.0 * two[name] + 1.0 for name in ("sxx", "sxy", "syy")}
    factors = [np.zeros(n) for _ in range(5)]
    particle_factors(constants, n, p, rho, previous["sxx"], previous["sxy"], previous["syy"], *factors)
    centre = np.array([[x.mean(), y.mean()]])
    expected = {"ax": np.zeros(n), "ay": np.zeros(n), "reaction": np.zeros((n, 1, 3))}
    pass_two(constants, n, x, y, vx, vy, rho, m, kind, body, two["candidates"], two["n_candidates"], *factors,
             two["correction_xx"], two["correction_xy"], two["correction_yy"], centre, expected["ax"], expected["ay"],
             expected["reaction"])
    out = {name: previous[name].copy() for name in previous}
    out.update({name: np.zeros(n) for name in ("drho", "xsph_x", "xsph_y", "grad_c_x", "grad_c_y", "concentration",
                                               "density_along_shift", "correction_xx", "correction_xy",
                                               "correction_yy", "ax", "ay")})
    out["reaction"], out["n_neigh"] = np.zeros((n, 1, 3)), np.zeros(n, np.int32)
    one_pass(constants, n, x, y, vx, vy, rho, m, m / rho, kind, body, two["candidates"], two["n_candidates"],
             *factors, out["drho"], out["sxx"], out["sxy"], out["syy"], out["xsph_x"], out["xsph_y"], out["grad_c_x"],
             out["grad_c_y"], out["concentration"], out["density_along_shift"], out["correction_xx"],
             out["correction_xy"], out["correction_yy"], out["n_neigh"], rho, centre, out["ax"], out["ay"],
             out["reaction"])
    water = kind == FLUID
    assert np.count_nonzero(expected["reaction"]) > 50  # ghosts and virtual particles pushed on the wall body
    for name, reference in (("drho", two), ("sxx", two), ("sxy", two), ("syy", two), ("xsph_x", two),
                            ("n_neigh", two), ("ax", expected), ("ay", expected), ("reaction", expected)):
        scale = np.abs(reference[name][water]).max()
        assert scale > 0.0, name
        assert np.allclose(out[name][water], reference[name][water], rtol=0.0, atol=1e-12 * scale), name
