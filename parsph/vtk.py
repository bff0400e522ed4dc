"""VTK XML for ParaView from the particle files: one .vtu of particles and one of walls per step, .pvd series."""
import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from .hdf5io import read_attrs, read_fields, read_group, temporary_name
from .xdmf import write_run_collections

PARTICLE_SERIES = "particles.pvd"
WALL_SERIES = "walls.pvd"


def particle_mesh(fields):
    """Points with a vertex cell each (ParaView draws cells) and the arrays an engineer colours by."""
    n = len(fields["x"])
    points = np.column_stack([fields["x"], fields["y"], np.zeros(n)])
    velocity = np.column_stack([fields["vx"], fields["vy"], np.zeros(n)])
    return meshio.Mesh(points, [("vertex", np.arange(n).reshape(-1, 1))], point_data={
        "velocity": velocity, "speed": np.hypot(fields["vx"], fields["vy"]), "pressure": fields["p"],
        "density": fields["rho"], "kind": fields["kind"].astype(np.int32), "gid": fields["gid"]})


def wall_mesh(walls):
    """The wall line segments at the step's time, with their body index and velocity as cell arrays."""
    n = len(walls["body"])
    points = np.zeros((2 * n, 3))
    points[0::2, :2] = walls["start"]
    points[1::2, :2] = walls["end"]
    velocity = np.zeros((n, 3))
    velocity[:, :2] = walls["velocity"]
    return meshio.Mesh(points, [("line", np.arange(2 * n).reshape(-1, 2))],
                       cell_data={"body": [walls["body"].astype(np.int32)], "velocity": [velocity]})


def _write_atomically(mesh, path):
    tmp = temporary_name(path)
    meshio.write(tmp, mesh, file_format="vtu")
    os.replace(tmp, path)


def vtu_paths(run_dir, h5_path):
    """vtk/particles_N.vtu and vtk/walls_N.vtu of the particle file particles/particles_N.h5."""
    number = Path(h5_path).stem.replace("particles_", "")
    return Path(run_dir) / "vtk" / f"particles_{number}.vtu", Path(run_dir) / "vtk" / f"walls_{number}.vtu"


def export_step(h5_path, run_dir):
    """Write the two .vtu files of one particle file; returns its simulated time."""
    particles_vtu, walls_vtu = vtu_paths(run_dir, h5_path)
    particles_vtu.parent.mkdir(exist_ok=True)
    _write_atomically(particle_mesh(read_fields(h5_path, ["x", "y", "vx", "vy", "p", "rho", "kind", "gid"])),
                      particles_vtu)
    _write_atomically(wall_mesh(read_group(h5_path, "walls")), walls_vtu)
    return read_attrs(h5_path)["time"]


def write_run_series(run_dir, steps):
    """particles.pvd and walls.pvd of a run from its exported steps, (time, particle file) pairs."""
    paths = [(t, *vtu_paths(run_dir, h5_path)) for t, h5_path in steps]
    write_series(Path(run_dir) / PARTICLE_SERIES, [(t, particles) for t, particles, _ in paths])
    write_series(Path(run_dir) / WALL_SERIES, [(t, walls) for t, _, walls in paths])


def write_series(path, entries):
    """A .pvd collection of (time, file) entries, file paths relative to the .pvd's folder."""
    path = Path(path)
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
    for time, file in entries:
        relative = os.path.relpath(file, path.parent)
        lines.append(f'    <DataSet timestep="{time:.9g}" group="" part="0" file={quoteattr(relative)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    tmp = temporary_name(path)
    tmp.write_text("\n".join(lines))
    os.replace(tmp, path)


def export_run(run_dir):
    """VTK files and both .pvd series for every complete particle file of a run, and its XDMF collections again
    (particles.xdmf, walls.xdmf); returns the step count."""
    run_dir = Path(run_dir)
    files = sorted((run_dir / "particles").glob("particles_*.h5"))
    if not files:
        raise FileNotFoundError(f"{run_dir}: no particle files in {run_dir / 'particles'} (is [output] "
                                f"particles_interval 0?)")
    steps = [(export_step(f, run_dir), f) for f in files]
    write_run_series(run_dir, steps)
    # relative to the run folder, as a run lists them (a relative RUN_DIR was once joined to itself here)
    write_run_collections(run_dir, [(t, f.relative_to(run_dir)) for t, f in steps])
    return len(files)

