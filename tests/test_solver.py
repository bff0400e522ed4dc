"""The force passes on tiny particle sets, and the run's guards: blow-up stop, kept outputs, conservation."""
import dataclasses
import json

import numpy as np
import pytest
from helpers import kernel_constants, tank_case

from parsph.geometries import GEOMETRIES
from parsph.geometries.tank import TANK
from parsph.interactions import particle_factors, pass_one, pass_two
from parsph.neighbours import ROW_INDEX, CellGrid, list_candidates
from parsph.outputs import DiagnosticsCSV, RunRecord
from parsph.particles import FLUID, WALL
from parsph.solver import BlowUp, Simulation


def two_particle_accelerations(vx0, vx1, kinds=(FLUID, FLUID), gap=0.8, h=0.01):
    x = np.array([0.0, gap * h])
    y = np.zeros(2)
    vx = np.array([vx0, vx1])
    vy = np.zeros(2)
    rho = np.full(2, 1000.0)
    p = np.zeros(2)
    m = np.full(2, 0.1)
    kind = np.array(kinds, np.int8)
    body = np.zeros(2, np.int16)
    out = {k: np.zeros(2) for k in ("drho", "sxx", "sxy", "syy", "xsph_x", "xsph_y", "grad_c_x", "grad_c_y",
                                    "concentration", "density_along_shift", "correction_xx", "correction_xy",
                                    "correction_yy", "ax", "ay")}
    n_neigh = np.zeros(2, np.int32)
    # no viscous stress: a receding pair then feels nothing at p = 0
    constants = kernel_constants(h, strength=10.0, viscosity=0.0)
    grid = CellGrid(-0.05, 0.05, -0.05, 0.05, 2 * h)
    grid.build(x, y, 2)
    candidates, n_candidates = np.zeros((2, 8), ROW_INDEX), np.zeros((2, 2), np.int32)
    list_candidates(2, x, y, kind, FLUID, WALL, 2 * h, constants.r0, grid.cell_of, grid.cell_start, grid.order,
                    grid.ncx, grid.ncy, grid.span, candidates, n_candidates)
    pass_one(constants, np.arange(2), x, y, vx, vy, rho, m, m / rho, kind, candidates, n_candidates, out["drho"],
             out["sxx"], out["sxy"], out["syy"], out["xsph_x"], out["xsph_y"], out["grad_c_x"], out["grad_c_y"],
             out["concentration"], out["density_along_shift"], out["correction_xx"], out["correction_xy"],
             out["correction_yy"], n_neigh, rho)
    reaction = np.zeros((2, 1, 3))
    factors = [np.zeros(2) for _ in range(5)]
    particle_factors(constants, 2, p, rho, out["sxx"], out["sxy"], out["syy"], *factors)
    pass_two(constants, 2, x, y, vx, vy, rho, m, kind, body, candidates, n_candidates, *factors, out["correction_xx"],
             out["correction_xy"], out["correction_yy"], np.zeros((1, 2)), out["ax"], out["ay"], reaction)
    return out, reaction


def test_artificial_viscosity_decelerates_an_approaching_pair_and_spares_a_receding_one():
    out, _ = two_particle_accelerations(+1.0, -1.0)
    assert out["ax"][0] < 0.0 < out["ax"][1]
    assert out["ax"][0] == pytest.approx(-out["ax"][1])  # equal masses: momentum is conserved
    out, _ = two_particle_accelerations(-1.0, +1.0)
    assert out["ax"].tolist() == [0.0, 0.0]


def test_continuity_compresses_an_approaching_pair():
    out, _ = two_particle_accelerations(+1.0, -1.0)
    assert out["drho"][0] > 0.0 and out["drho"][1] > 0.0


def test_wall_force_pushes_water_off_a_virtual_particle_and_is_reacted_by_the_body():
    out, reaction = two_particle_accelerations(0.0, 0.0, kinds=(FLUID, WALL), gap=0.5, h=0.01)
    # r = 0.005 = r0 / 2 with r0 = h = 0.01 and D = 10: a = D (2^12 - 2^4) / r^2 * x_ij
    expected = 10.0 * (2.0 ** 12 - 2.0 ** 4) / 0.005 ** 2 * (0.0 - 0.005)
    assert out["ax"][0] == pytest.approx(expected)
    assert reaction[0, 0, 0] == pytest.approx(-0.1 * expected)


def test_blow_up_stops_the_run_with_a_message_and_keeps_the_outputs(tmp_path, comm):
    case = tank_case(geometry={"water_length": 0.1}, output={"max_speed": 0.3, "diagnostics_interval": 0.005},
                     time={"end_time": 1.0})
    sim = Simulation(case, comm, [RunRecord(tmp_path), DiagnosticsCSV(tmp_path, 0.005)])
    with pytest.raises(BlowUp, match=r"blew up at step \d+, t = .* above the bound 0.3 m/s"):
        sim.run()
    assert sim.time < 1.0
    rows = (tmp_path / "diagnostics.csv").read_text().splitlines()
    assert len(rows) >= 3 and rows[-1].split(",")[0] != "t"
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "blown up"


def test_a_water_particle_outside_the_domain_is_refused(comm, monkeypatch):
    original = TANK.build

    def leaky(case):
        geo = original(case)
        geo.water_x[0] = 10.0
        return geo

    monkeypatch.setitem(GEOMETRIES, "tank", dataclasses.replace(TANK, build=leaky))
    with pytest.raises(ValueError, match="1 water particles start outside the domain box"):
        Simulation(tank_case(), comm)


