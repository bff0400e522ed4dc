"""Particle files, VTK series, checkpoints and restarts, on two ranks where it matters."""
import json
import math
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


@pytest.fixture(scope="module")
def rank_0_empty_run(tmp_path_factory):
    """Two ranks with every particle on rank 1 (the cut left of the tank), three particle files."""
    folder = tmp_path_factory.mktemp("rank_0_empty")
    case = merged(DAM_BREAK, time={"end_time": 0.04}, parallel={"cuts": [-1.0]})
    run_parsph(2, "run", write_case(folder, case), "--out", folder / "out", "--quiet")
    return folder / "out"


RUNS = pytest.mark.parametrize("run", ["two_rank_run", "rank_0_empty_run"], ids=["balanced", "rank 0 empty"])


def pvbatch_or_skip():
    pvbatch = shutil.which("pvbatch", path="/usr/bin:/bin")
    if pvbatch is None:
        pytest.skip("ParaView's pvbatch is not installed (Debian: apt-get install paraview python3-paraview; "
                    ".ci/run installs it)")
    return pvbatch


def pvd_entries(path):
    """The (time, file) entries of a .pvd series, the file as written (relative to its folder)."""
    return [(float(d.attrib["timestep"]), d.attrib["file"]) for d in ElementTree.parse(path).getroot().iter("DataSet")]


def pvd_files(path):
    return [file for _, file in pvd_entries(path)]


def listed_pieces(path):
    """The piece files a .pvtp lists, as written (relative to its folder)."""
    return [piece.attrib["Source"] for piece in ElementTree.parse(path).getroot().iter("Piece")]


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


@RUNS
def test_each_rank_with_particles_writes_a_piece_and_a_pvtp_lists_them(run, request):
    import pyvista
    run = request.getfixturevalue(run)
    files = sorted((run / "particles").glob("particles_*.h5"))
    assert len(files) >= 3 and pvd_files(run / "particles.pvd") == [f"vtk/{f.stem}.pvtp" for f in files]
    for path in files:
        counts = read_attrs(path)["rank_counts"]
        pieces = listed_pieces(run / "vtk" / f"{path.stem}.pvtp")
        assert pieces == [f"{path.stem}_p{rank:04d}.vtp" for rank, count in enumerate(counts) if count]
        assert sorted(p.name for p in (run / "vtk").glob(f"{path.stem}_*")) == pieces  # an empty rank writes none
        meshes = [pyvista.read(run / "vtk" / piece) for piece in pieces]
        assert [mesh.n_points for mesh in meshes] == [count for count in counts if count]
        fields = read_fields(path, ["gid", "p"])
        assert sum(int(mesh.point_data["gid"].sum()) for mesh in meshes) == int(fields["gid"].sum())
        assert math.fsum(np.concatenate([mesh.point_data["pressure"] for mesh in meshes])) == math.fsum(fields["p"])
        assert (run / "vtk" / f"walls_{path.stem.split('_')[1]}.vtp").exists()


def test_a_rank_without_particles_has_no_piece(rank_0_empty_run):
    for path in sorted((rank_0_empty_run / "particles").glob("particles_*.h5")):
        assert read_attrs(path)["rank_counts"][0] == 0
        assert listed_pieces(rank_0_empty_run / "vtk" / f"{path.stem}.pvtp") == [f"{path.stem}_p0001.vtp"]


@RUNS
def test_the_particle_series_opens_in_vtk_with_every_step_and_array(run, request):
    import pyvista
    from vtkmodules.vtkIOXML import vtkXMLPPolyDataReader
    run = request.getfixturevalue(run)
    entries = pvd_entries(run / "particles.pvd")
    files = sorted((run / "particles").glob("particles_*.h5"))
    assert [t for t, _ in entries] == pytest.approx([read_attrs(f)["time"] for f in files], abs=1e-9)
    for (_, listed), path in zip(entries, files):
        reader = vtkXMLPPolyDataReader()  # VTK's own: pyvista's readers (0.49) know no .pvtp
        reader.SetFileName(str(run / listed))
        reader.Update()
        mesh = pyvista.wrap(reader.GetOutput())
        fields = read_fields(path)
        assert mesh.n_points == len(fields["x"])
        for name in ("velocity", "speed", "pressure", "density", "kind", "gid"):
            assert name in mesh.point_data, name
        order = np.argsort(mesh.point_data["gid"])
        speed = np.hypot(fields["vx"], fields["vy"])[np.argsort(fields["gid"])]
        assert np.allclose(mesh.point_data["speed"][order], speed)
    walls = pyvista.get_reader(str(run / "walls.pvd"))
    walls.set_active_time_value(walls.time_values[-1])
    outline = walls.read()[0]
    assert outline.n_cells == 3 and "body" in outline.cell_data  # the tank's floor and two walls


