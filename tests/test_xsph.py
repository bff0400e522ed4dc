"""The paper's XSPH (13) as a velocity smoothing: momentum kept, kinetic energy never raised, the eps rule."""
import json

import numpy as np
import pytest
from helpers import TANK, disordered_block, merged, pass_one_sums, tank_case

from parsph.config import CaseError, validate
from parsph.integrator import kick_and_smooth
from parsph.particles import FLUID
from parsph.solver import Simulation


def smooth_velocity(vx, vy, sx, sy, eps):
    """The velocity smoothing alone, in place: the step's last kick (integrator.kick_and_smooth) with no forces."""
    n, zero = len(vx), np.zeros(len(vx))
    kick_and_smooth(n, np.full(n, FLUID, np.int8), vx.copy(), vy.copy(), np.ones(n), zero, zero, zero, 0.5e-5, vx, vy,
                    np.ones(n), sx, sy, eps)


def xsph_sums(x, y, vx, vy, rho, m, h):
    """The XSPH sums of pass 1 for a set of water particles with no wall anywhere near."""
    out = pass_one_sums(x, y, vx, vy, rho, m, h)
    return out["xsph_x"], out["xsph_y"]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_velocity_smoothing_conserves_momentum_among_water(seed):
    x, y, vx, vy, rho, m, h = disordered_block(seed)
    sx, sy = xsph_sums(x, y, vx, vy, rho, m, h)
    before = np.array([np.sum(m * vx), np.sum(m * vy)])
    smooth_velocity(vx, vy, sx, sy, 0.010)
    after = np.array([np.sum(m * vx), np.sum(m * vy)])
    # the change in momentum is a sum of antisymmetric pair terms: round-off of the sum of |m v| only
    scale = np.sum(m * np.hypot(vx, vy))
    assert np.all(np.abs(after - before) < 1e-13 * scale)
    assert np.max(np.abs(sx)) > 0.1  # the smoothing did act


@pytest.mark.parametrize("eps", [0.003, 0.005, 0.010, 0.1, 0.25])
@pytest.mark.parametrize("h_over_dx", [1.0, 1.3])
def test_velocity_smoothing_never_raises_the_kinetic_energy(eps, h_over_dx):
    for seed in range(4):
        x, y, vx, vy, rho, m, h = disordered_block(seed, h_over_dx=h_over_dx)
        sx, sy = xsph_sums(x, y, vx, vy, rho, m, h)
        energy_before = 0.5 * np.sum(m * (vx * vx + vy * vy))
        smooth_velocity(vx, vy, sx, sy, eps)
        energy_after = 0.5 * np.sum(m * (vx * vx + vy * vy))
        # to first order the loss is eps/2 sum_ij m_i m_j W_ij / rho_ij |v_j - v_i|^2: about eps of the energy
        # of a white-noise field
        assert energy_after < energy_before * (1.0 - 0.1 * eps)


def test_a_uniform_flow_is_left_alone():
    x, y, _, _, rho, m, h = disordered_block(5)
    vx, vy = np.full(len(x), 1.5), np.full(len(x), -0.5)
    sx, sy = xsph_sums(x, y, vx, vy, rho, m, h)
    assert np.max(np.abs(sx)) == 0.0 and np.max(np.abs(sy)) == 0.0


PAPER = {"spacing": 0.0025, "xsph_eps": 0.010}


def test_the_scaled_rule_is_the_paper_eps_at_the_paper_spacing_and_step():
    case = tank_case(sph=PAPER, time={"dt": 1.0e-5})
    assert case.xsph_eps_applied(1.0e-5) == 0.010
    literal = tank_case(sph={**PAPER, "xsph_rule": "literal"}, time={"dt": 1.0e-5})
    assert literal.xsph_eps_applied(1.0e-5) == 0.010


