"""Virtual instruments against still water, a uniformly moving block and a second rank; the C_D rule."""
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import TANK, merged, run_parsph, toml_text
from mpi4py import MPI

from parsph.config import validate
from parsph.gauges import Gauges, water_depth
from parsph.solver import Simulation

G = 9.81
H = 0.1  # still-water depth of the tank (helpers.TANK)
DX = 0.005
PROBE_HEIGHTS = [0.01, 0.03, 0.05, 0.07]

STILL_GAUGES = [
    {"name": "mid", "kind": "pressure_array", "start": [0.1, PROBE_HEIGHTS[0]], "end": [0.1, PROBE_HEIGHTS[-1]],
     "count": len(PROBE_HEIGHTS), "interval": 0.1},
    # on the left wall, from its corner with the floor: sampled half a spacing off the surfaces
    {"name": "wall", "kind": "pressure_array", "start": [0.0, 0.0], "end": [0.0, 0.07], "count": 3, "interval": 0.1},
    {"name": "wg", "kind": "level", "position": 0.1, "interval": 0.1},
    {"name": "wg_side", "kind": "level", "position": 0.19, "interval": 0.1},  # two smoothing lengths off the wall
    {"name": "air", "kind": "pressure", "position": [0.1, 0.13], "interval": 0.1},  # 3 cm above the water
    {"name": "vm", "kind": "velocity", "position": [0.1, 0.05], "interval": 0.1},
]


def tank_with_gauges(gauges, **sections):
    raw = merged(TANK, sph={"spacing": DX, "wall_layout": "surface_fitted"}, **sections)
    raw["gauges"] = gauges
    return validate(raw)


@pytest.fixture(scope="module")
def still_tank(tmp_path_factory):
    # settled as tests/test_validation.py's hydrostatic test settles it (0.5 s, surface-fitted walls)
    case = tank_with_gauges(STILL_GAUGES, time={"end_time": 0.5})
    gauges = Gauges(tmp_path_factory.mktemp("still"), case.gauges)
    sim = Simulation(case, MPI.COMM_SELF, [gauges])
    sim.run()
    last = dict(zip(gauges.header(), gauges.rows[-1]))
    return sim, gauges, last


def test_pressure_probes_read_the_hydrostatic_pressure_within_3_percent(still_tank):
    sim, gauges, last = still_tank
    assert last["t [s]"] == pytest.approx(0.5)
    measured = np.array([last[f"p_mid_{k} [Pa]"] for k in range(len(PROBE_HEIGHTS))])
    expected = sim.rho0 * G * (H - np.array(PROBE_HEIGHTS))
    print("mid-tank probe errors", measured / expected - 1)
    assert measured == pytest.approx(expected, rel=0.03)


def test_wall_probes_sample_half_a_spacing_into_the_water_and_read_its_pressure(still_tank):
    sim, gauges, last = still_tank
    points = np.array(gauges.summary(sim)["gauges"]["sample_points"]["wall"])
    assert points == pytest.approx(np.array([[0.5 * DX, 0.5 * DX], [0.5 * DX, 0.035], [0.5 * DX, 0.07]]))
    measured = np.array([last[f"p_wall_{k} [Pa]"] for k in range(3)])
    expected = sim.rho0 * G * (H - points[:, 1])
    print("wall probe errors", measured / expected - 1)
    assert measured == pytest.approx(expected, rel=0.03)


def test_level_gauges_read_the_still_water_depth_within_half_a_spacing(still_tank):
    _, _, last = still_tank
    for name in ("wg", "wg_side"):
        print(name, "error in spacings", (last[f"eta_{name} [m]"] - H) / DX)
        assert abs(last[f"eta_{name} [m]"] - H) < 0.5 * DX


