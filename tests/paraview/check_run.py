"""Opens a run's XDMF sidecar in ParaView with one reader and prints what it loaded, as JSON.

Run by tests/python/test_paraview.py under ``xvfb-run -a pvpython`` (ParaView's own Python,
which has no h5py or pytest): ``check_run.py READER FILE.xmf``. One reader per process, since
a reader that fails may abort the whole process. For every time step it reports the number of
points and cells, the point arrays with their component counts, and the first three points and
velocities, which the test compares with the HDF5 file.
"""

import json
import sys

from paraview import servermanager
from paraview import simple


def main() -> None:
    reader_name, path = sys.argv[1], sys.argv[2]
    if reader_name == "XDMFReader":
        reader = simple.XDMFReader(FileNames=[path])
    else:
        reader = getattr(simple, reader_name)(FileName=[path])
    times = list(reader.TimestepValues)
    steps = []
    for t in times:
        reader.UpdatePipeline(t)
        data = servermanager.Fetch(reader)
        while data.IsA("vtkMultiBlockDataSet"):
            data = data.GetBlock(0)
        pd = data.GetPointData()
        arrays = {pd.GetArrayName(i): pd.GetArray(i).GetNumberOfComponents() for i in range(pd.GetNumberOfArrays())}
        velocity = pd.GetArray("velocity")
        k = min(3, data.GetNumberOfPoints())
        steps.append(
            {
                "t": t,
                "points": data.GetNumberOfPoints(),
                "cells": data.GetNumberOfCells(),
                "arrays": arrays,
                "first_points": [list(data.GetPoint(i)) for i in range(k)],
                "first_velocities": [list(velocity.GetTuple(i)) for i in range(k)] if velocity else None,
            }
        )
    print("RESULT " + json.dumps({"reader": reader_name, "times": times, "steps": steps}), flush=True)


main()
