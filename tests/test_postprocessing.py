"""The post-processing scripts on a real run of the small flume (conftest.py: bore_run_dir).

The tests take their expectations from the run's own files (output times, forces, diagnostics, run.json);
tests that need a changed run copy it first.
"""
import json
import math
import os
import re
import select
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import SMALL_FLUME
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "postprocessing"))

import animate  # noqa: E402
import case_reference  # noqa: E402
import eps_study  # noqa: E402
import plot_forces  # noqa: E402
import report  # noqa: E402
import run_geometry  # noqa: E402
import snapshots  # noqa: E402
import stacked  # noqa: E402
import suction  # noqa: E402

from parsph.config import CaseError, validate  # noqa: E402

pytestmark = pytest.mark.slow
GEOMETRY = {**SMALL_FLUME["geometry"], "girder": True}


@pytest.fixture(scope="module")
def run_dir(bore_run_dir):
    """The shared real run; the tests never write into it (a test that needs a changed run copies it)."""
    return bore_run_dir


def copy_run(run_dir, dest):
    shutil.copytree(run_dir, dest)
    return dest


def output_times(run_dir):
    return [t for t, _ in snapshots.output_files(run_dir)]


def frames_of(path):
    """Every frame of an image file as an (H, W, 3) uint8 array."""
    with Image.open(path) as image:
        frames = []
        for i in range(getattr(image, "n_frames", 1)):
            image.seek(i)
            frames.append(np.asarray(image.convert("RGB")))
    return frames


def assert_picture(path, min_colours=3):
    """A non-empty image file whose pixels are not all one colour (in every frame)."""
    path = Path(path)
    assert path.exists() and path.stat().st_size > 0, path
    for frame in frames_of(path):
        colours = np.unique(frame.reshape(-1, 3), axis=0)
        assert len(colours) >= min_colours, f"{path}: only {len(colours)} colour(s)"