def test_the_scaled_rule_keeps_eps_h2_over_dt():
    case = tank_case(sph={"spacing": 0.005, "xsph_eps": 0.010}, time={"dt": 2.0e-5})
    # (dt / dt_ref) (h_ref / h)^2 = 2 x 1/4
    assert case.xsph_eps_applied(2.0e-5) == pytest.approx(0.005, rel=1e-12)
    coarse = tank_case(sph={"spacing": 0.005, "h_over_dx": 2.0, "xsph_eps": 0.010})
    assert coarse.xsph_eps_applied(4.0e-5) == pytest.approx(0.010 * 4.0 / 16.0, rel=1e-12)
    monaghan = tank_case(sph={"spacing": 0.005, "xsph_eps": 0.5, "xsph": "position"})
    assert monaghan.xsph_eps_applied(4.0e-5) == 0.5


def test_literal_velocity_smoothing_with_an_adaptive_step_is_refused():
    with pytest.raises(CaseError, match=r"xsph_rule = 'literal' needs a fixed \[time\] dt"):
        validate(merged(TANK, sph={"xsph_rule": "literal"}))
    validate(merged(TANK, sph={"xsph_rule": "literal"}, time={"dt": 5.0e-5}))
    validate(merged(TANK, sph={"xsph_rule": "literal", "xsph": "position"}))


def test_a_smoothing_that_would_replace_the_flow_is_refused():
    with pytest.raises(CaseError, match=r"gives 0.3 per step at dt = 0.0001 s"):
        validate(merged(TANK, sph={"xsph_rule": "literal", "xsph_eps": 0.3, "spacing": 0.01}, time={"dt": 1e-4}))


def test_run_json_records_the_rule_and_the_eps_applied(tmp_path):
    from mpi4py import MPI

    from parsph.outputs import RunRecord
    case = tank_case(sph={"spacing": 0.01}, time={"end_time": 0.002, "dt": 4.0e-5})
    record = RunRecord(tmp_path)
    sim = Simulation(case, MPI.COMM_WORLD, [record])
    sim.run()
    xsph = json.loads((tmp_path / "run.json").read_text())["xsph"]
    expected = 0.010 * 4.0 * (0.25 / 1.0) ** 2
    assert xsph["form"] == "velocity" and xsph["rule"] == "scaled"
    assert xsph["eps_applied_per_step"] == pytest.approx([expected, expected], rel=1e-12)
    assert xsph["eps_h2_over_dt"] == pytest.approx(0.010 * 0.0025 ** 2 / 1.0e-5)
    assert xsph["kinematic_viscosity_m2_per_s"] == pytest.approx(9.885e-4, rel=1e-3)


def test_the_velocity_smoothing_damps_a_still_tank_s_motion_more_than_monaghan_s_form():
    from mpi4py import MPI
    energies = {}
    for form in ("velocity", "position"):
        case = tank_case(sph={"spacing": 0.005, "xsph": form, "xsph_rule": "literal", "xsph_eps": 0.05,
                              "initial_pressure": "uniform"}, time={"end_time": 0.05, "dt": 5.0e-5})
        sim = Simulation(case, MPI.COMM_WORLD)
        sim.run()
        energies[form] = sim.probes.global_diagnostics()["kinetic_energy"]
    # water released at uniform density sloshes; smoothing its velocity each step takes energy out
    assert energies["velocity"] < 0.9 * energies["position"]


def test_the_smoothing_sum_is_0_158_h2_times_the_laplacian():
    from parsph.outputs import XSPH_VISCOSITY_FACTOR
    dx, h = 0.005, 0.0075
    ix, iy = np.meshgrid(np.arange(30), np.arange(30))
    x, y = ix.ravel() * dx, iy.ravel() * dx
    n = len(x)
    vx, vy = (x - 0.07) ** 2 + 3.0 * (y - 0.07) ** 2, np.zeros(n)  # laplacian of vx: 8
    sx, _ = xsph_sums(x, y, vx, vy, np.full(n, 1000.0), np.full(n, 1000.0 * dx * dx), h)
    centre = np.flatnonzero((np.abs(x - 0.07) < 1e-9) & (np.abs(y - 0.07) < 1e-9))
    assert sx[centre][0] / (8.0 * h * h) == pytest.approx(XSPH_VISCOSITY_FACTOR, rel=0.03)