def test_a_probe_out_of_the_waters_reach_reads_nan_and_still_water_reads_no_speed(still_tank):
    _, gauges, last = still_tank
    assert all(math.isnan(row[gauges.header().index("p_air [Pa]")]) for row in gauges.rows)
    assert abs(last["u_vm [m/s]"]) < 0.005 and abs(last["v_vm [m/s]"]) < 0.005  # settled: max speed < 0.01


def test_velocity_meter_reads_a_uniformly_moving_block(comm, tmp_path):
    # the block is given (U, V) before it has moved; meters inside it and at its surface, where the water
    # fills only part of the kernel's support (Shepard normalisation), read (U, V) to rounding
    gauges = [{"name": "inside", "kind": "velocity", "position": [0.07, 0.04]},
              {"name": "surface", "kind": "velocity", "position": [0.15, H]}]
    case = tank_with_gauges(gauges, time={"end_time": 0.1})
    sim = Simulation(case, comm)
    water = sim.particles.fluid_mask()
    sim.particles.owned("vx")[water] = 0.3
    sim.particles.owned("vy")[water] = -0.2
    meter = Gauges(tmp_path, case.gauges)
    meter.start(sim)  # reads the gauges at the start time
    meter.finalise(sim, "completed")
    assert meter.header() == ["t [s]", "u_inside [m/s]", "v_inside [m/s]", "u_surface [m/s]", "v_surface [m/s]"]
    assert meter.rows[0][1:] == pytest.approx([0.3, -0.2, 0.3, -0.2], rel=1e-12)
    assert (tmp_path / "gauges.csv").read_text().splitlines()[1].split(",")[1:] == ["0.3", "-0.2", "0.3", "-0.2"]


def test_water_depth_counts_spray_and_gaps_by_their_volume():
    heights = np.arange(11) * 0.01
    # a column 0.04 m deep (fraction 1/2 at its surface), a dry gap, then spray holding 0.02 m of water
    fraction = np.array([1.0, 1.0, 1.0, 1.0, 0.5, 0.0, 0.0, 0.5, 1.0, 0.5, 0.0])
    assert water_depth(heights, fraction) == pytest.approx(0.04 + 0.02)
    assert math.isnan(water_depth(heights, np.zeros(11)))


def test_drag_coefficient_rule_on_known_series():
    # synthetic rows every 0.01 s: a stray particle at 0.09 s (less than a spacing of water), the bore from
    # 0.10 s: h = 0.05 m and u = 2.0 m/s over [0.10, 0.20), meter dry at 0.10 s; the drag average peaks at
    # t = 0.30 s (40 N/m), where the gauges read h = 0.08 m, u = 1.5 m/s over (0.20, 0.30]
    t = np.round(np.arange(0, 0.5001, 0.01), 6)
    fx_avg = 40.0 - 100.0 * np.abs(t - 0.3)
    forces = SimpleNamespace(columns=["t", "Fx", "Fx_avg"], rows=np.column_stack([t, fx_avg + 1.0, fx_avg]).tolist())
    eta = np.where(t < 0.1, np.nan, np.where(t > 0.2 + 1e-9, 0.08, 0.05))
    eta[9] = 0.002
    u = np.where(t < 0.105, np.nan, np.where(t > 0.2 + 1e-9, 1.5, 2.0))
    gauges = Gauges("unused", (), forces)
    gauges.instruments = [SimpleNamespace(name="wg", kind="level", x=1.4, columns=["eta_wg [m]"]),
                          SimpleNamespace(name="far", kind="level", x=0.5, columns=["eta_far [m]"]),
                          SimpleNamespace(name="vm", kind="velocity", x=1.4, columns=["u_vm [m/s]", "v_vm [m/s]"])]
    gauges.columns = ("t", "eta_wg", "eta_far", "u_vm", "v_vm")
    gauges.units = ("s", "m", "m", "m/s", "m/s")
    gauges.rows = np.column_stack([t, eta, np.zeros_like(t), u, np.zeros_like(t)]).tolist()
    sim = SimpleNamespace(case=SimpleNamespace(sph=SimpleNamespace(spacing=0.01),
                                               output=SimpleNamespace(average_window=0.1)), rho0=1000.0,
                          geometry_description={"girder_box": [1.5, 1.6, 0.05, 0.08]})
    drag = gauges.drag_coefficient(sim)
    assert drag["wave_gauge"] == "wg" and drag["bore_arrival_time"] == pytest.approx(0.1)
    assert drag["h_bore"] == pytest.approx(0.05) and drag["u_bore"] == pytest.approx(2.0)
    assert drag["t_peak"] == pytest.approx(0.3) and drag["Fx_avg_peak"] == pytest.approx(40.0)
    assert drag["C_D"] == pytest.approx(40.0 / (0.5 * 1000.0 * 2.0 ** 2 * 0.05))
    assert drag["h_at_peak"] == pytest.approx(0.08) and drag["u_at_peak"] == pytest.approx(1.5)
    assert drag["t_raw_peak"] == pytest.approx(0.3) and drag["Fx_raw_peak"] == pytest.approx(41.0)