def test_snapshots_write_flume_and_girder_views_from_the_nearest_files(run_dir, tmp_path):
    times = output_times(run_dir)
    asked = [times[len(times) // 2] - 0.3 * (times[1] - times[0]), times[-1]]  # off an output time, and the last
    snapshots.main([str(run_dir), "--times", *map(str, asked), "--out-dir", str(tmp_path), "--width", "800"])
    names = sorted(p.name for p in tmp_path.iterdir())
    expected = [times[len(times) // 2], times[-1]]
    assert names == sorted(snapshots.snapshot_name(t, v) for t in expected for v in ("flume", "girder"))
    for name in names:
        assert_picture(tmp_path / name)
    # water coloured by speed: the speeds differ across the flow, so many colours besides white and black
    frame = frames_of(tmp_path / snapshots.snapshot_name(times[-1], "flume"))[0]
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20


def test_girder_view_skipped_without_a_girder_and_window_around_it():
    case = {"geometry": dict(GEOMETRY)}
    x0, x1, y0, y1 = snapshots.views_for(run_geometry.legacy_description(case), ["flume", "girder"])["girder"]
    assert x0 < GEOMETRY["girder_x"] and x1 > GEOMETRY["girder_x"] + GEOMETRY["girder_width"]
    assert y0 <= 0 and y1 > GEOMETRY["girder_bottom"] + GEOMETRY["girder_depth"]
    case["geometry"]["girder"] = False
    assert list(snapshots.views_for(run_geometry.legacy_description(case), ["flume", "girder"])) == ["flume"]


def without_description(run_dir, dest):
    """A copy of the run as parsph wrote it before it recorded the geometry's description."""
    import h5py
    old = copy_run(run_dir, dest)
    record = json.loads((old / "run.json").read_text())
    del record[run_geometry.KEY]
    (old / "run.json").write_text(json.dumps(record))
    for path in (old / "particles").glob("*.h5"):
        with h5py.File(path, "a") as f:
            del f.attrs[run_geometry.KEY]
    return old


def test_the_run_records_the_description_the_postprocessing_once_derived_from_the_case(run_dir):
    record = json.loads((run_dir / "run.json").read_text())
    snap = snapshots.read_snapshot(snapshots.output_files(run_dir)[-1][1])
    assert snap["description"] == record[run_geometry.KEY] == run_geometry.of_run(run_dir)
    assert run_geometry.legacy_description(record["case"], snap["body_names"]) == record[run_geometry.KEY]
    g = record["case"]["geometry"]
    assert run_geometry.girder_box(snap["description"]) == (g["girder_x"], g["girder_x"] + g["girder_width"],
                                                            g["girder_bottom"], g["girder_bottom"] + g["girder_depth"])
    assert snap["body_names"] == ["walls", "gate", "girder"] and snap["description"]["kinds"]["water"] == 0


def test_a_run_folder_without_the_description_reads_the_same(run_dir, tmp_path):
    old = without_description(run_dir, tmp_path / "old")
    assert run_geometry.KEY not in json.loads((old / "run.json").read_text())
    for (_, new_path), (_, old_path) in zip(snapshots.output_files(run_dir), snapshots.output_files(old)):
        new, legacy = snapshots.read_snapshot(new_path), snapshots.read_snapshot(old_path)
        assert legacy["description"] == new["description"]
        assert np.array_equal(legacy["x"], new["x"]) and legacy["body_names"] == new["body_names"]
    assert snapshots.views_for(legacy["description"], ["flume", "girder"]) == snapshots.views_for(
        new["description"], ["flume", "girder"])
    assert plot_forces.front_arrival_time(old) == plot_forces.front_arrival_time(run_dir) is not None
    assert stacked.census(old) == stacked.census(run_dir)
    assert eps_study.disorder(old, run_geometry.of_run(old), 0.6) == eps_study.disorder(
        run_dir, run_geometry.of_run(run_dir), 0.6)


def test_the_postprocessing_follows_the_recorded_description_not_the_case(run_dir, tmp_path):
    moved = copy_run(run_dir, tmp_path / "moved")
    record = json.loads((moved / "run.json").read_text())
    # the girder where the case does not put it, and the water under another code: only the record says so
    x0, x1, y0, y1 = record[run_geometry.KEY]["girder_box"]
    record[run_geometry.KEY]["girder_box"] = [x0 - 0.1, x1 - 0.1, y0, y1]
    (moved / "run.json").write_text(json.dumps(record))
    diag = np.genfromtxt(run_dir / "diagnostics.csv", delimiter=",", names=True)
    assert plot_forces.front_arrival_time(moved) == diag["t"][np.argmax(diag["front_x"] >= x0 - 0.1)]
    assert plot_forces.front_arrival_time(moved) < plot_forces.front_arrival_time(run_dir)
    assert run_geometry.zoom_bounds(run_geometry.of_run(moved))[0] == pytest.approx(
        run_geometry.zoom_bounds(run_geometry.of_run(run_dir))[0] - 0.1)


def test_snapshot_reads_water_and_walls_of_the_layout(run_dir):
    times = output_times(run_dir)
    assert len(times) >= 3 and times == sorted(times)
    t, path = snapshots.output_files(run_dir)[-1]
    snap = snapshots.read_snapshot(path)
    assert snap["time"] == t and "girder" in snap["body_names"]
    assert len(snap["x"]) == len(snap["speed"]) > 100 and snap["speed"].max() > 0.1
    assert (snap["body"] == snap["body_names"].index("girder")).sum() == 4  # the girder's four faces


def test_animation_is_a_gif_with_one_frame_per_output(run_dir, tmp_path):
    out = tmp_path / "bore.gif"
    animate.main([str(run_dir), "--out", str(out), "--width", "500"])
    assert_picture(out)
    frames = frames_of(out)
    assert len(frames) == len(output_times(run_dir))
    assert not np.array_equal(frames[0], frames[-1])


def test_animate_runs_as_a_script(run_dir, tmp_path):
    out = tmp_path / "flume.gif"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1"}
    subprocess.run([sys.executable, str(ROOT / "postprocessing" / "animate.py"), str(run_dir), "--view", "flume",
                    "--every", "2", "--width", "400", "--out", str(out)], check=True, env=env, capture_output=True)
    assert len(frames_of(out)) == len(output_times(run_dir)[::2])
    assert_picture(out)


def front_reaches_girder(run_dir):
    """First diagnostics time with front_x at the girder's upstream face."""
    diag = np.genfromtxt(run_dir / "diagnostics.csv", delimiter=",", names=True)
    girder_x = json.loads((run_dir / "run.json").read_text())["case"]["geometry"]["girder_x"]
    return diag["t"][np.argmax(diag["front_x"] >= girder_x)]


def test_bore_arrival_and_peaks_of_the_average(run_dir):
    s = plot_forces.summarise_forces(run_dir)
    t, fx, fy = plot_forces.read_forces(run_dir)
    arrival = s["impact_time_s"]
    assert s["arrival_from"] == "force" and s["arrival_time_s"] == arrival
    assert abs(fx[t == arrival][0]) > plot_forces.IMPACT_FORCE
    assert np.mean(np.abs(fx[(t >= arrival) & (t <= arrival + plot_forces.CONTACT_WINDOW)])) > plot_forces.IMPACT_FORCE
    assert s["front_arrival_time_s"] == front_reaches_girder(run_dir)
    assert abs(s["front_arrival_time_s"] - arrival) < 0.05  # the front reaches the girder as the load starts
    average = plot_forces.centred_average(t, fx, 0.1)
    assert s["drag_avg_max"] == (pytest.approx(average.max()), pytest.approx(t[np.argmax(average)]))
    # with the velocity smoothing the small flume's drag still grows when the run ends at 0.7 s
    assert arrival < s["drag_avg_max"][1] <= t[-1]
    lift = plot_forces.centred_average(t, fy, 0.1)
    assert s["lift_avg_min"][0] == pytest.approx(lift.min()) and s["lift_avg_max"][0] == pytest.approx(lift.max())


def test_arrival_falls_back_on_the_surge_front(run_dir, tmp_path):
    run = copy_run(run_dir, tmp_path / "quiet")
    forces = np.genfromtxt(run / "forces.csv", delimiter=",", skip_header=1)
    forces[:, 1:] = 0.1  # below the threshold throughout
    header = (run / "forces.csv").read_text().splitlines()[0]
    np.savetxt(run / "forces.csv", forces, delimiter=",", header=header, comments="", fmt="%.9g")
    s = plot_forces.summarise_forces(run)
    assert s["impact_time_s"] is None and s["arrival_from"] == "front_x"
    assert s["arrival_time_s"] == front_reaches_girder(run)


def test_plot_forces_one_run_and_several(run_dir, tmp_path):
    one, several = tmp_path / "one.png", tmp_path / "several.png"
    plot_forces.main([str(run_dir), "--out", str(one)])
    plot_forces.main([str(run_dir), str(run_dir), "--out", str(several), "--window", "0.05"])
    assert_picture(one)
    assert_picture(several)


def test_report_links_every_image_it_names_and_each_exists(run_dir, tmp_path):
    run = copy_run(run_dir, tmp_path / "run")
    md, page = report.write_report(run, animation=True)
    text = md.read_text()
    linked = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    named = set(re.findall(r"[\w./-]+\.(?:png|gif)", text))
    assert set(linked) == named  # every image file the page mentions is embedded
    assert "forces.png" in linked and "animation_girder.gif" in linked
    # a flume and a girder view at the output nearest each default instant (arrival, force peaks, 1.6 s)
    shown = {t for t, _ in snapshots.nearest_outputs(snapshots.output_files(run),
                                                      report.default_times(plot_forces.summarise_forces(run)))}
    assert {p for p in linked if p.startswith("snapshots/")} == {
        f"snapshots/{snapshots.snapshot_name(t, v)}" for t in shown for v in ("flume", "girder")}
    for link in linked:
        assert not Path(link).is_absolute()
        assert_picture(md.parent / link)
    assert sorted(re.findall(r'<img src="([^"]+)"', page.read_text())) == sorted(linked)
    # the numbers it reports
    peak, when = plot_forces.summarise_forces(run)["drag_avg_max"]
    assert f"| {peak:.2f} |" in text and f"{when:.3f}" in text
    record = json.loads((run / "run.json").read_text())
    assert f"| ranks x Numba threads | {record['ranks']} x {record['numba_threads']} |" in text
    assert f"| steps | {record['steps']} |" in text


def test_readme_case_reference_is_the_generated_text():
    readme = (ROOT / "README.md").read_text()
    assert case_reference.section_of(readme) == case_reference.reference().strip("\n"), \
        "README.md is out of date: python postprocessing/case_reference.py --write README.md"


def _parser_keys(raw, section):
    """The keys the parser accepts in `section`, from its own unknown-key message."""
    raw = {k: dict(v) for k, v in raw.items()}
    raw.setdefault(section, {})["no_such_key"] = 1
    with pytest.raises(CaseError) as error:
        validate(raw)
    return set(re.search(r"known: (.*)$", str(error.value)).group(1).split(", "))


def test_readme_lists_every_key_the_parser_accepts():
    readme = case_reference.section_of((ROOT / "README.md").read_text())
    listed = {}
    for heading, body in re.findall(r"^### (.+?)\n(.*?)(?=^### |\Z)", readme, flags=re.M | re.S):
        listed[heading] = set(re.findall(r"^\| `(\w+)` \|", body, flags=re.M))
    minimal = {"case": {"name": "x"}, "sph": {"spacing": 0.01}, "time": {"end_time": 1.0}}
    tank = {"type": "tank", "length": 1.0, "wall_height": 0.5, "water_length": 0.5, "water_height": 0.2}
    with pytest.raises(CaseError) as error:
        validate({**minimal, "no_such_section": {}, "geometry": tank})
    sections = re.search(r"known: (.*)$", str(error.value)).group(1).split(", ")
    with pytest.raises(CaseError) as error:
        validate({**minimal, "geometry": {"type": "no_such_type"}})
    types = re.findall(r"'(\w+)'", str(error.value).split("must be one of", 1)[1])
    assert set(types) == {"tank", "flume"}
    for kind in types:
        geometry = tank if kind == "tank" else {"type": "flume"}
        assert listed.get(f'[geometry] with type = "{kind}"') == _parser_keys({**minimal, "geometry": geometry},
                                                                              "geometry")
    for section in sections:
        if section not in ("geometry", "gauges"):
            assert listed.get(f"[{section}]") == _parser_keys({**minimal, "geometry": tank}, section), section
    with pytest.raises(CaseError) as error:
        validate({**minimal, "geometry": tank, "gauges": [{"name": "g", "kind": "no_such_kind"}]})
    kinds = re.findall(r"'(\w+)'", str(error.value).split("must be one of", 1)[1])
    assert {"pressure", "velocity", "level", "pressure_array"} <= set(kinds)
    for kind in kinds:
        with pytest.raises(CaseError) as error:
            validate({**minimal, "geometry": tank, "gauges": [{"name": "g", "kind": kind, "no_such_key": 1}]})
        accepted = set(re.search(r"known: (.*)$", str(error.value)).group(1).split(", "))
        assert listed.get(f'[[gauges]] with kind = "{kind}"') == accepted, kind
    assert len(listed) == len(sections) - 2 + len(types) + len(kinds)


def test_case_reference_write_replaces_only_the_marked_text(tmp_path):
    path = tmp_path / "README.md"
    path.write_text(f"# title\nbefore\n{case_reference.START}\nold text\n{case_reference.END}\nafter\n")
    case_reference.main(["--write", str(path)])
    text = path.read_text()
    assert text.startswith("# title\nbefore\n") and text.endswith(f"{case_reference.END}\nafter\n")
    assert "old text" not in text and "| `xsph_eps` |" in text
    result = subprocess.run([sys.executable, str(ROOT / "postprocessing" / "case_reference.py"), "--check",
                             str(path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    path.write_text(text.replace("| `xsph_eps` |", "| `eps` |"))
    assert case_reference.main(["--check", str(path)]) == 1


PVBATCH = shutil.which("pvbatch", path="/usr/bin:/bin")


@pytest.mark.skipif(PVBATCH is None, reason="no ParaView (pvbatch)")
def test_paraview_reads_the_pvd_series_and_selects_the_water(run_dir):
    result = subprocess.run([PVBATCH, str(ROOT / "postprocessing" / "paraview_open.py"), str(run_dir), "--count"],
                            env={**os.environ, "PATH": "/usr/bin:/bin"}, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    counts = [(float(t), int(n)) for t, n in re.findall(r"t = (\S+) s: (\d+) water", result.stdout)]
    expected = [(t, len(snapshots.read_snapshot(p)["x"])) for t, p in snapshots.output_files(run_dir)]
    assert [n for _, n in counts] == [n for _, n in expected]
    assert [t for t, _ in counts] == pytest.approx([t for t, _ in expected], abs=1e-9)  # .pvd times are rounded


XVFB = shutil.which("Xvfb", path="/usr/bin:/bin")


@pytest.fixture(scope="module")
def x_display(tmp_path_factory):
    """The X display ParaView renders through: the session's own, or a private Xvfb server for this module."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    # pvbatch connects to the display more than once; an X server resets when its last client leaves, and a
    # connection made during the reset fails ("bad X server connection": one CI run, and 6 of 12 screenshots under
    # xvfb-run -a here), hence -noreset (0 of 16). -displayfd lets the server bind a free display and tell its
    # number once it listens, so no lock file of an earlier server is in the way.
    log = tmp_path_factory.mktemp("xvfb") / "xvfb.log"
    ready_read, ready_write = os.pipe()
    with open(log, "w") as server_log:
        server = subprocess.Popen([XVFB, "-displayfd", str(ready_write), "-nolisten", "tcp", "-noreset",
                                   "-screen", "0", "1280x1024x24"],
                                  pass_fds=(ready_write,), stdout=server_log, stderr=server_log)
    os.close(ready_write)
    with os.fdopen(ready_read) as ready:
        number = ready.readline().strip() if select.select([ready], [], [], 60)[0] else ""
    try:
        assert number.isdigit(), (f"Xvfb did not start within 60 s (exit code {server.poll()}): "
                                  f"{log.read_text()[-2000:]}")
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=30)


@pytest.mark.skipif(PVBATCH is None or not (os.environ.get("DISPLAY") or XVFB),
                    reason="needs ParaView (pvbatch) and an X display or Xvfb (Debian's build renders through X; "
                           ".ci/run installs paraview and xvfb)")
@pytest.mark.parametrize("view", ["flume", "girder"])
def test_paraview_screenshot(run_dir, tmp_path, view, x_display):
    out = tmp_path / "paraview.png"
    done = subprocess.run([PVBATCH, str(ROOT / "postprocessing" / "paraview_open.py"), str(run_dir),
                           "--time", "0.5", "--view", view, "--screenshot", str(out)],
                          env={**os.environ, "PATH": "/usr/bin:/bin", "DISPLAY": x_display},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert_picture(out)
    # the camera is placed on the flow: most of the picture's rows carry something besides background
    pixels = frames_of(out)[0]
    drawn_rows = np.count_nonzero((pixels < 250).any(axis=2).any(axis=1))
    assert drawn_rows > 0.3 * pixels.shape[0]


def test_nearest_neighbour_disorder_is_zero_on_a_lattice_and_large_for_random_points():
    ix, iy = np.meshgrid(np.arange(20), np.arange(20))
    d = eps_study.nearest_neighbour_distances(0.005 * ix.ravel(), 0.005 * iy.ravel())
    assert d == pytest.approx(np.full(400, 0.005))
    rng = np.random.default_rng(0)
    d = eps_study.nearest_neighbour_distances(rng.uniform(0, 1, 2000), rng.uniform(0, 1, 2000))
    # Poisson points in 2-D: nearest-neighbour distances have a coefficient of variation of 0.52
    assert d.std() / d.mean() == pytest.approx(0.52, abs=0.04)


def test_eps_study_measures_agree_with_the_run_files(run_dir, tmp_path, capsys):
    row = eps_study.summarise(run_dir, disorder_time=0.6)
    forces = plot_forces.summarise_forces(run_dir)
    assert row["impact_s"] == forces["impact_time_s"]
    assert row["drag_peak"] == pytest.approx(forces["drag_avg_max"][0])
    assert row["lift_max_t"] == pytest.approx(forces["lift_avg_max"][1])
    record = json.loads((run_dir / "run.json").read_text())
    assert row["eps_applied"] == record["xsph"]["eps_applied_per_step"][1] and row["xsph"] == "velocity"
    diag = np.genfromtxt(run_dir / "diagnostics.csv", delimiter=",", names=True)
    before = (diag["t"] >= row["impact_s"] - 0.2) & (diag["t"] <= row["impact_s"])
    assert row["speed_before_impact"] == diag["max_speed"][before].max()
    assert 0.0 < row["disorder_cv"] < 0.6 and row["disorder_n"] > 10 and row["disorder_t"] == pytest.approx(0.6)
    eps_study.main(["table", str(run_dir), str(run_dir), "--markdown", "--json", str(tmp_path / "rows.json"),
                    "--disorder-time", "0.6"])
    out = capsys.readouterr().out
    assert out.count("| dx [mm] |") == 1 and len(out.splitlines()) == 4  # header, rule, two rows
    assert len(json.loads((tmp_path / "rows.json").read_text())) == 2
    eps_study.main(["spread", str(run_dir), str(run_dir)])
    spread = capsys.readouterr().out
    assert f"| drag_peak | 2 | {row['drag_peak']:.4g} | 0 |" in spread
    # the same run without its particle files: no disorder, unless an earlier table recorded it
    bare = tmp_path / run_dir.name
    bare.mkdir()
    for name in ("forces.csv", "diagnostics.csv", "run.json"):
        shutil.copy(run_dir / name, bare / name)
    assert math.isnan(eps_study.summarise(bare, 0.6)["disorder_cv"])
    assert eps_study.summarise(bare, 0.6, {row["run"]: row})["disorder_cv"] == row["disorder_cv"]
    eps_study.main(["forces", str(run_dir), "--out", str(tmp_path / "eps")])
    eps_study.main(["snapshots", str(run_dir), str(run_dir), "--time", "0.6", "--out", str(tmp_path / "snap.png")])
    eps_study.main(["convergence", "--literal", str(run_dir), "--scaled", str(run_dir),
                    "--out", str(tmp_path / "c.png")])
    for name in ("eps_drag.png", "eps_lift.png", "snap.png", "c.png"):
        assert_picture(tmp_path / name)


def test_the_centred_average_does_not_sag_at_the_ends():
    t = np.arange(0.0, 1.0, 0.001)
    assert plot_forces.centred_average(t, np.full(len(t), 2.0), 0.1) == pytest.approx(np.full(len(t), 2.0))
    ramp = plot_forces.centred_average(t, t, 0.1)
    assert ramp[500] == pytest.approx(t[500], abs=1e-3) and ramp[0] == pytest.approx(t[:50].mean(), abs=1e-3)


def test_impact_skips_a_lone_particle_ahead_of_the_bore():
    # the main job's rerun: one water particle touched the girder at 0.868 s (a 1 ms spike), the bore at 1.291 s
    t = np.arange(0.0, 2.0, 1e-3)
    fx = np.where(t >= 1.291, 30.0 * (1.0 - np.exp(-(t - 1.291) / 0.05)), 0.0)
    fx[868] = 16.0
    assert plot_forces.impact_time(t, fx) == pytest.approx(1.292)
    fx[868:880] = 16.0  # 12 ms of contact average 1.9 N/m over the next 0.1 s: contact, not a lone particle
    assert plot_forces.impact_time(t, fx) == pytest.approx(0.868)
    assert plot_forces.impact_time(t, np.zeros_like(t)) is None


def test_suction_reads_the_lift_and_the_underside_pressure_of_the_run(run_dir, tmp_path):
    row = suction.summarise(run_dir, "under", after=0.3)
    t, _, fy = plot_forces.read_forces(run_dir)
    impact = plot_forces.summarise_forces(run_dir)["impact_time_s"]
    assert row["impact_s"] == impact
    lift = plot_forces.centred_average(t, fy, 0.1)
    soon = (t >= impact) & (t <= impact + 0.3)
    assert row["lift_min_after"] == pytest.approx(lift[soon].min())
    tp, p = suction.read_array(run_dir, "under")
    assert p.shape[1] == 5
    wet = np.isfinite(p).sum(axis=1)
    mean = np.where(wet > 0, np.where(np.isfinite(p), p, 0.0).sum(axis=1) / np.maximum(wet, 1), 0.0)
    smoothed = plot_forces.centred_average(tp, mean, suction.PRESSURE_WINDOW)
    assert row["p_mean_min"] == pytest.approx(smoothed[tp >= impact].min())
    assert row["p_lowest_min"] <= row["p_mean_min"]
    drag = plot_forces.read_forces(run_dir)[1]
    after = t >= impact
    assert row["drag_noise"] == pytest.approx(np.std((drag - plot_forces.centred_average(t, drag, 0.1))[after]))
    assert row["lift_noise"] == pytest.approx(np.std((fy - lift)[after])) and row["lift_noise"] > 0.0
    with pytest.raises(KeyError, match="no pressure array 'missing'"):
        suction.read_array(run_dir, "missing")
    out = tmp_path / "lift.png"
    suction.main([str(run_dir), str(run_dir), "--array", "under", "--out", str(out)])
    assert Image.open(out).size[0] > 500
    # a run from before the girder cases had the array is read and drawn by its lift alone
    bare = suction.summarise(run_dir, "missing", after=0.3)
    assert bare["tp"] is None and "p_mean_min" not in bare
    assert (bare["lift_min_after"], bare["drag_noise"]) == (row["lift_min_after"], row["drag_noise"])
    suction.main([str(run_dir), str(run_dir), "--array", "missing", "--out", str(tmp_path / "bare.png")])
    assert Image.open(tmp_path / "bare.png").size[0] > 500


def test_stacked_particles_are_those_within_the_radius_of_another_and_a_run_is_counted_per_file(run_dir, capsys):
    ix, iy = np.meshgrid(np.arange(10), np.arange(10))
    x, y = 0.01 * ix.ravel(), 0.01 * iy.ravel()
    x, y = np.append(x, [0.0203, 0.05]), np.append(y, [0.0301, 0.0500])  # one near (2, 3), one on (5, 5)
    mask = stacked.stacked(x, y, 0.001)
    assert sorted(np.flatnonzero(mask)) == [32, 55, 100, 101]
    rows = stacked.census(run_dir)
    assert len(rows) == len(output_times(run_dir)) and rows[0][1] == 0  # the initial lattice has none
    assert all(0 <= near <= count for _, count, near in rows)
    stacked.main([str(run_dir), "--every", "2"])
    assert capsys.readouterr().out.count("within 0.1 spacing of another") == len(rows[::2])


@pytest.mark.parametrize("sph, words", [
    ({"scheme": "paper"}, "(eps = 0.01, dx = 10 mm)"),
    ({"scheme": "modern", "shifting": "fickian", "shifting_concentration": 0.98},
     "(eps = 0.01, dx = 10 mm, modern scheme, shifting where C >= 0.98)"),
    ({"scheme": "modern"}, "(eps = 0.01, dx = 10 mm, modern scheme)"),
    ({"scheme": "modern", "shifting": "fickian", "shifting_surface": 1.5},
     "(eps = 0.01, dx = 10 mm, modern scheme, shifting where div r >= 1.5)"),
    ({"scheme": "paper", "shifting": "none", "shifting_concentration": 0.98}, "(eps = 0.01, dx = 10 mm)"),
])
def test_a_runs_label_names_its_scheme_and_its_shifting_rule(tmp_path, sph, words):
    case = {"case": {"name": "girder_coarse"}, "sph": {"xsph_eps": 0.01, "spacing": 0.01, **sph}}
    (tmp_path / "run.json").write_text(json.dumps({"case": case}))
    assert plot_forces.label_of(tmp_path) == f"girder_coarse {words}"
