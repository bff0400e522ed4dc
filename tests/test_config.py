"""The case file: every bad input stops before any step with a message naming the key, value and file."""
import json
import subprocess
import sys

import pytest

from parsph.config import GEOMETRY, SCHEMA, CaseError, load_case

GOOD = """
[case]
name = "tank"
[geometry]
type = "tank"
length = 0.2
wall_height = 0.15
water_length = 0.1
water_height = 0.1
[sph]
spacing = 0.01
[time]
end_time = 0.01
[output]
progress = false
"""


def write(tmp_path, text):
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def test_defaults_are_resolved(tmp_path):
    case = load_case(write(tmp_path, GOOD))
    assert case.sph.alpha == 0.01 and case.sph.beta == 0.0 and case.sph.ghost_kappa == 2.0
    assert case.fluid.gamma == 7.0 and case.time.courant == 0.2 and case.sph.h_over_dx == 1.0
    assert case.repulsion_strength == pytest.approx(5 * 9.81 * 0.1)
    resolved = case.as_dict()
    assert set(resolved) == set(SCHEMA) | {"geometry", "gauges"}
    assert all(set(resolved[s]) == set(SCHEMA[s]) for s in SCHEMA)
    assert set(resolved["geometry"]) == set(GEOMETRY["tank"])
    assert case.gauges == () and resolved["gauges"] == []  # a case without gauges has none


@pytest.mark.parametrize("edit, words", [
    (("spacing = 0.01", "spacnig = 0.01"), ["spacnig", "[sph]", "case.toml"]),
    (("[time]", "[tiem]"), ["[tiem]", "case.toml"]),
    (("spacing = 0.01", "spacing = -0.01"), ["spacing", "-0.01", "> 0"]),
    (("spacing = 0.01", 'spacing = "fine"'), ["spacing", "'fine'", "number"]),
    (("water_length = 0.1", "water_length = 0.3"), ["water_length", "0.3", "outside the tank"]),
    (("water_height = 0.1", "water_height = 0.2"), ["water_height", "above the walls"]),
    (("[time]", "[sph.x]\n[time]"), ["[sph]", "'x'"]),
    (("end_time = 0.01", ""), ["end_time", "missing"]),
    (("[output]", "[output]\nmax_speed = true"), ["max_speed", "boolean"]),
    (("type = \"tank\"", "type = \"pool\""), ["type", "'pool'", "one of"]),
])
def test_bad_input_names_the_key_the_value_and_the_file(tmp_path, edit, words):
    path = write(tmp_path, GOOD.replace(*edit))
    with pytest.raises(CaseError) as err:
        load_case(path)
    for word in words:
        assert word in str(err.value)


def test_negative_xsph_eps_is_refused(tmp_path):
    with pytest.raises(CaseError, match=r"xsph_eps = -0.001: must be >= 0"):
        load_case(write(tmp_path, GOOD.replace("spacing = 0.01", "spacing = 0.01\nxsph_eps = -0.001")))


def test_fixed_dt_above_the_cfl_bound_is_refused_with_both_numbers(tmp_path):
    # h = 0.01, c0 = sqrt(200 g 0.1) = 14.007 m/s: the bound is 0.2 h / c0 = 1.428e-4 s
    with pytest.raises(CaseError) as err:
        load_case(write(tmp_path, GOOD.replace("end_time = 0.01", "end_time = 0.01\ndt = 2e-4")))
    assert "dt = 0.0002" in str(err.value) and "0.0001428" in str(err.value)
    assert load_case(write(tmp_path, GOOD.replace("end_time = 0.01", "end_time = 0.01\ndt = 1e-4"))).fixed_dt == 1e-4


def test_overrides_apply_and_are_validated(tmp_path):
    path = write(tmp_path, GOOD)
    assert load_case(path, ["sph.xsph_eps=0.005"]).sph.xsph_eps == 0.005
    with pytest.raises(CaseError, match="unknown key 'eps'"):
        load_case(path, ["sph.eps=0.005"])


def test_cli_typo_prints_key_and_file_and_writes_nothing(tmp_path):
    path = write(tmp_path, GOOD.replace("spacing = 0.01", "spacing = 0.01\nalpah = 0.1"))
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "parsph.cli", "run", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "alpah" in done.stderr and str(path) in done.stderr
    assert not out.exists()


