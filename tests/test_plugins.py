"""The output registry (names, declared needs, order), the one cadence every plugin keeps, and checkpoint states
keyed by plugin name."""
import math

import pytest
from helpers import SMALL_FLUME, merged, small_flume, tank_case

from parsph import plugins
from parsph.config import validate
from parsph.outputs import Cadence, CSVSeries, Plugin
from parsph.solver import Simulation

GAUGE = {"name": "wg", "kind": "level", "position": 0.3, "interval": 0.01}


def test_a_girder_case_builds_its_outputs_in_order_each_handed_what_it_declared(tmp_path):
    case = validate({**merged(SMALL_FLUME, output={"progress": True}), "gauges": [GAUGE]})
    built = plugins.build_outputs(case, tmp_path, quiet=False, hdf5_mode="gather")
    names = [p.name for p in built]
    assert names == ["run_record", "diagnostics", "forces", "gauges", "particles", "series", "progress",
                     "checkpoint"]
    by_name = {p.name: p for p in built}
    assert by_name["gauges"].forces is by_name["forces"]
    assert [s.name for s in by_name["series"].series] == ["diagnostics", "forces", "gauges"]
    assert by_name["checkpoint"].plugins == built[:-1]
    assert plugins.find(built, "checkpoint") is built[-1] and plugins.find(built, "absent") is None


def test_a_case_without_girder_gauges_particles_or_progress_builds_only_what_it_has(tmp_path):
    case = tank_case(output={"particles_interval": 0.0})
    names = [p.name for p in plugins.build_outputs(case, tmp_path, quiet=True, hdf5_mode="gather")]
    assert names == ["run_record", "diagnostics", "series", "checkpoint"]


def test_registering_twice_or_before_what_an_output_needs_is_refused(monkeypatch):
    monkeypatch.setattr(plugins, "REGISTRY", dict(plugins.REGISTRY))
    with pytest.raises(ValueError, match="'diagnostics' is registered twice"):
        plugins.output("diagnostics")(lambda *args: None)
    with pytest.raises(ValueError, match="'drag_log' needs lift, not registered before it"):
        plugins.output("drag_log", after=("forces", "lift"))(lambda *args: None)
    plugins.output("named_wrong")(lambda case, out_dir, options, needs: Plugin(0.1))
    with pytest.raises(ValueError, match="output 'named_wrong' built a plugin named 'Plugin'"):
        plugins.build_outputs(tank_case(), "/nonexistent", quiet=True, hdf5_mode="gather")


def test_the_cadence_lands_on_multiples_of_its_interval_from_its_origin_and_resumes_from_its_state():
    cadence = Cadence(0.1)
    cadence.start(0.25)
    assert cadence.due(0.25)
    times = []
    t = 0.25
    while t < 100.0:
        cadence.done(t)
        times.append(cadence.next_time)
        t = cadence.next_time
    assert times[-1] == 0.25 + len(times) * 0.1  # multiplied, not summed: no drift over a thousand outputs
    assert not cadence.due(t - 1e-6) and cadence.due(t - 1e-12)  # a billionth of an interval early counts
    resumed = Cadence(0.1)
    resumed.resume(cadence.state())
    resumed.done(t)
    cadence.done(t)
    assert resumed.next_time == cadence.next_time
    old = Cadence(0.1)
    old.resume({"next_time": 0.7})  # a checkpoint from before the origin was kept
    old.done(0.7)
    assert old.next_time == pytest.approx(0.8, abs=1e-15)


def test_the_cadence_counts_steps_and_wall_seconds_and_an_infinite_interval_is_due_only_by_them():
    cadence = Cadence(steps=5, wall_seconds=60.0)
    cadence.start(0.0, wall=10.0)
    assert cadence.next_time == math.inf and not cadence.due(1.0, step=3, wall=69.0)
    assert cadence.due(1.0, step=5, wall=11.0) and cadence.due(1.0, step=6, wall=70.0)
    cadence.done(1.0, wall=70.0)
    assert not cadence.due(2.0, step=6, wall=129.0)
    assert not Cadence(steps=0).due(0.0, step=0)


class Counter(CSVSeries):
    """A CSV series named 'counter' with the step number, every 0.001 s."""

    name = "counter"
    columns = ("t", "step")
    units = ("s", "")

    def write(self, sim):
        self.append([sim.time, sim.step_count])


def test_checkpoint_states_are_keyed_by_name_and_a_class_name_key_still_resumes(comm, tmp_path):
    case = small_flume(time={"end_time": 0.002})
    sim = Simulation(case, comm, [Counter(tmp_path, 0.001)])
    sim.run(until=0.0015)
    counter = sim.plugins[0]
    assert counter.next_time == pytest.approx(0.002)
    for key in ("counter", "Counter"):
        resumed = Simulation(case, comm, [Counter(tmp_path, 0.001)])
        resumed.plugin_states = {key: counter.state()}
        resumed.run(until=0.0)
        assert resumed.plugins[0].next_time == counter.next_time, key
