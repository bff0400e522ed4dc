"""Run by pvbatch (ParaView's own Python): open a run's particles.pvd and print what ParaView sees, as JSON.

Usage: pvbatch tests/paraview_reads_run.py RUN_DIR
"""
import json
import sys

from paraview import servermanager
from paraview.simple import OpenDataFile, UpdatePipeline

reader = OpenDataFile(sys.argv[1] + "/particles.pvd")
times = list(reader.TimestepValues)
points = []
for t in times:
    UpdatePipeline(time=t, proxy=reader)
    points.append(servermanager.Fetch(reader).GetNumberOfPoints())
arrays = list(reader.PointData.keys())
print(json.dumps({"times": times, "points": points, "arrays": arrays}))
