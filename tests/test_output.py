"""Particle files, VTK series, checkpoints and restarts, on two ranks where it matters."""
import json
import os
import re
import shutil
import signal
import subprocess
import time
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers import TANK, merged, mpirun, parsph_command, run_parsph, toml_text
from parsph import __version__
from parsph.hdf5io import read_attrs, read_fields, read_group

pytestmark = pytest.mark.mpi

DAM_BREAK = merged(TANK, case={"name": "output"}, geometry={"length": 0.4, "water_length": 0.1},
                   sph={"spacing": 0.004}, time={"end_time": 0.1},
                   output={"particles_interval": 0.02, "diagnostics_interval": 0.002})
STATE = ("x", "y", "vx", "vy", "rho", "p")


def write_case(folder, raw):
    path = Path(folder) / "case.toml"
    path.write_text(toml_text(raw))
    return path


def sorted_by_gid(fields):
    order = np.argsort(fields["gid"])
    return {name: values[order] for name, values in fields.items()}


def assert_same_state(a, b, rel):
    a, b = sorted_by_gid(a), sorted_by_gid(b)
    assert np.array_equal(a["gid"], b["gid"])
    for name in STATE:
        assert np.max(np.abs(a[name] - b[name])) <= rel * np.max(np.abs(a[name])), name


@pytest.fixture(scope="module")
def two_rank_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    run_parsph(2, "run", write_case(folder, DAM_BREAK), "--out", folder / "out", "--quiet")
    return folder / "out"


@pytest.mark.parametrize("cuts", [[], [10.0]], ids=["balanced", "rank 1 empty"])
def test_what_two_ranks_write_reads_back_as_the_gathered_state_in_both_modes(tmp_path, cuts):
    case = merged(DAM_BREAK, parallel={"cuts": cuts})
    done = mpirun(2, "write_particles.py", json.dumps(case), 50, tmp_path)
    assert done.returncode == 0, done.stderr
    state = dict(np.load(tmp_path / "state.npz"))
    counts = state.pop("counts")
    assert (counts[1] == 0) == bool(cuts)
    modes = ["mpio", "gather"] if h5py.get_config().mpi else ["gather"]
    for mode in modes:
        path = tmp_path / mode / "particles" / "particles_000000.h5"
        written = read_fields(path)
        for name in written:
            assert np.array_equal(written[name], state[name]), (mode, name)  # rank 0's rows, then rank 1's
        attrs = read_attrs(path)
        assert attrs["hdf5_mode"] == mode and attrs["ranks"] == 2 and attrs["step"] == 50
        assert attrs["time"] == state["time"] and list(attrs["rank_counts"]) == list(counts)
    assert "mpio" in modes, "h5py is not an MPI build: run_scripts/setup_env.sh builds one"


def test_every_file_carries_the_case_version_ranks_step_and_time(two_rank_run):
    files = sorted((two_rank_run / "particles").glob("particles_*.h5"))
    assert len(files) == 6  # t = 0, 0.02, ..., 0.1
    for index, path in enumerate(files):
        attrs = read_attrs(path)
        assert attrs["parsph_version"] == __version__ and attrs["ranks"] == 2
        assert attrs["time"] == pytest.approx(0.02 * index, abs=1e-12)
        assert json.loads(attrs["case"])["sph"]["spacing"] == 0.004
    assert read_attrs(files[-1])["step"] == json.loads((two_rank_run / "run.json").read_text())["steps"]
    with h5py.File(two_rank_run / "series.h5") as f:
        diagnostics = np.genfromtxt(two_rank_run / "diagnostics.csv", delimiter=",", names=True)
        assert np.array_equal(f["diagnostics/t"][()], diagnostics["t"])
        assert f["diagnostics/mass"].attrs["unit"] == "kg/m"
    assert not list(two_rank_run.rglob("*.tmp"))


