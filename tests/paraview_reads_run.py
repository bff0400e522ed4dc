"""Run by pvbatch (ParaView's own Python): open a run's particles.pvd and print what ParaView sees, as JSON.

Usage: pvbatch tests/paraview_reads_run.py RUN_DIR
Prints the times, and at each time the point count and the range of `speed`, and the point arrays' names.
"""
import json
import sys

from paraview import servermanager
from paraview.simple import OpenDataFile, UpdatePipeline

reader = OpenDataFile(sys.argv[1] + "/particles.pvd")
times = list(reader.TimestepValues)
points = []
speed = []
for t in times:
    UpdatePipeline(time=t, proxy=reader)
    data = servermanager.Fetch(reader)
    points.append(data.GetNumberOfPoints())
    speed.append(list(data.GetPointData().GetArray("speed").GetRange()))
arrays = list(reader.PointData.keys())
print(json.dumps({"times": times, "points": points, "speed": speed, "arrays": arrays}))
