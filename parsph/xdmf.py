"""XDMF descriptions of a run's particle files (particles.xdmf, walls.xdmf): ParaView reads the HDF5 files directly."""
import os
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import h5py

from .hdf5io import temporary_name

PARTICLE_COLLECTION = "particles.xdmf"
WALL_COLLECTION = "walls.xdmf"

# The constructs below (geometry X_Y, Function data items) are what ParaView's "XDMF Reader" (vtkXdmfReader)
# reads; its "Xdmf3 Reader" entries (5.11) crash on X_Y / X_Y_Z geometry and skip Function items, and without
# them x, y and the velocity would have to be stored again as interlaced arrays in every particle file.
# The function names must be lower case: that reader silently ignores SQRT and leaves the sum of squares.
SPEED = "sqrt($0*$0+$1*$1)"
VECTOR_3D = "JOIN($0, $1, 0*$0)"  # ParaView wants 3-component vectors: z = 0
CONCATENATE = "JOIN($0; $1)"  # ';' appends, ',' would interlace

# (XDMF NumberType, Precision) of the dtypes in a particle file
NUMBER_TYPES = {"f8": ("Float", 8), "f4": ("Float", 4), "i1": ("Char", 1), "u1": ("UChar", 1), "i2": ("Int", 2),
                "i4": ("Int", 4), "i8": ("Int", 8), "u2": ("UInt", 2), "u4": ("UInt", 4), "u8": ("UInt", 8)}


def file_layout(h5_path):
    """{dataset path: (shape, dtype code)} of the datasets a collection refers to, read from the file's metadata."""
    layout = {}
    with h5py.File(h5_path, "r") as f:
        f.visititems(lambda name, item: layout.update({name: (item.shape, item.dtype.str[1:])})
                     if isinstance(item, h5py.Dataset) else None)
    return layout


def _data(parent, h5_ref, name, layout):
    shape, dtype = layout[name]
    number_type, precision = NUMBER_TYPES[dtype]
    item = ElementTree.SubElement(parent, "DataItem", Dimensions=" ".join(map(str, shape)), NumberType=number_type,
                                  Precision=str(precision), Format="HDF")
    item.text = f"{h5_ref}:/{name}"
    return item


def _function(parent, expression, dimensions, h5_ref, names, layout):
    item = ElementTree.SubElement(parent, "DataItem", ItemType="Function", Function=expression,
                                  Dimensions=" ".join(map(str, dimensions)))
    for name in names:
        _data(item, h5_ref, name, layout)
    return item


def _attribute(grid, name, kind, center):
    return ElementTree.SubElement(grid, "Attribute", Name=name, AttributeType=kind, Center=center)


def _step_grid(collection, name, time):
    grid = ElementTree.SubElement(collection, "Grid", Name=name, GridType="Uniform")
    # repr: the shortest text that reads back as the same float, so ParaView's times are the files' times
    ElementTree.SubElement(grid, "Time", Value=repr(float(time)))
    return grid


def particle_grid(collection, time, h5_ref, layout):
    """One output's particles: a vertex each (no connectivity array: Polyvertex cells are implicit), the arrays of
    particles.pvd under the same names."""
    n = layout["x"][0][0]
    grid = _step_grid(collection, "particles", time)
    ElementTree.SubElement(grid, "Topology", TopologyType="Polyvertex", NumberOfElements=str(n), NodesPerElement="1")
    geometry = ElementTree.SubElement(grid, "Geometry", GeometryType="X_Y")
    for name in ("x", "y"):
        _data(geometry, h5_ref, name, layout)
    _function(_attribute(grid, "velocity", "Vector", "Node"), VECTOR_3D, (n, 3), h5_ref, ("vx", "vy"), layout)
    _function(_attribute(grid, "speed", "Scalar", "Node"), SPEED, (n,), h5_ref, ("vx", "vy"), layout)
    for name, dataset in (("pressure", "p"), ("density", "rho"), ("kind", "kind"), ("gid", "gid")):
        _data(_attribute(grid, name, "Scalar", "Node"), h5_ref, dataset, layout)


def wall_grid(collection, time, h5_ref, layout):
    """One output's wall segments as 2-point polylines: the points are all starts, then all ends, so segment i is
    (i, n + i); that connectivity is written inline (a few dozen numbers), the coordinates come from the file.

    ParaView logs "Cannot find DataItem element in geometry xml, no caching possible" for a geometry made by a
    Function; the walls are read all the same (it only keeps them from being cached between time steps).
    """
    n = layout["walls/body"][0][0]
    grid = _step_grid(collection, "walls", time)
    topology = ElementTree.SubElement(grid, "Topology", TopologyType="Polyline", NumberOfElements=str(n),
                                      NodesPerElement="2")
    connectivity = ElementTree.SubElement(topology, "DataItem", Dimensions=f"{n} 2", NumberType="Int",
                                          Precision="4", Format="XML")
    connectivity.text = " ".join(f"{i} {n + i}" for i in range(n))
    geometry = ElementTree.SubElement(grid, "Geometry", GeometryType="XY")
    _function(geometry, CONCATENATE, (2 * n, 2), h5_ref, ("walls/start", "walls/end"), layout)
    _data(_attribute(grid, "body", "Scalar", "Cell"), h5_ref, "walls/body", layout)
    _data(_attribute(grid, "velocity", "Vector", "Cell"), h5_ref, "walls/velocity", layout)


def write_collection(path, name, steps, add_grid):
    """A temporal collection of (time, HDF5 path relative to the collection's folder, layout) steps."""
    root = ElementTree.Element("Xdmf", Version="3.0")
    collection = ElementTree.SubElement(ElementTree.SubElement(root, "Domain"), "Grid", Name=name,
                                        GridType="Collection", CollectionType="Temporal")
    for time, h5_ref, layout in steps:
        add_grid(collection, time, h5_ref, layout)
    ElementTree.indent(root)
    tmp = temporary_name(path)
    with open(tmp, "wb") as f:
        f.write(b'<?xml version="1.0" ?>\n')
        ElementTree.ElementTree(root).write(f, encoding="utf-8", xml_declaration=False)
        f.write(b"\n")
    os.replace(tmp, path)


def write_run_collections(run_dir, steps, layouts=None):
    """particles.xdmf and walls.xdmf of a run from its (time, particle file) steps.

    `layouts` (particle file -> file_layout) is kept by the caller between calls: a long run's collection is
    rewritten at every output, and reading every earlier file's metadata again each time would grow with the run.
    """
    run_dir = Path(run_dir)
    layouts = {} if layouts is None else layouts
    described = []
    for time, h5_path in steps:
        h5_path = run_dir / h5_path
        key = str(h5_path)
        if key not in layouts:
            layouts[key] = file_layout(h5_path)
        described.append((time, Path(os.path.relpath(h5_path, run_dir)).as_posix(), layouts[key]))
    write_collection(run_dir / PARTICLE_COLLECTION, "particles", described, particle_grid)
    write_collection(run_dir / WALL_COLLECTION, "walls", described, wall_grid)
