"""Particle files in HDF5: every rank's rows written collectively (mpio driver) or gathered to rank 0; read back.

A file holds one dataset per particle field, rank r's rows at [sum of the counts of ranks < r, + its count),
and attributes (case, geometry_description, version, ranks, step, time). It is written under NAME.tmp and
renamed when complete, so a job killed mid-write leaves no half-written file under the final name.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import h5py
import numpy as np
from mpi4py import MPI

from . import __version__

if TYPE_CHECKING:
    from .solver import Simulation


def choose_mode(requested="auto"):
    """'mpio' when h5py is an MPI build (or refuse it if asked for and impossible), else 'gather'."""
    parallel = bool(h5py.get_config().mpi)
    if requested == "mpio" and not parallel:
        raise ValueError("[output] hdf5_mode = 'mpio' needs h5py built against a parallel HDF5 "
                         "(run_scripts/setup_env.sh builds one); this h5py is a serial build")
    if requested == "gather":
        return "gather"
    return "mpio" if parallel else "gather"


def file_attributes(sim: Simulation, **extra: object) -> dict:
    """What every HDF5 file of a run carries: the resolved case, the geometry's description for postprocessing
    (parsph.geometry.describe), code version, rank count, step and time."""
    return {"parsph_version": __version__, "case": json.dumps(sim.case.as_dict()), "case_file": sim.case.source,
            "geometry_description": json.dumps(sim.geometry_description),
            "ranks": sim.domain.size, "step": sim.step_count, "time": sim.time, **extra}


def rank_counts(comm, n_local):
    """Every rank's row count, the same array on every rank."""
    counts = np.zeros(comm.Get_size(), np.int64)
    comm.Allgather(np.array([n_local], np.int64), counts)
    return counts


def temporary_name(path):
    path = Path(path)
    return path.with_name(path.name + ".tmp")


def write_particles(path, comm, mode, fields, attrs, groups=None):
    """Write the local rows of `fields` (name -> 1-D array, equal lengths) of every rank into one file.

    `attrs` (str, numbers, arrays) go on the root, `groups` (name -> {dataset: array}) are the same on every
    rank and written once. Collective: every rank calls it, empty ranks too. Returns the rank counts.
    """
    path = Path(path)
    tmp = temporary_name(path)
    # all ranks agree that the folder is there before they open the file together: one rank failing inside the
    # collective open would leave the others waiting
    if comm.allreduce(0 if path.parent.is_dir() else 1) > 0:
        raise FileNotFoundError(f"the output folder {path.parent} is gone (deleted while the run was going?); "
                                f"{path.name} was not written")
    n_local = len(next(iter(fields.values()))) if fields else 0
    counts = rank_counts(comm, n_local)
    attrs = {**attrs, "rank_counts": counts}
    if mode == "mpio":
        # parallel HDF5 needs every rank to write the same metadata; rank values that differ in the last bit, or
        # a JSON text one character longer on one rank, left both ranks spinning in H5Fclose
        attrs, groups = comm.bcast((attrs, groups), root=0)
        start = int(counts[: comm.Get_rank()].sum())
        with h5py.File(tmp, "w", driver="mpio", comm=comm) as f:
            for name, rows in fields.items():
                dataset = f.create_dataset(name, (int(counts.sum()),), dtype=rows.dtype)
                _write_rows_collectively(dataset, start, np.ascontiguousarray(rows))
            _write_metadata(f, attrs, groups)
    else:
        gathered = {name: _gather_rows(comm, np.ascontiguousarray(rows), counts) for name, rows in fields.items()}
        if comm.Get_rank() == 0:
            with h5py.File(tmp, "w") as f:
                for name, rows in gathered.items():
                    f.create_dataset(name, data=rows)
                _write_metadata(f, attrs, groups)
    comm.Barrier()
    if comm.Get_rank() == 0:
        os.replace(tmp, path)
    comm.Barrier()
    return counts


def _write_rows_collectively(dataset, start, rows):
    """Rows [start, start + len(rows)) in one collective H5Dwrite; an empty rank joins with an empty selection
    (h5py's slicing skips the call for zero rows, which would leave the other ranks waiting)."""
    n = len(rows)
    file_space = dataset.id.get_space()
    memory_space = h5py.h5s.create_simple((max(n, 1),))
    if n:
        file_space.select_hyperslab((start,), (n,))
    else:
        file_space.select_none()
        memory_space.select_none()
        rows = np.zeros(1, rows.dtype)
    transfer = h5py.h5p.create(h5py.h5p.DATASET_XFER)
    transfer.set_dxpl_mpio(h5py.h5fd.MPIO_COLLECTIVE)
    dataset.id.write(memory_space, file_space, rows, dxpl=transfer)


def _gather_rows(comm, rows, counts):
    received = np.empty(int(counts.sum()) if comm.Get_rank() == 0 else 0, rows.dtype)
    mpi_type = MPI._typedict[rows.dtype.char]
    comm.Gatherv([rows, mpi_type], [received, counts, np.concatenate([[0], np.cumsum(counts)[:-1]]), mpi_type], root=0)
    return received


def _write_metadata(f, attrs, groups):
    for name, value in attrs.items():
        f.attrs[name] = value
    for group_name, datasets in (groups or {}).items():
        group = f.create_group(group_name)
        for name, value in datasets.items():
            if isinstance(value, str):
                group.attrs[name] = value
            else:
                group.create_dataset(name, data=value)


def read_attrs(path):
    """The root attributes of a particle file as Python values."""
    with h5py.File(path, "r") as f:
        return {name: _python_value(value) for name, value in f.attrs.items()}


def read_fields(path, names=None, rows=slice(None), missing_ok=False):
    """The named datasets at the root (all when None), rows `rows` of each; with missing_ok, those of the names
    the file has."""
    with h5py.File(path, "r") as f:
        names = names or [name for name in f if isinstance(f[name], h5py.Dataset)]
        if missing_ok:
            names = [name for name in names if name in f]
        return {name: f[name][rows] for name in names}


def read_group(path, group):
    with h5py.File(path, "r") as f:
        g = f[group]
        return {name: g[name][()] for name in g} | {name: _python_value(v) for name, v in g.attrs.items()}


def _python_value(value):
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value