DAM_BREAK_WITH_GAUGES = merged(TANK, case={"name": "gauges_mpi"}, geometry={"length": 0.4, "water_length": 0.1},
                               sph={"spacing": 0.004}, time={"end_time": 0.06},
                               output={"diagnostics_interval": 0.01, "particles_interval": 0.0})
DAM_BREAK_WITH_GAUGES["gauges"] = [
    {"name": "bed", "kind": "pressure_array", "start": [0.02, 0.0], "end": [0.38, 0.0], "count": 7, "interval": 0.005},
    {"name": "wg_res", "kind": "level", "position": 0.05, "interval": 0.005},
    {"name": "wg_front", "kind": "level", "position": 0.13},
    {"name": "vm", "kind": "velocity", "position": [0.11, 0.01], "interval": 0.005},
]


@pytest.mark.mpi
def test_gauges_csv_is_the_same_on_one_and_two_ranks(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text(toml_text(DAM_BREAK_WITH_GAUGES))
    tables = {}
    for ranks in (1, 2):
        out = tmp_path / f"out{ranks}"
        run_parsph(ranks, "run", case, "--out", out, "--quiet", timeout=300)
        lines = (out / "gauges.csv").read_text().splitlines()
        header = lines[0].split(",")
        tables[ranks] = np.array([[float(c) if c else np.inf for c in line.split(",")] for line in lines[1:]])
        record = json.loads((out / "run.json").read_text())
        assert record["case"]["gauges"][2] == {"name": "wg_front", "kind": "level", "position": 0.13,
                                               "interval": 0.001}
    assert header[:2] == ["t [s]", "p_bed_0 [Pa]"] and header[-3:] == ["eta_wg_front [m]", "u_vm [m/s]", "v_vm [m/s]"]
    one, two = tables[1], tables[2]
    assert one.shape == two.shape == (61, 12)  # every 1 ms (wg_front) for 60 ms; the others every 5th row
    assert np.all(np.isinf(one[1:5, 1])) and np.isfinite(one[5, 1])  # blank where a gauge is not due
    assert np.array_equal(np.isnan(one), np.isnan(two)) and np.array_equal(np.isinf(one), np.isinf(two))
    read = np.isfinite(one)
    assert np.isfinite(one[-1, -3]) and np.isnan(one[0, -3])  # the surge reached x = 0.13 m after the start
    assert np.max(np.abs(one[-1, -2])) > 0.1  # the water moves at the meter: not a still state compared
    scale = np.broadcast_to(np.where(read, np.abs(one), 0.0).max(axis=0), one.shape)
    print("largest 1- vs 2-rank difference over the column scale", np.max(np.abs(one[read] - two[read]) / scale[read]))
    assert np.all(np.abs(one[read] - two[read]) <= 1e-9 * scale[read])