def test_cli_run_writes_run_json_with_every_default(tmp_path):
    path = write(tmp_path, GOOD)
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "parsph.cli", "run", str(path), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "completed" and record["steps"] > 10
    assert record["case"]["sph"]["alpha"] == 0.01 and record["case"]["sph"]["ghost_kappa"] == 2.0
    assert record["case"]["sph"]["repulsion_n1"] == 12 and record["case"]["time"]["dt"] == "adaptive"
    assert record["particle_steps_per_second"] > 0
    rows = (out / "diagnostics.csv").read_text().splitlines()
    assert rows[0].startswith("t,step,dt,mass") and len(rows) >= 11


GAUGES = """
[[gauges]]
name = "p_bed"
kind = "pressure"
position = [0.05, 0.0]
[[gauges]]
name = "vm"
kind = "velocity"
position = [0.05, 0.05]
interval = 0.01
[[gauges]]
name = "wg"
kind = "level"
position = 0.05
[[gauges]]
name = "wall"
kind = "pressure_array"
start = [0.0, 0.01]
end = [0.0, 0.09]
count = 5
"""


def test_gauges_are_resolved_with_their_default_interval_and_recorded(tmp_path):
    case = load_case(write(tmp_path, GOOD + GAUGES))
    assert [g.name for g in case.gauges] == ["p_bed", "vm", "wg", "wall"]
    assert [g.interval for g in case.gauges] == [0.001, 0.01, 0.001, 0.001]
    recorded = case.as_dict()["gauges"]
    assert recorded[2] == {"name": "wg", "kind": "level", "position": 0.05, "interval": 0.001}
    assert recorded[3]["count"] == 5 and recorded[3]["end"] == [0.0, 0.09]
    json.dumps(case.as_dict())  # run.json can hold it


@pytest.mark.parametrize("edit, words", [
    (('position = [0.05, 0.05]', 'positon = [0.05, 0.05]'), ["unknown key 'positon'", "[[gauges]] #2 'vm'"]),
    (('position = [0.05, 0.05]', ''), ["missing required key 'position'", "[[gauges]] #2 'vm'"]),
    (('kind = "velocity"', 'kind = "speed"'), ["[[gauges]] #2 'vm'", "kind = 'speed'", "one of", "'level'"]),
    (('kind = "velocity"', ''), ["missing required key 'kind'", "[[gauges]] #2 'vm'"]),
    (('position = [0.05, 0.05]', 'position = [0.5, 0.05]'), ["[[gauges]] #2 'vm'", "position", "outside the domain"]),
    (('position = [0.05, 0.05]', 'position = [0.05]'), ["[[gauges]] #2 'vm'", "position", "list of 2 numbers"]),
    (('position = 0.05', 'position = -0.3'), ["[[gauges]] #3 'wg'", "position = -0.3", "outside the domain"]),
    (('end = [0.0, 0.09]', 'end = [0.0, 0.9]'), ["[[gauges]] #4 'wall'", "end", "outside the domain"]),
    (('count = 5', 'count = 1'), ["[[gauges]] #4 'wall'", "count = 1", ">= 2"]),
    (('name = "vm"', 'name = "wg"'), ["[[gauges]] #3 'wg'", "another gauge"]),
    (('name = "vm"', 'name = "v m"'), ["[[gauges]] #2 'v m'", "letters, digits"]),
    (('interval = 0.01', 'interval = 0'), ["[[gauges]] #2 'vm'", "interval", "> 0"]),
])
def test_bad_gauges_name_the_file_the_gauge_and_the_key(tmp_path, edit, words):
    assert edit[0] in GAUGES
    path = write(tmp_path, GOOD + GAUGES.replace(*edit, 1))
    with pytest.raises(CaseError) as err:
        load_case(path)
    for word in words + ["case.toml"]:
        assert word in str(err.value)