def test_dam_break_conserves_mass_and_bounds_energy(comm):
    kept = {}
    for form in ("position", "velocity"):
        case = tank_case(geometry={"water_length": 0.05, "water_height": 0.1}, sph={"xsph": form},
                         time={"end_time": 0.08})
        sim = Simulation(case, comm)
        before = sim.probes.global_diagnostics()
        sim.run()
        after = sim.probes.global_diagnostics()
        assert after["mass"] == before["mass"] and after["n_water"] == before["n_water"]
        # before the front reaches the far wall mechanical energy may only decrease, while potential energy turns
        # into kinetic
        total_before = before["kinetic_energy"] + before["potential_energy"]
        kept[form] = (after["kinetic_energy"] + after["potential_energy"]) / total_before
        assert after["kinetic_energy"] > 0.2 * before["potential_energy"]
    # Monaghan's form loses only to the artificial viscosity, slowly at alpha = 0.01; the paper's velocity smoothing
    # is a viscosity of about 1e-3 m^2/s more (README, XSPH), which takes several per cent of this small column's
    assert 0.95 < kept["position"] < 1.0
    assert 0.85 < kept["velocity"] < kept["position"] - 0.02


def test_progress_in_a_batch_job_logs_time_step_water_rate_and_eta(comm, caplog):
    from parsph.outputs import Plugin, Progress

    class RefreshDiagnostics(Plugin):
        """Refreshes the global water count every step, as diagnostics.csv does at its interval."""

        def start(self, sim):
            pass

        def after_step(self, sim):
            sim.probes.global_diagnostics()

    case = tank_case(time={"end_time": 0.004})
    progress = Progress(case.time.end_time, terminal=False, log_seconds=0.0)
    sim = Simulation(case, comm, [RefreshDiagnostics(), progress])
    with caplog.at_level("INFO", logger="parsph"):
        sim.run()
    lines = [r.getMessage() for r in caplog.records if "ETA" in r.getMessage()]
    assert len(lines) == sim.step_count
    assert f"step {sim.step_count} " in lines[-1] and f"water {sim.ledger.n_water_initial} " in lines[-1]
    assert "(100 %)" in lines[-1] and "steps/s" in lines[-1]


def test_a_plugin_that_does_not_schedule_its_next_output_stops_the_run_by_name(comm):
    from parsph.outputs import Plugin

    class Stuck(Plugin):
        def after_step(self, sim):
            pass  # next_time stays at the start time

    sim = Simulation(tank_case(time={"end_time": 0.01}), comm, [Stuck(interval=0.001)])
    with pytest.raises(RuntimeError, match="output plugin Stuck left its next output time at 0 s"):
        sim.run()
    assert sim.step_count == 1


def test_a_neighbour_table_too_narrow_is_widened_and_gives_the_same_forces(comm):
    # without a skin every evaluation lists the neighbours afresh, so the narrow room applies at the next one
    case = tank_case(sph={"h_over_dx": 1.3}, parallel={"neighbour_skin": 0.0})
    roomy = Simulation(case, comm)
    narrow = Simulation(case, comm)
    narrow.evaluation.candidate_room = 3
    narrow.evaluate()
    P, Q = roomy.particles, narrow.particles
    water = P.fluid_mask()
    assert narrow.evaluation.candidate_room > 20  # h = 1.3 dx holds about 20 neighbours within 2h
    assert np.count_nonzero(Q.owned("n_neigh")[water] > 3) > 0.9 * np.count_nonzero(water)
    for name in ("ax", "ay", "drho", "sxx"):
        assert np.array_equal(Q.owned(name), P.owned(name)), name


def test_an_enormous_end_time_steps_at_the_cfl_bound_not_at_a_fraction_of_it(comm):
    from parsph.outputs import Plugin

    class StopAfterSteps(Plugin):
        def __init__(self):
            super().__init__()
            self.interval = 0.001

        def after_step(self, sim):
            super().after_step(sim)
            sim.stop_requested = sim.step_count >= 30

    case = tank_case(time={"end_time": 1e300})
    sim = Simulation(case, comm, [StopAfterSteps()])
    assert sim.run() == "interrupted"
    # 30 steps of at most the CFL bound, C h / c0 = 0.2 x 0.005 / 14.0 s, some shortened onto output times
    assert sim.step_count == 30 and 0.0 < sim.time <= 30 * 0.2 * 0.005 / case.sound_speed


def test_a_signal_between_the_reduction_and_the_loop_waits_for_the_next_reduction(comm):
    """A signal handler sets only this rank's stop_signalled: the loop leaves after the step whose health check
    reduced it, never between a reduction and the loop's test, where the other ranks would step on alone."""
    from parsph.outputs import Plugin

    class SignalAfterStepTen(Plugin):
        def __init__(self):
            super().__init__()
            self.interval = 0.001
            self.requested_at_signal = None

        def after_step(self, sim):
            super().after_step(sim)
            if sim.step_count == 10:
                sim.stop_signalled = True
                self.requested_at_signal = sim.stop_requested

    signaller = SignalAfterStepTen()
    sim = Simulation(tank_case(time={"end_time": 1.0}), comm, [signaller])
    assert sim.run() == "interrupted"
    assert signaller.requested_at_signal is False and sim.step_count == 11
