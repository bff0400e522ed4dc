"""Run by pvbatch (ParaView's own Python): read a run's particles.xdmf and walls.xdmf with ParaView's XDMF reader
and print, for every time, what ParaView sees (counts, bounds, each array's components, range and sum) as JSON.

Usage: pvbatch tests/paraview_reads_xdmf.py RUN_DIR
"""
import json
import os
import sys

from paraview import servermanager
from paraview.simple import UpdatePipeline, XDMFReader


def arrays(data):
    seen = {}
    for i in range(data.GetNumberOfArrays()):
        array = data.GetArray(i)
        components = array.GetNumberOfComponents()
        sums = [sum(array.GetComponent(j, c) for j in range(array.GetNumberOfTuples())) for c in range(components)]
        seen[array.GetName()] = {"components": components, "type": array.GetDataTypeAsString(),
                                 "range": [list(array.GetRange(c)) for c in range(components)], "sum": sums}
    return seen


def read(path):
    reader = XDMFReader(FileNames=[path])
    reader.UpdatePipelineInformation()
    steps = []
    for t in reader.TimestepValues:
        UpdatePipeline(time=t, proxy=reader)
        data = servermanager.Fetch(reader)
        steps.append({"time": t, "class": data.GetClassName(), "points": data.GetNumberOfPoints(),
                      "cells": data.GetNumberOfCells(), "bounds": list(data.GetBounds()),
                      "cell_types": sorted({data.GetCellType(i) for i in range(data.GetNumberOfCells())}),
                      "cell_points": sorted({data.GetCell(i).GetNumberOfPoints()
                                             for i in range(data.GetNumberOfCells())}),
                      "point_arrays": arrays(data.GetPointData()), "cell_arrays": arrays(data.GetCellData())})
    return steps


run_dir = os.path.abspath(sys.argv[1])
print(json.dumps({name: read(os.path.join(run_dir, f"{name}.xdmf")) for name in ("particles", "walls")}))
