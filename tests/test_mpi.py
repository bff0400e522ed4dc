"""Runs on 2, 3 and 4 ranks under mpiexec against one-rank runs: same particles, forces, conservation, no hangs."""
import json
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import TANK, merged, mpirun, run_parsph, toml_text

pytestmark = pytest.mark.mpi

DAM_BREAK = merged(TANK, geometry={"length": 0.4, "water_length": 0.1}, sph={"spacing": 0.003},
                   time={"end_time": 1.0}, parallel={"rebalance_interval": 20, "check_interval": 10})


def run_steps(tmp_path, ranks, case, steps=200):
    out = tmp_path / f"state_{ranks}.npz"
    done = mpirun(ranks, "run_steps.py", json.dumps(case), steps, out)
    assert done.returncode == 0, done.stderr
    return np.load(out)


@pytest.fixture(scope="module")
def one_and_two(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mpi")
    return run_steps(tmp, 1, DAM_BREAK), run_steps(tmp, 2, DAM_BREAK)


def test_two_ranks_give_the_one_rank_particles_and_forces(one_and_two):
    one, two = one_and_two
    assert np.array_equal(one["gid"], two["gid"])
    assert one["time"] == pytest.approx(two["time"], rel=1e-12)
    for name in ("x", "y", "vx", "vy", "rho"):
        scale = np.max(np.abs(one[name]))
        assert np.max(np.abs(one[name] - two[name])) <= 1e-9 * scale, name
    assert np.max(np.abs(one["vx"])) > 0.05  # the water is moving: the comparison is not of a still state
    assert np.max(np.abs(one["forces"] - two["forces"])) <= 1e-9 * np.max(np.abs(one["forces"]))


def test_coarse_girder_case_gives_the_same_particles_and_girder_forces_on_two_ranks(tmp_path):
    import tomllib
    case = tomllib.loads((Path(__file__).resolve().parents[1] / "run_scripts" / "girder_coarse.toml").read_text())
    case["output"]["progress"] = False
    case["parallel"] = {"rebalance_interval": 50, "check_interval": 25}
    one, two = run_steps(tmp_path, 1, case), run_steps(tmp_path, 2, case)
    assert np.array_equal(one["gid"], two["gid"])
    for name in ("x", "y", "vx", "vy"):
        assert np.max(np.abs(one[name] - two[name])) <= 1e-9 * np.max(np.abs(one[name])), name
    assert np.max(np.abs(one["forces"] - two["forces"])) <= 1e-9 * max(np.max(np.abs(one["forces"])), 1e-12)
    assert np.max(np.abs(one["vx"])) > 0.1  # the gate has opened and the water runs


@pytest.mark.parametrize("sph, parallel", [({}, {}), ({"scheme": "modern"}, {"strain_halo": "wide"})])
def test_the_neighbour_list_kept_within_a_skin_gives_the_particles_of_the_cells_scanned_each_step(tmp_path, sph,
                                                                                                   parallel):
    # the coarse girder case: a lifting gate, its corner with the floor, the girder's convex corners, on 2 ranks
    import tomllib
    case = tomllib.loads((Path(__file__).resolve().parents[1] / "run_scripts" / "girder_coarse.toml").read_text())
    case = merged(case, output={"progress": False}, sph=sph, parallel={"rebalance_interval": 50, **parallel})
    (tmp_path / "kept").mkdir()
    (tmp_path / "scanned").mkdir()
    kept = run_steps(tmp_path / "kept", 2, merged(case, parallel={"neighbour_skin": 0.3}), steps=300)
    scanned = run_steps(tmp_path / "scanned", 2, merged(case, parallel={"neighbour_skin": 0.0}), steps=300)
    for name in ("x", "y", "vx", "vy", "rho"):
        assert np.max(np.abs(kept[name] - scanned[name])) <= 1e-9 * np.max(np.abs(scanned[name])), name
    assert np.max(np.abs(kept["forces"] - scanned["forces"])) <= 1e-9 * np.max(np.abs(scanned["forces"]))
    assert np.max(np.abs(scanned["vx"])) > 0.5  # the gate has opened and the water runs under it


def test_a_wide_halo_instead_of_the_strain_exchange_gives_the_same_particles(tmp_path):
    # both need this evaluation's strain rate, from a first walk over the pairs
    current = merged(DAM_BREAK, sph={"viscous_strain": "current"})
    one = run_steps(tmp_path, 1, current)
    wide = run_steps(tmp_path, 2, merged(current, parallel={"strain_halo": "wide"}))
    for name in ("x", "y", "vx", "vy", "rho"):
        assert np.max(np.abs(one[name] - wide[name])) <= 1e-9 * np.max(np.abs(one[name])), name


@pytest.mark.parametrize("strain_halo", ["exchange", "wide"])
def test_the_modern_scheme_gives_the_one_rank_particles_on_two_ranks(tmp_path, strain_halo):
    # its gradient correction is read at both ends of a pair: the halo rows carry theirs, sent after pass 1 or
    # computed there through the wide halo (jittered, so that no two particles have the same)
    modern = merged(DAM_BREAK, sph={"scheme": "modern", "initial_jitter": 0.1})
    one = run_steps(tmp_path, 1, modern, steps=100)
    two = run_steps(tmp_path, 2, merged(modern, parallel={"strain_halo": strain_halo}), steps=100)
    for name in ("x", "y", "vx", "vy", "rho"):
        assert np.max(np.abs(one[name] - two[name])) <= 1e-9 * np.max(np.abs(one[name])), name
    assert np.max(np.abs(one["vx"])) > 0.05


def test_a_packed_start_is_the_same_on_two_ranks(tmp_path):
    # packing evaluates, shifts and migrates before t = 0 on every rank's slab, through the halo; then 20 steps
    packed = merged(DAM_BREAK, sph={"scheme": "modern", "initial_jitter": 0.05, "packing_iterations": 100})
    one = run_steps(tmp_path, 1, packed, steps=20)
    two = run_steps(tmp_path, 2, packed, steps=20)
    assert np.array_equal(one["gid"], two["gid"])
    for name in ("x", "y", "vx", "vy", "rho"):
        assert np.max(np.abs(one[name] - two[name])) <= 1e-9 * np.max(np.abs(one[name])), name
    assert np.max(np.abs(one["vx"])) > 0.01


def test_migration_and_rebalancing_conserve_particles_and_mass(one_and_two):
    one, two = one_and_two
    n = len(one["gid"])
    assert np.array_equal(two["gid"], np.arange(n))  # every id once: nothing lost or duplicated
    assert np.all(two["counts"].sum(axis=1) == n)
    assert np.all(two["counts"] > 0)
    assert two["m"].sum() == one["m"].sum()


def test_each_rank_starts_with_arrays_for_its_own_slab_not_for_the_whole_set(tmp_path):
    # every rank lays out the whole initial set but builds arrays for its own rows only (and a quarter more
    # for migration): arrays for the whole set on every rank would make P ranks use P times one rank's memory.
    # The capacities are read after the first evaluation: with the cells scanned its halo and ghost rows fit in
    # that quarter, while in this small tank a skin's extra ghost rows outgrow it and the arrays grow by half
    # (ParticleSet.reserve)
    case = merged(DAM_BREAK, parallel={"neighbour_skin": 0.0})
    one, two = run_steps(tmp_path, 1, case, steps=1), run_steps(tmp_path, 2, case, steps=1)
    whole = one["capacities"][0]
    assert whole == len(one["gid"]) * 5 // 4
    assert two["capacities"].sum() <= 1.02 * whole
    assert two["capacities"].max() <= 0.6 * whole


def test_rebalancing_keeps_the_busiest_rank_within_10_percent_of_the_mean(one_and_two):
    _, two = one_and_two
    after_rebalance = two["ratios"][::20]  # rebalanced at steps 0, 20, 40, ... (the ratio of the step after)
    assert np.all(after_rebalance <= 1.10)


@pytest.mark.parametrize("rates, shares", [([1.0, 2.0], [1 / 3, 2 / 3]),
                                           ([1.0, 0.0, 2.0], [1 / 4.5, 1.5 / 4.5, 2 / 4.5])])
def test_a_measured_balance_gives_each_rank_water_in_proportion_to_its_rate(tmp_path, rates, shares):
    # rank r works through rates[r] particles a second (0: reports no time, and is taken at the others' mean rate)
    out = tmp_path / "counts.json"
    done = mpirun(len(rates), "measured_cuts.py", json.dumps(rates), 12, out)
    assert done.returncode == 0, done.stderr
    counts = np.array(json.loads(out.read_text()))
    assert np.all(np.abs(counts[0] - 1000 / len(rates)) <= 1)
    # each re-cut moves a share by at most 2 % of the water (SHARE_STEP), until the shares follow the rates
    assert np.all(np.abs(np.diff(counts, axis=0)) <= 20 + 1)
    assert np.all(np.abs(counts[-1] - 1000 * np.array(shares)) <= 1)
    # the same rates measured again (averaged with the last) keep the cuts
    assert np.all(np.abs(counts[-1] - counts[-2]) <= 1)


def test_a_measured_balance_keeps_the_one_rank_particles(tmp_path, one_and_two):
    one, two = one_and_two
    measured = run_steps(tmp_path, 2, merged(DAM_BREAK, parallel={"balance": "measured"}))
    # the cuts followed the timings: the two ranks' rates agreeing to a part in a thousand, as the equal water
    # does, would take two cores and two slabs timing alike to 0.1 % over each 20 steps
    assert not np.array_equal(measured["counts"], two["counts"])
    assert np.array_equal(measured["gid"], one["gid"])
    assert np.all(measured["counts"].sum(axis=1) == len(one["gid"]))
    for name in ("x", "y", "vx", "vy"):
        assert np.max(np.abs(one[name] - measured[name])) <= 1e-9 * np.max(np.abs(one[name])), name


def test_a_rank_left_empty_keeps_working(tmp_path, one_and_two):
    one, _ = one_and_two
    case = merged(DAM_BREAK, parallel={"cuts": [10.0], "rebalance_interval": 0})
    empty = run_steps(tmp_path, 2, case)
    assert np.all(empty["counts"][:, 1] == 0)
    assert np.max(np.abs(one["x"] - empty["x"])) <= 1e-9


def test_an_exception_on_one_rank_ends_the_job(tmp_path):
    started = time.monotonic()
    done = mpirun(2, "fail_on_rank1.py", timeout=120)
    assert done.returncode != 0
    assert "deliberate failure on rank 1" in done.stderr and "rank 1 failed" in done.stderr
    assert time.monotonic() - started < 60


def test_cli_on_two_ranks_writes_the_one_rank_diagnostics_and_the_whole_rate(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text(toml_text(merged(TANK, case={"name": "cli_mpi"}, geometry={"length": 0.4, "water_length": 0.1},
                                     sph={"spacing": 0.004}, time={"end_time": 0.05},
                                     output={"diagnostics_interval": 0.005})))
    rows, evaluations = {}, {}
    for ranks in (1, 2):
        out = tmp_path / f"out{ranks}"
        run_parsph(ranks, "run", case, "--out", out, "--quiet")
        rows[ranks] = np.genfromtxt(out / "diagnostics.csv", delimiter=",", names=True)
        record = json.loads((out / "run.json").read_text())
        assert record["ranks"] == ranks
        evaluations[ranks] = record["particle_steps_per_second"] * record["wall_seconds_stepping"]
        # where the stepping went: rank 0's phases lie within its stepping, the slowest rank's at or above them
        phases = record["phase_seconds"]
        assert phases["pass 1 and 2"]["rank_0"] > 0 and record["neighbour_list_builds"] > 0
        assert sum(p["rank_0"] for p in phases.values()) <= record["wall_seconds_stepping"]
        assert all(p["slowest_rank"] >= p["rank_0"] for p in phases.values())
    assert len(rows[1]) == len(rows[2]) == 11
    # the rate counts every rank's particles: 2 ranks evaluate the 1-rank set plus their halos (it once
    # counted rank 0's only, half the figure)
    assert 1.0 <= evaluations[2] / evaluations[1] < 1.3
    for name in ("t", "mass", "kinetic_energy", "front_x", "n_water"):
        assert rows[2][name] == pytest.approx(rows[1][name], rel=1e-9, abs=1e-12), name


@pytest.mark.parametrize("cuts, partners", [
    ([0.25, 0.5, 0.75], [[1], [0, 2], [1, 3], [2]]),             # wide slabs: the two neighbours only
    ([0.25, 0.3, 0.75], [[1, 2], [0, 2], [0, 1, 3], [2]]),       # slab 1 narrower than the 0.1 m reach
    ([0.5, 0.5, 0.75], [[2], [], [0, 3], [2]]),                  # slab 1 empty: 0 and 2 talk directly
])
def test_halo_traffic_goes_to_the_slabs_within_reach_only_and_brings_every_particle_in_reach(tmp_path, cuts,
                                                                                            partners):
    out = tmp_path / "partners.json"
    done = mpirun(4, "partners.py", json.dumps(cuts), out, timeout=120)
    assert done.returncode == 0, done.stderr
    results = json.loads(out.read_text())
    assert [r["partners"] for r in results] == partners
    assert all(r["halo_as_expected"] for r in results)
    assert sum(r["halo_rows"] for r in results) > 0


@pytest.mark.parametrize("ranks", [3, 4])
def test_three_and_four_ranks_give_the_one_rank_particles(tmp_path, one_and_two, ranks):
    one, _ = one_and_two
    many = run_steps(tmp_path, ranks, DAM_BREAK)
    assert np.array_equal(one["gid"], many["gid"])
    assert np.all(many["counts"] > 0) and np.all(many["counts"].sum(axis=1) == len(one["gid"]))
    for name in ("x", "y", "vx", "vy", "rho"):
        assert np.max(np.abs(one[name] - many[name])) <= 1e-9 * np.max(np.abs(one[name])), name


def test_an_empty_middle_rank_and_a_slab_narrower_than_the_halo_keep_the_one_rank_particles(tmp_path, one_and_two):
    one, _ = one_and_two
    # the water starts in x < 0.1 m: slab 1 is empty, slab 2 (0.05-0.055 m) narrower than the halo's reach
    # (2h + dx / 4 = 8.6 mm), so ranks 0 and 3 exchange halo rows directly
    case = merged(DAM_BREAK, parallel={"cuts": [0.05, 0.05, 0.055], "rebalance_interval": 0})
    four = run_steps(tmp_path, 4, case)
    assert np.all(four["counts"][:, 1] == 0) and np.all(four["counts"][:, 2] > 0)
    for name in ("x", "y", "vx", "vy", "rho"):
        assert np.max(np.abs(one[name] - four[name])) <= 1e-9 * np.max(np.abs(one[name])), name


def test_a_four_rank_checkpoint_continues_on_three_ranks_as_the_run_without_a_stop(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text(toml_text(merged(TANK, case={"name": "restart_4_3"}, geometry={"length": 0.4, "water_length": 0.1},
                                     sph={"spacing": 0.004}, time={"end_time": 0.04},
                                     parallel={"rebalance_interval": 25},
                                     output={"diagnostics_interval": 0.005, "checkpoint_interval": 40,
                                             "checkpoint_keep": 10})))
    run_parsph(4, "run", case, "--out", tmp_path / "four", "--quiet")
    checkpoints = sorted((tmp_path / "four" / "checkpoints").glob("checkpoint_*.h5"))
    assert len(checkpoints) >= 2
    middle = checkpoints[len(checkpoints) // 2]
    run_parsph(3, "restart", middle, "--out", tmp_path / "three", "--quiet")
    whole = np.genfromtxt(tmp_path / "four" / "diagnostics.csv", delimiter=",", names=True)
    continued = np.genfromtxt(tmp_path / "three" / "diagnostics.csv", delimiter=",", names=True)
    assert continued["t"][-1] == pytest.approx(0.04) and whole["t"][-1] == pytest.approx(0.04)
    assert json.loads((tmp_path / "three" / "run.json").read_text())["ranks"] == 3
    for name in ("mass", "kinetic_energy", "potential_energy", "front_x", "n_water"):
        assert continued[name][-1] == pytest.approx(whole[name][-1], rel=1e-9, abs=1e-12), name
    assert whole["kinetic_energy"][-1] > 0.01 * whole["kinetic_energy"].max()