def test_the_particle_series_opens_in_vtk_with_every_step_and_array(two_rank_run):
    import pyvista
    reader = pyvista.get_reader(str(two_rank_run / "particles.pvd"))
    files = sorted((two_rank_run / "particles").glob("particles_*.h5"))
    assert reader.time_values == pytest.approx([read_attrs(f)["time"] for f in files], abs=1e-9)
    for time_value, path in zip(reader.time_values, files):
        reader.set_active_time_value(time_value)
        mesh = reader.read()[0]
        fields = read_fields(path)
        assert mesh.n_points == len(fields["x"])
        for name in ("velocity", "speed", "pressure", "density", "kind", "gid"):
            assert name in mesh.point_data, name
        order = np.argsort(mesh.point_data["gid"])
        speed = np.hypot(fields["vx"], fields["vy"])[np.argsort(fields["gid"])]
        assert np.allclose(mesh.point_data["speed"][order], speed)
    walls = pyvista.get_reader(str(two_rank_run / "walls.pvd"))
    walls.set_active_time_value(walls.time_values[-1])
    outline = walls.read()[0]
    assert outline.n_cells == 3 and "body" in outline.cell_data  # the tank's floor and two walls


def test_export_rebuilds_the_vtk_files_from_the_hdf5_files(two_rank_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(two_rank_run / "particles", copy / "particles")
    done = subprocess.run(parsph_command(1, "export", copy), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (copy / "particles.pvd").read_text() == (two_rank_run / "particles.pvd").read_text()
    for original in (two_rank_run / "vtk").glob("*.vtu"):
        assert (copy / "vtk" / original.name).read_bytes() == original.read_bytes()
    for collection in ("particles.xdmf", "walls.xdmf"):  # the run's own, rewritten at every output
        assert (copy / collection).read_text() == (two_rank_run / collection).read_text()


def test_paraview_itself_opens_the_run(two_rank_run):
    pvbatch = shutil.which("pvbatch", path="/usr/bin:/bin")
    if pvbatch is None:
        pytest.skip("ParaView's pvbatch is not installed (Debian: apt-get install paraview python3-paraview; "
                    ".ci/run installs it)")
    script = Path(__file__).parent / "paraview_reads_run.py"
    done = subprocess.run([pvbatch, str(script), str(two_rank_run)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    files = sorted((two_rank_run / "particles").glob("particles_*.h5"))
    assert seen["times"] == pytest.approx([read_attrs(f)["time"] for f in files], abs=1e-9)
    assert seen["points"] == [len(read_fields(f, ["x"])["x"]) for f in files]
    assert {"velocity", "speed", "pressure", "density", "kind", "gid"} <= set(seen["arrays"])


def xdmf_steps(path):
    """[(time, grid element)] of an XDMF temporal collection, and every HDF5 reference under it as
    (file, dataset, dimensions)."""
    collection = ElementTree.parse(path).getroot().find("Domain/Grid")
    assert collection.get("GridType") == "Collection" and collection.get("CollectionType") == "Temporal"
    steps = []
    for grid in collection.findall("Grid"):
        references = []
        for item in grid.iter("DataItem"):
            if item.get("Format") == "HDF":
                file, dataset = item.text.strip().split(":/")
                references.append((file, dataset, tuple(int(d) for d in item.get("Dimensions").split())))
        steps.append((float(grid.find("Time").get("Value")), grid, references))
    return steps


def test_the_xdmf_collections_list_every_particle_file_with_its_time_and_sizes(two_rank_run):
    files = sorted((two_rank_run / "particles").glob("particles_*.h5"))
    particles, walls = xdmf_steps(two_rank_run / "particles.xdmf"), xdmf_steps(two_rank_run / "walls.xdmf")
    assert len(particles) == len(walls) == len(files) == 6
    for path, (step_time, grid, references), (wall_time, wall_grid, wall_references) in zip(files, particles, walls):
        assert step_time == wall_time == read_attrs(path)["time"]  # the same float, not a rounding of it
        assert {file for file, _, _ in references + wall_references} == {f"particles/{path.name}"}  # relative
        with h5py.File(two_rank_run / references[0][0], "r") as f:
            for _, dataset, dimensions in references + wall_references:
                assert dimensions == f[dataset].shape, dataset
            n, segments = len(f["x"]), len(f["walls/body"])
        assert {dataset for _, dataset, _ in references} == {"x", "y", "vx", "vy", "p", "rho", "kind", "gid"}
        topology = grid.find("Topology")
        assert topology.get("TopologyType") == "Polyvertex" and int(topology.get("NumberOfElements")) == n
        assert grid.find("Geometry").get("GeometryType") == "X_Y"
        assert [a.get("Name") for a in grid.findall("Attribute")] == ["velocity", "speed", "pressure", "density",
                                                                      "kind", "gid"]
        topology = wall_grid.find("Topology")
        assert topology.get("TopologyType") == "Polyline" and int(topology.get("NumberOfElements")) == segments
        connectivity = [int(v) for v in topology.find("DataItem").text.split()]
        assert connectivity == [v for i in range(segments) for v in (i, segments + i)]


def test_paraview_reads_the_hdf5_files_through_the_xdmf_collections_of_a_moved_run(two_rank_run, tmp_path):
    pvbatch = shutil.which("pvbatch", path="/usr/bin:/bin")
    if pvbatch is None:
        pytest.skip("ParaView's pvbatch is not installed (Debian: apt-get install paraview python3-paraview; "
                    ".ci/run installs it)")
    moved = tmp_path / "moved run"  # the paths in the collections are relative: a copied folder still opens
    shutil.copytree(two_rank_run / "particles", moved / "particles")
    for collection in ("particles.xdmf", "walls.xdmf"):
        shutil.copy(two_rank_run / collection, moved)
    script = Path(__file__).parent / "paraview_reads_xdmf.py"
    done = subprocess.run([pvbatch, str(script), str(moved)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PATH": "/usr/bin:/bin"}, cwd="/")
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    files = sorted((moved / "particles").glob("particles_*.h5"))
    assert [s["time"] for s in seen["particles"]] == [read_attrs(f)["time"] for f in files]
    assert [s["time"] for s in seen["walls"]] == [read_attrs(f)["time"] for f in files]
    moving = 0
    for path, particles, walls in zip(files, seen["particles"], seen["walls"]):
        fields = read_fields(path)
        n = len(fields["x"])
        assert particles["points"] == particles["cells"] == n and particles["cell_points"] == [1]
        assert particles["bounds"] == pytest.approx([fields["x"].min(), fields["x"].max(), fields["y"].min(),
                                                     fields["y"].max(), 0.0, 0.0], abs=1e-15)
        arrays = particles["point_arrays"]
        expected = {"speed": [np.hypot(fields["vx"], fields["vy"])], "pressure": [fields["p"]],
                    "density": [fields["rho"]], "kind": [fields["kind"]], "gid": [fields["gid"]],
                    "velocity": [fields["vx"], fields["vy"], np.zeros(n)]}
        assert set(arrays) == set(expected)
        for name, components in expected.items():
            assert arrays[name]["components"] == len(components), name
            for c, values in enumerate(components):
                assert arrays[name]["range"][c] == pytest.approx([values.min(), values.max()], rel=1e-12,
                                                                 abs=1e-300), name
                assert arrays[name]["sum"][c] == pytest.approx(values.astype(float).sum(), rel=1e-9, abs=1e-12), name
        moving += arrays["speed"]["range"][0][1] > 0
        wall = read_group(path, "walls")
        segments = len(wall["body"])
        assert walls["cells"] == segments and walls["points"] == 2 * segments and walls["cell_points"] == [2]
        corners = np.vstack([wall["start"], wall["end"]])
        assert walls["bounds"] == pytest.approx([corners[:, 0].min(), corners[:, 0].max(), corners[:, 1].min(),
                                                 corners[:, 1].max(), 0.0, 0.0], abs=1e-15)
        assert walls["cell_arrays"]["body"]["range"][0] == [wall["body"].min(), wall["body"].max()]
    assert moving >= 5  # the dam break: every output after the first has moving water, so the arrays change


def test_paraview_open_counts_the_water_through_the_xdmf_collections(two_rank_run, tmp_path):
    pvbatch = shutil.which("pvbatch", path="/usr/bin:/bin")
    if pvbatch is None:
        pytest.skip("ParaView's pvbatch is not installed (Debian: apt-get install paraview python3-paraview; "
                    ".ci/run installs it)")
    hdf5_only = tmp_path / "hdf5 only"  # what a run with [output] vtk = false leaves: no .pvd
    shutil.copytree(two_rank_run / "particles", hdf5_only / "particles")
    for collection in ("particles.xdmf", "walls.xdmf"):
        shutil.copy(two_rank_run / collection, hdf5_only)
    files = sorted((two_rank_run / "particles").glob("particles_*.h5"))
    expected = [(read_attrs(f)["time"], int(np.count_nonzero(read_fields(f, ["kind"])["kind"] == 0))) for f in files]
    script = Path(__file__).parents[1] / "postprocessing" / "paraview_open.py"
    for arguments in ([two_rank_run, "--xdmf"], [hdf5_only]):  # asked for, and the fallback without a .pvd
        done = subprocess.run([pvbatch, str(script), *map(str, arguments), "--count"], capture_output=True,
                              text=True, timeout=300, env={**os.environ, "PATH": "/usr/bin:/bin"})
        assert done.returncode == 0, done.stderr
        counts = [(float(t), int(n)) for t, n in re.findall(r"t = (\S+) s: (\d+) water", done.stdout)]
        assert [n for _, n in counts] == [n for _, n in expected] and expected[0][1] > 0
        assert [t for t, _ in counts] == pytest.approx([t for t, _ in expected], abs=1e-9)  # printed with 9 digits


def test_the_xdmf_collection_of_a_restarted_run_keeps_the_files_before_its_checkpoint(tmp_path):
    # one rank, 150 particles, vtk off: the XDMF collections are then a run's only way into ParaView
    case = write_case(tmp_path, merged(TANK, geometry={"water_length": 0.1}, sph={"spacing": 0.01},
                                       time={"end_time": 0.02}, output={
                                           "particles_interval": 0.005, "checkpoint_interval": 50,
                                           "checkpoint_keep": 10, "vtk": False}))
    out = tmp_path / "out"
    run_parsph(1, "run", case, "--out", out, "--quiet")
    assert not (out / "particles.pvd").exists()
    whole = (out / "particles.xdmf").read_text(), (out / "walls.xdmf").read_text()
    files = sorted((out / "particles").glob("particles_*.h5"))
    assert [t for t, _, _ in xdmf_steps(out / "particles.xdmf")] == [read_attrs(f)["time"] for f in files]
    first = sorted((out / "checkpoints").glob("checkpoint_*.h5"))[0]
    assert 0.005 < read_attrs(first)["time"] < 0.01  # two particle files before it, three after
    run_parsph(1, "restart", first, "--quiet")
    assert ((out / "particles.xdmf").read_text(), (out / "walls.xdmf").read_text()) == whole
    assert not list(out.glob("*.tmp"))


def start_run(args, **popen):
    return subprocess.Popen(parsph_command(2, *args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **popen)


def wait_for(predicate, process, timeout=120):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert process.poll() is None, "the run ended before it could be stopped: " + process.stderr.read()
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """An uninterrupted 2-rank run, and the same run stopped by SIGTERM after its first checkpoint."""
    folder = tmp_path_factory.mktemp("restart")
    case = write_case(folder, merged(DAM_BREAK, time={"end_time": 0.3}, output={
        "particles_interval": 0.05, "checkpoint_interval": 100, "checkpoint_keep": 1000, "vtk": False}))
    run_parsph(2, "run", case, "--out", folder / "whole", "--quiet")
    stopped = folder / "stopped"
    process = start_run(["run", case, "--out", stopped, "--quiet"])
    wait_for(lambda: list((stopped / "checkpoints").glob("checkpoint_*.h5")), process)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr
    return folder / "whole", stopped, stderr


def test_sigterm_writes_a_checkpoint_and_stops_cleanly(interrupted):
    whole, stopped, stderr = interrupted
    record = json.loads((stopped / "run.json").read_text())
    assert record["status"] == "interrupted" and 0.0 < record["time"] < 0.3
    newest = sorted((stopped / "checkpoints").glob("*.h5"))[-1]
    assert read_attrs(newest)["step"] == record["steps"]
    assert "SIGTERM received" in stderr and f"parsph restart {newest}" in stderr


def test_a_restart_on_the_same_ranks_continues_the_run_to_round_off(interrupted):
    whole, stopped, _ = interrupted
    newest = sorted((stopped / "checkpoints").glob("*.h5"))[-1]
    run_parsph(2, "restart", newest, "--quiet")
    assert json.loads((stopped / "run.json").read_text())["status"] == "completed"
    final = sorted((whole / "particles").glob("*.h5"))[-1].name
    assert_same_state(read_fields(whole / "particles" / final), read_fields(stopped / "particles" / final), 1e-12)
    for series in ("diagnostics.csv", "series.h5"):
        assert (stopped / series).exists()
    assert (stopped / "diagnostics.csv").read_text() == (whole / "diagnostics.csv").read_text()


def test_a_restart_on_one_rank_continues_the_two_rank_run(interrupted, tmp_path):
    # to t = 0.05 s only: later the splash amplifies round-off, and 1- and 2-rank runs part (1e-5 m by 0.15 s)
    whole, stopped, _ = interrupted
    first = sorted((stopped / "checkpoints").glob("*.h5"))[0]
    assert read_attrs(first)["time"] < 0.05
    run_parsph(1, "restart", first, "--out", tmp_path, "--set", "time.end_time=0.05", "--set", "output.vtk=true",
               "--quiet")
    final = "particles_000001.h5"
    assert read_attrs(tmp_path / "particles" / final)["ranks"] == 1
    assert read_attrs(tmp_path / "particles" / final)["time"] == pytest.approx(0.05, abs=1e-12)
    assert_same_state(read_fields(whole / "particles" / final), read_fields(tmp_path / "particles" / final), 1e-9)
    listed = [d.attrib["file"] for d in ElementTree.parse(tmp_path / "particles.pvd").getroot().iter("DataSet")]
    assert listed == ["vtk/particles_000001.vtu"]  # the steps written in the new folder only


def test_a_job_killed_mid_run_leaves_its_earlier_outputs_whole(tmp_path):
    case = write_case(tmp_path, merged(DAM_BREAK, time={"end_time": 5.0}, output={"particles_interval": 0.002}))
    out = tmp_path / "out"
    process = start_run(["run", case, "--out", out, "--quiet"], start_new_session=True)
    # rank 0 converts a particle file to VTK before the run goes on, so the 9th file means the 8th is listed
    wait_for(lambda: len(list((out / "particles").glob("*.h5"))) >= 9, process)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=60)
    files = sorted((out / "particles").glob("particles_*.h5"))
    assert len(files) >= 8
    for path in files:
        assert len(read_fields(path, ["x"])["x"]) == sum(read_attrs(path)["rank_counts"])
    listed = [out / d.attrib["file"] for d in ElementTree.parse(out / "particles.pvd").getroot().iter("DataSet")]
    assert len(listed) >= 8 and all(path.exists() for path in listed)


def test_restart_from_a_file_that_is_not_a_checkpoint_names_it(two_rank_run):
    particles = sorted((two_rank_run / "particles").glob("*.h5"))[0]
    done = subprocess.run(parsph_command(1, "restart", particles), capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "not a parsph checkpoint" in done.stderr and str(particles) in done.stderr


@pytest.mark.skipif(not h5py.get_config().mpi, reason="needs h5py built against MPI HDF5")
def test_mpio_files_take_rank_0s_attributes_when_ranks_disagree(tmp_path):
    # parallel HDF5 needs the same metadata from every rank; per-rank values once hung both ranks in H5Fclose
    done = mpirun(2, "rank_attributes.py", tmp_path / "f.h5", timeout=120)
    assert done.returncode == 0, done.stderr
    with h5py.File(tmp_path / "f.h5.19", "r") as f:
        assert f.attrs["wall_seconds"] == 1.0 and f.attrs["plugins"] == "{" + "x" * 19000 + "}"
        assert f["x"][...].tolist() == [0.0, 1.0, 2.0, 0.0, 1.0, 2.0, 3.0]


def test_writing_into_a_vanished_folder_names_it(tmp_path):
    from mpi4py import MPI

    from parsph.hdf5io import write_particles
    gone = tmp_path / "run" / "checkpoints"
    with pytest.raises(FileNotFoundError, match=r"the output folder .*run/checkpoints is gone"):
        write_particles(gone / "checkpoint_000000001.h5", MPI.COMM_SELF, "gather", {"x": np.zeros(3)}, {})
