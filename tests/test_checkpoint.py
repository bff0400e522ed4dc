"""Checkpoint records: every counter written is read back, per-rank shares return to rank 0 only, and a checkpoint
continues a run bit for bit."""
import dataclasses

import numpy as np
import pytest
from helpers import tank_case

from parsph import checkpoint
from parsph.checkpoint import RunCounters, attributes, record_from
from parsph.domain import Domain
from parsph.ledger import ParticleLedger
from parsph.particles import FLUID, WALL, ParticleSet
from parsph.solver import Simulation


def test_every_counter_and_ledger_field_round_trips_and_per_rank_shares_go_to_rank_0(comm):
    domain = Domain(comm, 0.0, 1.0, 0.01, 0.001)
    counters = RunCounters(time=0.25, step=1234, last_dt=1e-5, evaluations=1235, particle_evaluations=98765,
                           wall_seconds=12.5)
    ledger = ParticleLedger(n_water_initial=100, n_particles_initial=130, gid_checksum_initial=8385.0, n_removed=3,
                            removed_gid_sum=301.0, n_lost=2)
    attrs = attributes(domain, counters, ledger)
    assert set(attrs) == {f.name for f in dataclasses.fields(RunCounters)} | {
        f.name for f in dataclasses.fields(ParticleLedger)}
    assert record_from(RunCounters, attrs, first_rank=True) == counters
    assert record_from(ParticleLedger, attrs, first_rank=True) == ledger
    elsewhere = record_from(ParticleLedger, attrs, first_rank=False)
    assert (elsewhere.n_removed, elsewhere.removed_gid_sum, elsewhere.n_lost) == (0, 0.0, 0)
    assert elsewhere.gid_checksum_initial == ledger.gid_checksum_initial
    assert record_from(RunCounters, attrs, first_rank=False).particle_evaluations == 0
    assert record_from(RunCounters, attrs, first_rank=False).wall_seconds == 12.5  # the slowest rank's, on all


def test_the_ledger_drops_water_outside_the_box_and_virtual_particles_above_their_limit_and_counts_them():
    # water inside the box, left of it and above it; virtual particles of body 0 below and above its limit, one of
    # body 1 (no limit); water inside
    kind = np.array([FLUID, FLUID, FLUID, WALL, WALL, WALL, FLUID], np.int8)
    x = np.array([0.5, -0.1, 0.5, 0.2, 0.2, 0.9, 0.99])
    y = np.array([0.5, 0.5, 1.2, 0.3, 0.45, 5.0, 0.01])
    body = np.array([0, 0, 0, 0, 0, 1, 0], np.int16)
    gid = np.arange(10, 17)
    particles = ParticleSet.of_rows({"x": x, "y": y, "kind": kind, "body": body, "gid": gid})
    ledger = ParticleLedger.of_initial_set(kind, gid)
    ledger.remove_escaped(particles, (0.0, 1.0, 0.0, 1.0), np.array([0.4, np.inf]))
    assert list(particles.owned("gid")) == [10, 13, 15, 16]
    assert (ledger.n_removed, ledger.n_lost, ledger.removed_gid_sum) == (3, 2, 11.0 + 12.0 + 14.0)
    ledger.remove_escaped(particles, (0.0, 1.0, 0.0, 1.0), np.array([0.4, np.inf]))
    assert particles.n_owned == 4 and ledger.n_removed == 3


@pytest.mark.parametrize("scheme", ["paper", "modern"])
def test_a_checkpoint_continues_the_run_bit_for_bit(comm, tmp_path, scheme):
    case = tank_case(sph={"scheme": scheme}, time={"end_time": 1.0})
    straight = Simulation(case, comm)
    for _ in range(20):
        straight.step(straight.next_dt())
    path = tmp_path / "checkpoint.h5"
    checkpoint.save(path, straight, "gather", {"Plugin": {"next_time": 0.5}})
    for _ in range(20):
        straight.step(straight.next_dt())
    resumed = Simulation(case, comm, (), path)
    assert resumed.counters.step == 20 and resumed.plugin_states == {"Plugin": {"next_time": 0.5}}
    for _ in range(20):
        resumed.step(resumed.next_dt())
    assert resumed.counters == dataclasses.replace(straight.counters, wall_seconds=resumed.counters.wall_seconds)
    assert resumed.ledger == straight.ledger
    for name in ("gid", "x", "y", "vx", "vy", "rho", "p"):
        assert np.array_equal(resumed.particles.owned(name), straight.particles.owned(name)), name


@pytest.mark.parametrize("key, now, before", [("gradient_correction", "renormalised", "none"),  # session 11
                                              ("particle_mass", "initial_density", "rho0"),  # session 12
                                              ("shifting_speed", "particle_speed", "sound_speed")])  # session 13
def test_a_checkpoint_of_a_modern_run_from_before_a_key_joined_the_scheme_continues_as_it_began(comm, tmp_path, key,
                                                                                                  now, before):
    import json

    import h5py

    from parsph.cli import case_of_checkpoint
    sim = Simulation(tank_case(sph={"scheme": "modern"}, time={"end_time": 1.0}), comm)
    path = tmp_path / "checkpoint.h5"
    checkpoint.save(path, sim, "gather", {})
    assert getattr(case_of_checkpoint(path).sph, key) == now
    with h5py.File(path, "r+") as f:
        stored = json.loads(f.attrs["case"])
        # the resolved case as the code before that key wrote it: every key of its own, this one unknown to it
        del stored["sph"][key]
        f.attrs["case"] = json.dumps(stored)
    old = case_of_checkpoint(path)
    assert getattr(old.sph, key) == before
    assert (old.sph.shifting, old.sph.density_diffusion) == ("fickian", "fourtakas")
    if key == "shifting_speed":  # and the coefficient its own: the code before stored 0.2, the new default is 0
        assert old.shifting_coefficient == 0.2
