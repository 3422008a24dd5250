#!/usr/bin/env python3
"""Sextant's lost-in-space solver beside tetra3rs' on the same star lists.

    cargo build --release --bin sextant
    pip install tetra3rs numpy
    python3 scripts/compare_solvers.py --frames 100 --out out/solvers [--lists truth] [--false-stars 3]

Each seeded attitude is rendered with `sextant render` (Hipparcos of data/, default camera and
noise); the measured stars of its detections.csv (pixel centroid, flux) are the star list both
solvers get, optionally with `--false-stars K` bright false stars at random pixels. Sextant:
`sextant solve --stars` (its printed solve time: identification + attitude, without process start
or database load). tetra3rs: `SolverDatabase.generate_from_gaia` (bundled Gaia catalog, built
once for a 20° field) and `solve_from_centroids` with the camera's field of view (its reported
`solve_time_ms`). cedar-solve (if installed, `pip install cedar-solve`): its bundled default
database and `solve_from_centroids` with the field of view (its reported `T_solve`). A solve
counts when its boresight is within 60 arcsec of the truth.
"""
import argparse
import csv
import math
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import tetra3rs

try:  # cedar-solve (PyPI `cedar-solve`, module `tetra3`): the second peer, optional
    import tetra3 as cedar
except ImportError:
    cedar = None

FOV_DEG = 19.96  # default camera: 1024 px of 5.5 um behind 16 mm


def unit(ra, dec):
    ra, dec = math.radians(ra), math.radians(dec)
    return np.array([math.cos(dec) * math.cos(ra), math.cos(dec) * math.sin(ra), math.sin(dec)])


def sep_arcsec(a, b):
    # atan2(|a x b|, a . b): acos of the dot product cannot resolve separations below ~0.003".
    u, v = unit(*a), unit(*b)
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(u, v))), float(np.dot(u, v)))) * 3600


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--false-stars", type=int, default=0)
    ap.add_argument("--lists", choices=["detections", "truth"], default="detections",
                    help="detections: the measured stars of each frame; truth: its Hipparcos stars to "
                         "V 6 at their true positions plus 0.05 px of Gaussian noise")
    ap.add_argument("--sextant", default="target/release/sextant")
    ap.add_argument("--out", default="out/solvers")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    t0 = time.perf_counter()
    db = tetra3rs.SolverDatabase.generate_from_gaia(max_fov_deg=20.5, min_fov_deg=19.5)
    t3_build = time.perf_counter() - t0
    res = {"sextant": [], "tetra3rs": []}
    cedar_solver = None
    if cedar is not None:
        t0 = time.perf_counter()
        cedar_solver = cedar.Tetra3()  # its bundled default database
        print(f"cedar-solve default database loaded in {time.perf_counter() - t0:.1f} s")
        res["cedar-solve"] = []
    dbfile = out / "sextant_db.bin"
    for k in range(a.frames):
        ra, dec, roll = rng.uniform(0, 360), math.degrees(math.asin(rng.uniform(-1, 1))), rng.uniform(-180, 180)
        d = out / f"f{k:03d}"
        subprocess.run([a.sextant, "render", "--ra", str(ra), "--dec", str(dec), "--roll", str(roll), "--seed", str(k),
                        "--out", str(d)], check=True, capture_output=True)
        if a.lists == "detections":
            stars = [(float(r["x_px"]), float(r["y_px"]), float(r["flux_dn"]))
                     for r in csv.DictReader(open(d / "detections.csv")) if r["flags"] == "0"]
        else:
            stars = [(float(r["x_px"]) + rng.normal(0, 0.05), float(r["y_px"]) + rng.normal(0, 0.05),
                      10 ** (-0.4 * float(r["v_mag"])))
                     for r in csv.DictReader(open(d / "truth.csv")) if float(r["v_mag"]) <= 6.0]
        if stars:
            top = max(s[2] for s in stars)
            for _ in range(a.false_stars):
                stars.append((rng.uniform(0, 1023), rng.uniform(0, 1023), top))
        with open(d / "stars.csv", "w") as fh:
            fh.write("x_px,y_px,flux\n")
            for s in stars:
                fh.write(f"{s[0]},{s[1]},{s[2]}\n")
        # Sextant
        p = subprocess.run([a.sextant, "solve", "--stars", str(d / "stars.csv"), "--database", str(dbfile)],
                           capture_output=True, text=True)
        m = re.search(r"RA ([-\d.]+)°, Dec ([-\d.]+)°", p.stdout)
        t = re.search(r"solved in ([\d.]+) ms", p.stdout)
        ok = p.returncode == 0 and m and sep_arcsec((float(m[1]), float(m[2])), (ra, dec)) < 60
        res["sextant"].append((bool(ok), float(t[1]) if t else float("nan"), p.returncode == 0 and not ok))
        # tetra3rs
        arr = np.array([(x - 511.5, y - 511.5, f) for x, y, f in stars]) if stars else np.zeros((0, 3))
        r = db.solve_from_centroids(arr, fov_estimate_deg=FOV_DEG, image_width=1024, image_height=1024) if len(arr) else None
        good = isinstance(r, tetra3rs.SolveResult)
        ok = good and sep_arcsec((r.ra_deg, r.dec_deg), (ra, dec)) < 60
        res["tetra3rs"].append((bool(ok), r.solve_time_ms if good else float("nan"), good and not ok))
        if cedar_solver is not None:
            # cedar-solve takes (y, x) from the image's top-left corner, brightest first.
            yx = np.array([(y, x) for x, y, _ in sorted(stars, key=lambda s: -s[2])]) if stars else np.zeros((0, 2))
            c = cedar_solver.solve_from_centroids(yx, (1024, 1024), fov_estimate=FOV_DEG) if len(yx) else {"RA": None}
            good = c.get("RA") is not None
            ok = good and sep_arcsec((c["RA"], c["Dec"]), (ra, dec)) < 60
            res["cedar-solve"].append((bool(ok), c.get("T_solve", float("nan")) if good else float("nan"), good and not ok))
    print(f"{a.frames} frames, Hipparcos sky, default camera and noise, lists: {a.lists}, "
          f"{a.false_stars} false stars per list")
    print(f"tetra3rs database built in {t3_build:.1f} s ({db.num_patterns} patterns, {db.num_stars} stars)")
    print_table(res)


def print_table(res, note=""):
    """One line per solver of `res` ({name: [(solved, ms, wrong), ...]}): solved %, wrong, the
    median and p95 time of the solved lists."""
    print(f"{'solver':10} {'solved':>8} {'wrong':>6} {'median ms':>10} {'p95 ms':>8}{note}")
    for name, rows in res.items():
        n = len(rows)
        solved = sum(1 for r in rows if r[0])
        wrong = sum(1 for r in rows if r[2])
        times = np.array([r[1] for r in rows if r[0]])
        med = np.median(times) if len(times) else float("nan")
        p95 = np.percentile(times, 95) if len(times) else float("nan")
        print(f"{name:12} {100 * solved / n:7.1f}% {wrong:>6} {med:>10.3f} {p95:>8.3f}")

if __name__ == "__main__":
    main()
