#!/usr/bin/env python3
"""A second, independent opinion on the real-sky images: tetra3rs (its bundled Gaia catalog) on
the centroids `sextant detect` measures, at a known field of view. Writes
tests/data/real-sky/tetra3rs.csv, which the real-sky test reads for the images cedar-solve
leaves unsolved (roof.jpg, tree.jpg).

    cargo build --release --bin sextant
    pip install tetra3rs==0.14.0 numpy
    python3 scripts/tetra3rs_real_sky.py            # from the repository root (SEXTANT=path/to/sextant)

Field of view: cedar-solve's (reference.csv); for the two images it does not solve, 10.16°,
the field cedar-solve finds for the other 507x507 and 512x512 images of the same set.
"""
import csv
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import tetra3rs

ROOT = Path("tests/data/real-sky")
EXCLUDE = 1 | 8 | 32  # hot pixel, edge, faint: no measurement worth a solver


def main():
    refs = list(csv.DictReader(open(ROOT / "reference.csv")))
    out = tempfile.mkdtemp()
    subprocess.run([os.environ.get("SEXTANT", "target/release/sextant"), "detect", "--out", out] + [str(ROOT / r["image"]) for r in refs],
                   check=True, capture_output=True)
    dbs = {}
    rows = []
    for r in refs:
        fov = float(r["fov_deg"]) if r["fov_deg"] else 10.16
        key = round(fov)
        if key not in dbs:
            dbs[key] = tetra3rs.SolverDatabase.generate_from_gaia(max_fov_deg=fov * 1.06, min_fov_deg=fov * 0.94)
        w, h = int(r["width_px"]), int(r["height_px"])
        stars = [s for s in csv.DictReader(open(Path(out) / (Path(r["image"]).stem + ".csv")))
                 if s["flux_dn"] and int(s["flags"]) & EXCLUDE == 0]
        stars.sort(key=lambda s: -float(s["flux_dn"]))
        arr = np.array([[float(s["x_px"]) - (w - 1) / 2, float(s["y_px"]) - (h - 1) / 2, float(s["flux_dn"])]
                        for s in stars])
        res = dbs[key].solve_from_centroids(arr, fov_estimate_deg=fov, image_width=w, image_height=h)
        text = str(res)
        if res is not None and "RA" in text:
            ra = float(text.split("RA ")[1].split("°")[0])
            dec = float(text.split("Dec ")[1].split("°")[0])
            matches = int(text.split(" matches")[0].split(", ")[-1])
            rows.append((r["image"], f"{ra:.4f}", f"{dec:.4f}", f"{fov:.2f}", str(matches)))
        else:
            rows.append((r["image"], "", "", f"{fov:.2f}", ""))
        print(rows[-1])
    with open(ROOT / "tetra3rs.csv", "w") as fh:
        fh.write("image,ra_deg,dec_deg,fov_deg_given,matches\n")
        for row in rows:
            fh.write(",".join(row) + "\n")


if __name__ == "__main__":
    main()
