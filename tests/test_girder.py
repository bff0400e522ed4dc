"""The girder case: buoyancy of a girder in still water, the lifting gate, and the bore's load history."""
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import small_flume, tank_case

from parsph import checkpoint
from parsph.particles import WALL
from parsph.solver import Simulation

pytestmark = pytest.mark.slow
G = 9.81


def settled_girder_force(comm, water_height, layout):
    """Mean (Fx, Fy) on a 0.10 x 0.03 m girder, underside 0.05 m up, over 0.4-0.6 s in a closed tank."""
    case = tank_case(geometry={"length": 0.3, "wall_height": 0.2, "water_length": 0.3, "water_height": water_height,
                               "girder": True, "girder_x": 0.1, "girder_width": 0.1, "girder_depth": 0.03,
                               "girder_bottom": 0.05},
                     sph={"spacing": 0.005, "wall_layout": layout}, time={"end_time": 0.6})
    sim = Simulation(case, comm)
    girder = sim.walls.bodies.index("girder")
    samples = []
    while sim.time < 0.6:
        sim.step(sim.next_dt())
        if sim.time > 0.4:
            samples.append(sim.probes.body_forces()[girder])
    return np.mean(samples, axis=0), sim


@pytest.mark.parametrize("water_height, submerged", [(0.15, 0.03), (0.065, 0.015)])
def test_still_water_lift_is_the_buoyancy_of_the_submerged_part(comm, water_height, submerged):
    # the surface-fitted layout fills the water to the nominal surfaces (README, Validation, for the paper's)
    (fx, fy, _), sim = settled_girder_force(comm, water_height, "surface_fitted")
    buoyancy = sim.rho0 * G * 0.10 * submerged
    assert fy == pytest.approx(buoyancy, rel=0.05)
    assert abs(fx) < 0.02 * buoyancy


def test_the_load_sums_the_rows_next_to_a_wall_alone_whatever_the_other_rows_hold(comm, tmp_path):
    # the walk writes a row's reaction only when it has ghost or virtual candidates; a row that has moved away from
    # the walls keeps an old share, which must not count
    case = tank_case(geometry={"length": 0.3, "wall_height": 0.2, "water_length": 0.3, "water_height": 0.1,
                               "girder": True, "girder_x": 0.1, "girder_width": 0.1, "girder_depth": 0.03,
                               "girder_bottom": 0.05}, sph={"spacing": 0.01}, time={"end_time": 0.1})
    sim = Simulation(case, comm)
    for _ in range(5):
        sim.step(sim.next_dt())
    loads = sim.probes.body_forces()
    E, n = sim.evaluation, sim.particles.n_owned
    away = E.n_candidates[:n, 1] == 0
    assert 0 < np.count_nonzero(away) < n and np.all(np.isfinite(loads)) and np.any(loads != 0.0)
    E.reaction[:n][away] = np.nan
    assert np.array_equal(sim.probes.body_forces(), loads)
    # continued from a checkpoint, the list is restored before any walk: no load yet, and the next walk's as before
    path = tmp_path / "checkpoint.h5"
    checkpoint.save(path, sim, "gather", {})
    resumed = Simulation(case, comm, (), path)
    assert np.array_equal(resumed.probes.body_forces(), np.zeros_like(loads))
    sim.step(sim.next_dt())
    resumed.step(resumed.next_dt())
    assert np.array_equal(resumed.probes.body_forces(), sim.probes.body_forces())


def test_gate_rises_at_its_speed_and_its_particles_leave_above_the_removal_height(comm):
    case = small_flume(sph={"spacing": 0.01}, time={"end_time": 0.12}, parallel={"check_interval": 1})
    sim = Simulation(case, comm)
    gate = sim.walls.bodies.index("gate")
    P = sim.particles
    on_gate = (P.owned("kind") == WALL) & (P.owned("body") == gate)
    assert np.allclose(P.owned("x")[on_gate], 0.0) and np.allclose(P.owned("vy")[on_gate], 1.0)
    top = P.owned("y")[on_gate].max()
    sim.run()
    on_gate = (P.owned("kind") == WALL) & (P.owned("body") == gate)
    y = P.owned("y")[on_gate]
    assert 0.3 - 0.01 < y.max() < 0.3 + 1e-3  # removed at the start of the step after it passed 0.3 m
    assert y.min() == pytest.approx(1.0 * sim.time, abs=1e-9)  # rose at 1 m/s
    assert np.count_nonzero(on_gate) < int(round(top / 0.01)) + 1
    assert sim.probes.global_diagnostics()["front_x"] > 0.0  # water has passed under the gate


@pytest.fixture(scope="module")
def bore_run(bore_run_dir):
    forces = np.genfromtxt(bore_run_dir / "forces.csv", delimiter=",", names=True)
    diagnostics = np.genfromtxt(bore_run_dir / "diagnostics.csv", delimiter=",", names=True)
    return forces, diagnostics, bore_run_dir