def test_a_case_file_that_is_not_utf8_names_the_encoding(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(GOOD.replace('name = "tank"', 'name = "t\xe2nk"').encode("latin-1"))
    with pytest.raises(CaseError, match=r"latin1.toml: not UTF-8 text \(TOML files must be UTF-8\): byte 0xe2"):
        load_case(path)


def test_a_spacing_that_would_create_too_many_particles_is_refused_before_allocating(tmp_path):
    # 0.1 x 0.1 m of water at 1e-9 m: 1e16 particles
    with pytest.raises(CaseError, match=r"spacing = 1e-09 m would create about 1e\+16 particles, which need about "
                                        r"9.31e\+06 TiB at 1024 B each, more than the 256 TiB"):
        load_case(write(tmp_path, GOOD.replace("spacing = 0.01", "spacing = 1e-9")))


def test_a_case_larger_than_the_jobs_memory_is_refused_by_the_run(tmp_path):
    # 1e10 particles pass the case file's sanity bound, not a machine of less than 9 TiB: 0.1 x 0.1 m at 1e-6 m
    # (Monaghan's XSPH: the paper's velocity smoothing, scaled to so fine a spacing, is refused first)
    path = write(tmp_path, GOOD.replace("spacing = 0.01", 'spacing = 1e-6\nxsph = "position"'))
    done = subprocess.run([sys.executable, "-m", "parsph.cli", "run", str(path), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "would create about 1e+10 particles, which need about 9.54e+03 GiB" in done.stderr
    assert "this job has 1 node(s) of" in done.stderr and not (tmp_path / "out").exists()


def test_out_naming_a_file_is_refused(tmp_path):
    taken = tmp_path / "taken"
    taken.write_text("a file")
    done = subprocess.run([sys.executable, "-m", "parsph.cli", "run", str(write(tmp_path, GOOD)), "--out", str(taken)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and f"--out {taken}: is a file, not a folder" in done.stderr
    assert taken.read_text() == "a file"


def test_the_modern_scheme_sets_density_diffusion_and_the_surface_fitted_wall_unless_the_case_says_otherwise():
    from helpers import tank_case
    paper = tank_case()
    assert (paper.sph.scheme, paper.sph.density_diffusion, paper.sph.wall_layout) == ("paper", "none", "paper")
    assert paper.sph.particle_mass == "rho0"
    modern = tank_case(sph={"spacing": 0.005, "scheme": "modern"})
    assert (modern.sph.density_diffusion, modern.sph.wall_layout) == ("fourtakas", "surface_fitted")
    assert modern.sph.particle_mass == "initial_density"
    assert (paper.sph.shifting_speed, modern.sph.shifting_speed) == ("sound_speed", "particle_speed")
    mixed = tank_case(sph={"spacing": 0.005, "scheme": "modern", "density_diffusion": "molteni"})
    assert (mixed.sph.density_diffusion, mixed.sph.wall_layout) == ("molteni", "surface_fitted")
    with pytest.raises(CaseError, match="scheme = 'newest'"):
        tank_case(sph={"spacing": 0.005, "scheme": "newest"})


def test_the_scheme_key_s_description_names_every_key_the_modern_scheme_sets():
    from parsph.config import SCHEMA, SCHEMES
    described = SCHEMA["sph"]["scheme"].doc
    for key, value in SCHEMES["modern"].items():
        assert f"{key} = '{value}'" in described


def test_the_retired_shifting_surface_is_dropped_without_shifting_and_refused_with_it():
    from helpers import tank_case
    assert tank_case(sph={"spacing": 0.005, "shifting_surface": 1.5}).sph.shifting_concentration == 0.98
    with pytest.raises(CaseError, match="shifting_surface was replaced by shifting_concentration"):
        tank_case(sph={"spacing": 0.005, "shifting": "fickian", "shifting_surface": 1.5})
    with pytest.raises(CaseError, match="shifting_surface was replaced by shifting_concentration"):
        tank_case(sph={"spacing": 0.005, "scheme": "modern", "shifting_surface": 1.5})  # the modern scheme shifts


def test_the_viscous_stress_of_the_previous_evaluation_is_refused_where_this_evaluation_s_strain_is_needed():
    from helpers import tank_case
    assert tank_case().sph.viscous_strain == "previous"
    assert tank_case(sph={"spacing": 0.005, "scheme": "modern"}).sph.viscous_strain == "current"
    with pytest.raises(CaseError, match="viscous_strain = 'previous' with gradient_correction = 'renormalised'"):
        tank_case(sph={"spacing": 0.005, "scheme": "modern", "viscous_strain": "previous"})
    with pytest.raises(CaseError, match="strain_halo = 'wide' with \\[sph\\] viscous_strain = 'previous'"):
        tank_case(parallel={"strain_halo": "wide"})
    assert tank_case(sph={"viscous_strain": "current"}, parallel={"strain_halo": "wide"}).parallel.strain_halo == "wide"