def test_export_rebuilds_the_vtk_files_from_the_hdf5_files(two_rank_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(two_rank_run / "particles", copy / "particles")
    stale = copy / "vtk" / "particles_000000_p0002.vtp"  # as a run on three ranks would have left
    stale.parent.mkdir()
    stale.write_text("")
    done = subprocess.run(parsph_command(1, "export", copy), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    for series in ("particles.pvd", "walls.pvd"):
        assert (copy / series).read_text() == (two_rank_run / series).read_text()
    # the same pieces as the ranks wrote, byte for byte, and nothing else
    assert sorted(p.name for p in (copy / "vtk").iterdir()) == sorted(p.name for p in (two_rank_run / "vtk").iterdir())
    for original in (two_rank_run / "vtk").iterdir():
        assert (copy / "vtk" / original.name).read_bytes() == original.read_bytes(), original.name
    for collection in ("particles.xdmf", "walls.xdmf"):  # the run's own, rewritten at every output
        assert (copy / collection).read_text() == (two_rank_run / collection).read_text()


def test_the_series_lists_each_step_as_it_was_written_and_leaves_out_the_steps_without_vtk(tmp_path):
    from parsph.vtk import write_run_series
    (tmp_path / "vtk").mkdir()
    for name in ("particles_000000.vtu", "particles_000001.pvtp"):  # an earlier parsph's whole step, then pieces
        (tmp_path / "vtk" / name).write_text("")
    write_run_series(tmp_path, [(0.1 * i, f"particles/particles_00000{i}.h5") for i in range(3)])  # 2: vtk off
    assert pvd_files(tmp_path / "particles.pvd") == ["vtk/particles_000000.vtu", "vtk/particles_000001.pvtp"]
    assert pvd_files(tmp_path / "walls.pvd") == ["vtk/walls_000000.vtu", "vtk/walls_000001.vtp"]


@RUNS
def test_paraview_itself_opens_the_run(run, request):
    pvbatch = pvbatch_or_skip()
    run = request.getfixturevalue(run)
    script = Path(__file__).parent / "paraview_reads_run.py"
    done = subprocess.run([pvbatch, str(script), str(run)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    files = sorted((run / "particles").glob("particles_*.h5"))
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
    pvbatch = pvbatch_or_skip()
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


def paraview_open_counts(run, *arguments):
    """[(time, water particles)] that postprocessing/paraview_open.py RUN ARGUMENTS --count prints."""
    pvbatch = pvbatch_or_skip()
    script = Path(__file__).parents[1] / "postprocessing" / "paraview_open.py"
    done = subprocess.run([pvbatch, str(script), str(run), *arguments, "--count"], capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    return [(float(t), int(n)) for t, n in re.findall(r"t = (\S+) s: (\d+) water", done.stdout)]


def assert_paraview_open_counts_the_water(run, *arguments):
    """paraview_open.py --count prints every particle file's time and water count."""
    counts = paraview_open_counts(run, *arguments)
    files = sorted((run / "particles").glob("particles_*.h5"))
    expected = [(read_attrs(f)["time"], int(np.count_nonzero(read_fields(f, ["kind"])["kind"] == 0))) for f in files]
    assert [n for _, n in counts] == [n for _, n in expected] and expected[0][1] > 0
    assert [t for t, _ in counts] == pytest.approx([t for t, _ in expected], abs=1e-9)  # printed with 9 digits


@RUNS
def test_paraview_open_counts_the_water_stepping_through_the_series_of_pieces(run, request):
    assert_paraview_open_counts_the_water(request.getfixturevalue(run))


def test_paraview_steps_through_pieces_whose_sizes_and_kinds_change_at_every_step(tmp_path):
    # a .pvd series of .pvtu files with such pieces crashed ParaView 5.11 within a few steps of
    # paraview_open.py --count (SIGSEGV in Threshold), whether meshio or VTK wrote the pieces; .pvtp and .vtp read
    from parsph.vtk import finish_step, write_piece, write_run_series
    rng = np.random.default_rng(1)
    (tmp_path / "vtk").mkdir()
    walls = {"start": np.zeros((1, 2)), "end": np.ones((1, 2)), "body": np.zeros(1, np.int16),
             "velocity": np.zeros((1, 2))}
    steps, water = [], []
    for index in range(12):
        h5_path = tmp_path / "particles" / f"particles_{index:06d}.h5"  # names the step's files; not written
        ranks = []
        for count in rng.integers(0, 4000, 2):
            ranks.append({name: rng.random(count) for name in ("x", "y", "vx", "vy", "p", "rho")}
                         | {"kind": (rng.random(count) < 0.2).astype(np.int8), "gid": rng.permutation(count)})
        pieces = [write_piece(tmp_path, h5_path, rank, fields) for rank, fields in enumerate(ranks)]
        finish_step(tmp_path, h5_path, [piece for piece in pieces if piece], ranks[0], walls)
        steps.append((0.1 * index, h5_path))
        water.append(sum(int(np.count_nonzero(fields["kind"] == 0)) for fields in ranks))
    write_run_series(tmp_path, steps)
    counts = paraview_open_counts(tmp_path)
    assert [n for _, n in counts] == water
    assert [t for t, _ in counts] == pytest.approx([t for t, _ in steps], abs=1e-9)


def test_paraview_open_counts_the_water_through_the_xdmf_collections(two_rank_run, tmp_path):
    hdf5_only = tmp_path / "hdf5 only"  # what a run with [output] vtk = false leaves: no .pvd
    shutil.copytree(two_rank_run / "particles", hdf5_only / "particles")
    for collection in ("particles.xdmf", "walls.xdmf"):
        shutil.copy(two_rank_run / collection, hdf5_only)
    assert_paraview_open_counts_the_water(two_rank_run, "--xdmf")  # asked for
    assert_paraview_open_counts_the_water(hdf5_only)  # and the fallback without a .pvd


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
    """An uninterrupted 2-rank run, and the same run stopped by SIGTERM after its first checkpoint. The stopped run
    checkpoints every 37 steps, the whole run every 100: a checkpoint must not change the run that writes it, and
    one written between the neighbour list's builds is restarted from mid-list."""
    folder = tmp_path_factory.mktemp("restart")
    case = write_case(folder, merged(DAM_BREAK, time={"end_time": 0.3}, output={
        "particles_interval": 0.05, "checkpoint_interval": 100, "checkpoint_keep": 1000, "vtk": False}))
    run_parsph(2, "run", case, "--out", folder / "whole", "--quiet")
    stopped = folder / "stopped"
    process = start_run(["run", case, "--out", stopped, "--quiet", "--set", "output.checkpoint_interval=37"])
    wait_for(lambda: list((stopped / "checkpoints").glob("checkpoint_*.h5")), process)
    deadline = time.monotonic() + 120
    while True:
        process.send_signal(signal.SIGTERM)
        try:
            _, stderr = process.communicate(timeout=0.5)
            break
        except subprocess.TimeoutExpired:
            # on a quiet machine mpiexec now and then did not pass the first signal on before the 2 s run ended;
            # SIGTERM only asks for a stop after the step, so asking again is safe
            assert time.monotonic() < deadline, "the run did not stop"
    assert process.returncode == 0, stderr
    return folder / "whole", stopped, stderr


def test_sigterm_writes_a_checkpoint_and_stops_cleanly(interrupted):
    whole, stopped, stderr = interrupted
    record = json.loads((stopped / "run.json").read_text())
    assert record["status"] == "interrupted" and 0.0 < record["time"] < 0.3
    newest = sorted((stopped / "checkpoints").glob("*.h5"))[-1]
    assert read_attrs(newest)["step"] == record["steps"]
    assert "SIGTERM received" in stderr and f"parsph restart {newest}" in stderr


def test_a_restart_on_the_same_ranks_continues_the_run_bit_for_bit(interrupted):
    whole, stopped, _ = interrupted
    newest = sorted((stopped / "checkpoints").glob("*.h5"))[-1]
    run_parsph(2, "restart", newest, "--quiet")
    assert json.loads((stopped / "run.json").read_text())["status"] == "completed"
    final = sorted((whole / "particles").glob("*.h5"))[-1].name
    assert_same_state(read_fields(whole / "particles" / final), read_fields(stopped / "particles" / final), 0.0)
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
    assert pvd_files(tmp_path / "particles.pvd") == ["vtk/particles_000001.pvtp"]  # the steps written there only
    assert listed_pieces(tmp_path / "vtk" / "particles_000001.pvtp") == ["particles_000001_p0000.vtp"]  # one rank


def test_a_job_killed_mid_run_leaves_its_earlier_outputs_whole(tmp_path):
    case = write_case(tmp_path, merged(DAM_BREAK, time={"end_time": 5.0}, output={"particles_interval": 0.002}))
    out = tmp_path / "out"
    process = start_run(["run", case, "--out", out, "--quiet"], start_new_session=True)
    # rank 0 lists a particle file's .pvtp in particles.pvd before the run goes on: the 9th file means the 8th is
    wait_for(lambda: len(list((out / "particles").glob("*.h5"))) >= 9, process)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=60)
    files = sorted((out / "particles").glob("particles_*.h5"))
    assert len(files) >= 8
    for path in files:
        assert len(read_fields(path, ["x"])["x"]) == sum(read_attrs(path)["rank_counts"])
    listed = [out / file for file in pvd_files(out / "particles.pvd")]
    assert len(listed) >= 8 and all(path.exists() for path in listed)
    assert all((path.parent / piece).exists() for path in listed for piece in listed_pieces(path))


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