def test_forces_csv_has_the_load_cell_rate_and_the_papers_columns(bore_run):
    forces, *_ = bore_run
    names = forces.dtype.names
    assert names[:6] == ("t_s", "Fx_Nm", "Fy_Nm", "Mz_N_mm", "Fx_N_N", "Fy_N_N")
    assert np.allclose(np.diff(forces["t_s"]), 0.001, atol=1e-9)
    assert np.allclose(forces["Fx_N_N"], 0.1 * forces["Fx_Nm"], rtol=1e-6, atol=1e-9)
    window = forces["Fx_Nm"][-100:]
    assert forces["Fx_avg_Nm"][-1] == pytest.approx(window.mean(), rel=1e-6, abs=1e-9)


def test_drag_peaks_when_the_bore_arrives(bore_run):
    forces, diagnostics, run_dir = bore_run
    arrival = diagnostics["t"][np.argmax(diagnostics["front_x"] >= 0.4)]
    assert 0.1 < arrival < 0.6
    t, fx = forces["t_s"], forces["Fx_Nm"]
    # no load before any water is within reach of the wave gauge 0.1 m upstream (stray drops run ahead of
    # the front and may strike the girder before it)
    gauges = np.genfromtxt(run_dir / "gauges.csv", delimiter=",", names=True)
    first_water_upstream = gauges["t_s"][np.argmax(np.isfinite(gauges["eta_wg_m"]))]
    assert 0.1 < first_water_upstream < arrival
    assert np.all(np.abs(fx[t < first_water_upstream]) < 1e-9)
    after = (t > arrival) & (t < arrival + 0.15)
    assert fx[after].max() > 5.0  # N/m: the bore's front on a 3 cm face, rho u^2 d ~ 1000 * 1.5^2 * 0.03 = 67
    assert np.mean(fx[after]) > 0.0  # pushed downstream
    # the pressure-integrated estimate sees the water before contact (README, Known limitations)
    assert np.all(np.isfinite(forces["Fx_p_Nm"])) and np.max(np.abs(forces["Fx_p_Nm"][after])) > 0.0


def test_force_plot_is_drawn_from_the_runs_files(bore_run, tmp_path):
    import matplotlib.image
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "postprocessing"))
    import plot_forces
    run_dir = bore_run[2]
    out = plot_forces.plot([run_dir], tmp_path / "forces.png")
    pixels = matplotlib.image.imread(out)
    assert pixels.shape[0] > 100 and pixels.reshape(-1, pixels.shape[-1]).std(axis=0).max() > 0.05


def test_bore_reaches_the_wave_gauge_with_the_surge_front_and_c_d_follows_from_the_files(bore_run):
    forces, diagnostics, run_dir = bore_run
    drag = json.loads((run_dir / "run.json").read_text())["gauges"]["drag"]
    gauges = np.genfromtxt(run_dir / "gauges.csv", delimiter=",", names=True)
    t, eta, u = gauges["t_s"], gauges["eta_wg_m"], gauges["u_vm_ms"]
    front_at_gauge = diagnostics["t"][np.argmax(diagnostics["front_x"] >= 0.3)]
    # both count water at the gauge's x: the front as particles with 4 neighbours or more, the gauge as
    # a spacing (5 mm) of water-equivalent depth, which stray particles ahead of the front may already
    # hold. Where the spray runs is chaotic: two runs of this case that differed only by round-off (1e-15 m
    # in x after 400 steps) put the gauge 18 ms and 35 ms ahead of the front's 5 ms diagnostics rows; 50 ms
    # is 10 cm of bore travel
    assert abs(drag["bore_arrival_time"] - front_at_gauge) < 0.05
    assert drag["bore_arrival_time"] == t[np.argmax(eta >= 0.005)]
    # the rule of parsph.gauges.Gauges.drag_coefficient, recomputed from forces.csv and gauges.csv
    bore = (t >= drag["bore_arrival_time"] - 1e-9) & (t < drag["bore_arrival_time"] + 0.1 - 1e-9)
    h, speed = np.nanmean(eta[bore]), np.nanmean(u[bore])
    peak = np.argmax(forces["Fx_avg_Nm"])
    assert drag["t_peak"] == pytest.approx(forces["t_s"][peak]) and drag["h_bore"] == pytest.approx(h, rel=1e-6)
    assert drag["C_D"] == pytest.approx(forces["Fx_avg_Nm"][peak] / (0.5 * 1000.0 * speed ** 2 * h), rel=1e-6)
    # a bore running downstream, below the reservoir's depth, at about Ritter's 2 sqrt(g H) = 2.4 m/s or less
    assert 0.3 < speed < 2.5 and 0.005 < h < 0.15
