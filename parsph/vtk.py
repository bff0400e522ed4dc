"""VTK XML for ParaView: the particles of a step as per-rank pieces listed by a .pvtu (written by the ranks during a
run) or as one .vtu (`parsph export`, serial, from the particle files), the walls as one .vtu, and .pvd series.

For each step the run and the export remove what the other wrote for it, so vtk/ holds one form per step and
particles.pvd lists whichever is there (see `particle_vtk_file`).
"""
import os
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from .hdf5io import read_attrs, read_fields, read_group, temporary_name

PARTICLE_SERIES = "particles.pvd"
WALL_SERIES = "walls.pvd"
PARTICLE_FIELDS = ("x", "y", "vx", "vy", "p", "rho", "kind", "gid")  # what particle_mesh reads

# VTK XML type names of the dtypes meshio writes as they are
VTK_TYPES = {"f8": "Float64", "f4": "Float32", "i1": "Int8", "i2": "Int16", "i4": "Int32", "i8": "Int64",
             "u1": "UInt8", "u2": "UInt16", "u4": "UInt32", "u8": "UInt64"}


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


def _number(h5_path):
    return Path(h5_path).stem.replace("particles_", "")


def vtu_paths(run_dir, h5_path):
    """vtk/particles_N.vtu and vtk/walls_N.vtu of the particle file particles/particles_N.h5."""
    number = _number(h5_path)
    return Path(run_dir) / "vtk" / f"particles_{number}.vtu", Path(run_dir) / "vtk" / f"walls_{number}.vtu"


def pvtu_path(run_dir, h5_path):
    """vtk/particles_N.pvtu: the list of the ranks' pieces of the particle file particles/particles_N.h5."""
    return Path(run_dir) / "vtk" / f"particles_{_number(h5_path)}.pvtu"


def piece_path(run_dir, h5_path, rank):
    """vtk/particles_N_pRRRR.vtu: rank RRRR's owned particles at the particle file particles/particles_N.h5."""
    return Path(run_dir) / "vtk" / f"particles_{_number(h5_path)}_p{rank:04d}.vtu"


def write_piece(fields, run_dir, h5_path, rank):
    """One rank's particles (`fields`: name -> its rows, as in the particle file; empty is fine) as its piece of
    the step; returns the piece's file name and its array declarations (see `declarations`)."""
    mesh = particle_mesh(fields)
    path = piece_path(run_dir, h5_path, rank)
    _write_atomically(mesh, path)
    return path.name, declarations(mesh)


def declarations(mesh):
    """(points, point arrays) of a mesh as the .pvtu declares them: (VTK type, name, components) each."""
    def declare(name, values):
        return VTK_TYPES[np.asarray(values).dtype.str[1:]], name, 1 if values.ndim == 1 else values.shape[1]
    return declare("Points", mesh.points), [declare(name, values) for name, values in mesh.point_data.items()]


def write_pvtu(path, declared, pieces):
    """The PUnstructuredGrid file that lists `pieces` (file names in its folder) with the points and point arrays
    `declared` (from `declarations` of a piece: every piece has the same)."""
    points, arrays = declared

    def array(kind, name, components):
        return f'      <PDataArray type="{kind}" Name={quoteattr(name)} NumberOfComponents="{components}"/>'
    byte_order = "LittleEndian" if sys.byteorder == "little" else "BigEndian"
    lines = ['<?xml version="1.0"?>',
             f'<VTKFile type="PUnstructuredGrid" version="0.1" byte_order="{byte_order}">',
             '  <PUnstructuredGrid GhostLevel="0">', "    <PPoints>", array(*points), "    </PPoints>",
             "    <PPointData>", *(array(*a) for a in arrays), "    </PPointData>",
             *(f"    <Piece Source={quoteattr(piece)}/>" for piece in pieces),
             "  </PUnstructuredGrid>", "</VTKFile>", ""]
    _write_text_atomically("\n".join(lines), path)


