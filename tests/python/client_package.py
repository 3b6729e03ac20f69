#!/usr/bin/env python3
"""The packaged client (`pip install ./python`, module polycube_client)
runs a surface end to end: inspect an STL, upload it, run the pipeline with the
daemon's tetrahedralize plugin, export the hex mesh as Gmsh and Abaqus.

    python3 client_package.py URL TOKEN MODEL OUT_DIR

Prints a JSON summary (the report's key figures and the files written).
"""

import json
import pathlib
import sys

from polycube_client import Client, PolycubeError


def main():
    url, token, model, out = sys.argv[1], sys.argv[2], sys.argv[3], pathlib.Path(sys.argv[4])
    with Client(url, token) as client:
        inspected = client.inspect(model)
        mesh = client.load(model).run(params={"quantize": {"hexes": "300"}})
        written = [
            str(mesh.export("hex", out / "hex.msh")),
            str(mesh.export("hex", out / "hex.inp")),
            str(mesh.export("report-html", out / "report.html")),
        ]
        try:
            client.load(out / "hex.inp")
            refused = None
        except PolycubeError as e:
            refused = e.code
        summary = {
            "surface": mesh.is_surface,
            "inspected": inspected["model"],
            "tetrahedralize": mesh.report["tetrahedralize"],
            "hexes": mesh.report["hex"]["hexes"],
            "verdict": mesh.verdict,
            "written": written,
            "inp_upload": refused,
        }
        mesh.delete()
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