def finish_parallel_step(run_dir, h5_path, declared, pieces, walls):
    """Rank 0's part of a run's VTK output of one step, once every rank has written its piece: the .pvtu, the
    walls' .vtu (`walls` as in the particle file's group), and the removal of what an earlier export or a run on
    more ranks left for this step (its .vtu, pieces beyond these)."""
    write_pvtu(pvtu_path(run_dir, h5_path), declared, pieces)
    particles_vtu, walls_vtu = vtu_paths(run_dir, h5_path)
    _write_atomically(wall_mesh(walls), walls_vtu)
    particles_vtu.unlink(missing_ok=True)
    _remove_pieces(run_dir, h5_path, first=len(pieces))


def _remove_pieces(run_dir, h5_path, first=0):
    rank = first
    while piece_path(run_dir, h5_path, rank).exists():
        piece_path(run_dir, h5_path, rank).unlink()
        rank += 1


def export_step(h5_path, run_dir):
    """Write the two .vtu files of one particle file (and remove the run's .pvtu and pieces of that step, which
    hold the same particles); returns its simulated time."""
    particles_vtu, walls_vtu = vtu_paths(run_dir, h5_path)
    particles_vtu.parent.mkdir(exist_ok=True)
    _write_atomically(particle_mesh(read_fields(h5_path, list(PARTICLE_FIELDS))), particles_vtu)
    _write_atomically(wall_mesh(read_group(h5_path, "walls")), walls_vtu)
    pvtu_path(run_dir, h5_path).unlink(missing_ok=True)
    _remove_pieces(run_dir, h5_path)
    return read_attrs(h5_path)["time"]


def particle_vtk_file(run_dir, h5_path):
    """The file of a step's particles that particles.pvd lists: the run's .pvtu or parsph export's .vtu, whichever
    exists (each removes the other when it writes the step), or None when the step has no VTK files."""
    for path in (pvtu_path(run_dir, h5_path), vtu_paths(run_dir, h5_path)[0]):
        if path.exists():
            return path
    return None


def write_run_series(run_dir, steps):
    """particles.pvd and walls.pvd of a run from its (time, particle file, particles VTK file) steps; the steps
    without a VTK file (None: e.g. written before a restart with vtk on, or with vtk off) are left out."""
    listed = [(t, vtk_file, vtu_paths(run_dir, h5_path)[1]) for t, h5_path, vtk_file in steps if vtk_file]
    write_series(Path(run_dir) / PARTICLE_SERIES, [(t, particles) for t, particles, _ in listed])
    write_series(Path(run_dir) / WALL_SERIES, [(t, walls) for t, _, walls in listed])


def write_series(path, entries):
    """A .pvd collection of (time, file) entries, file paths relative to the .pvd's folder."""
    path = Path(path)
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
    for time, file in entries:
        relative = Path(os.path.relpath(file, path.parent)).as_posix()
        lines.append(f'    <DataSet timestep="{time:.9g}" group="" part="0" file={quoteattr(relative)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    _write_text_atomically("\n".join(lines), path)


def _write_text_atomically(text, path):
    tmp = temporary_name(path)
    tmp.write_text(text)
    os.replace(tmp, path)


def export_run(run_dir):
    """One .vtu of particles and one of walls for every complete particle file of a run (serial, from the HDF5
    files; they replace the run's .pvtu and pieces of those steps), both .pvd series listing them, and its XDMF
    collections again (particles.xdmf, walls.xdmf); returns the step count."""
    from .xdmf import write_run_collections
    run_dir = Path(run_dir)
    files = sorted((run_dir / "particles").glob("particles_*.h5"))
    if not files:
        raise FileNotFoundError(f"{run_dir}: no particle files in {run_dir / 'particles'} (is [output] "
                                f"particles_interval 0?)")
    steps = [(export_step(f, run_dir), f) for f in files]
    write_run_series(run_dir, [(t, f, vtu_paths(run_dir, f)[0]) for t, f in steps])
    # relative to the run folder, as a run lists them (a relative RUN_DIR was once joined to itself here)
    write_run_collections(run_dir, [(t, f.relative_to(run_dir)) for t, f in steps])
    return len(files)
