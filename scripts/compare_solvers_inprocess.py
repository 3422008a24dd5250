#!/usr/bin/env python3
"""Sextant's lost-in-space solver beside tetra3rs', both warm in one Python process.

    pip install tetra3rs numpy target/wheels/sextant-*.whl   # the wheel the test command builds
    python3 scripts/compare_solvers_inprocess.py --frames 1000 [--false-stars 3] [--lists truth]

`scripts/compare_solvers.py` times Sextant by `sextant solve --stars`, one call in a fresh process
per list (cold caches), and tetra3rs by calls in one process; here both are called in turn in one
process on the same lists. Each seeded attitude (the same generator and seeds as
compare_solvers.py) is rendered by `sextant.render` (Hipparcos, default camera and noise) and
detected by `sextant.detect` with that camera; the clean detections (flags 0) — or, with
`--lists truth`, its stars to V 6 at their true pixels plus 0.05 px of noise — optionally with
`--false-stars K` bright false stars at random pixels, go to `sextant.Solver.solve` (the
attitude estimator node's lost in space; its detection dict) and to tetra3rs'
`solve_from_centroids` (database `generate_from_gaia(max_fov_deg=20.5, min_fov_deg=19.5)`, the
camera's field of view). Times: the wall time of each call around it (`perf_counter`, both
solvers, Python's argument conversion included) and tetra3rs' own `solve_time_ms`. A solve
counts when its boresight is within 60 arcsec of the truth.
"""
import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import sextant
import tetra3rs

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compare_solvers import FOV_DEG, print_table, sep_arcsec  # noqa: E402  (the same field, test and table)


def with_false_stars(d, k, rng, model):
    """The detection dict `d` (clean detections only) with `k` false stars as bright as its
    brightest, at random pixels (directions by the camera: `sextant.detect`'s own pinhole)."""
    if k == 0 or len(d["x_px"]) == 0:
        return d
    out = dict(d)
    n = len(d["x_px"])
    top = float(np.max(d["flux_dn"]))
    xs, ys = rng.uniform(0, 1023, k), rng.uniform(0, 1023, k)
    # The default camera is a pinhole (no distortion): direction = (x - cx, y - cy, f) normalised.
    f_px, cx, cy = model
    dirs = np.stack([xs - cx, ys - cy, np.full(k, f_px)], axis=1)
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    for key, extra in (("x_px", xs), ("y_px", ys), ("flux_dn", np.full(k, top))):
        out[key] = np.concatenate([d[key], extra])
    out["direction_sensor"] = np.concatenate([d["direction_sensor"], dirs])
    out["flags"] = np.concatenate([d["flags"], np.zeros(k, dtype=d["flags"].dtype)])
    cov = np.repeat(np.median(d["covariance_px2"], axis=0)[None], k, axis=0) if n else np.zeros((k, 2, 2))
    out["covariance_px2"] = np.concatenate([d["covariance_px2"], cov])
    return out


def truth_list(truth, rng, model):
    """The issue's star lists: the truth's stars to V 6 at their true pixels plus 0.05 px of
    Gaussian noise (per axis), flux 10^(-0.4 V), directions by the pinhole `model`, covariance
    (0.05 px)² per axis: what compare_solvers.py's `--lists truth` writes to its stars.csv."""
    keep = truth["magnitude"] <= 6.0
    n = int(np.sum(keep))
    xs = truth["x_px"][keep] + rng.normal(0, 0.05, n)
    ys = truth["y_px"][keep] + rng.normal(0, 0.05, n)
    f_px, cx, cy = model
    dirs = np.stack([xs - cx, ys - cy, np.full(n, f_px)], axis=1)
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    return {"x_px": xs, "y_px": ys, "flux_dn": 10 ** (-0.4 * truth["magnitude"][keep]),
            "direction_sensor": dirs, "flags": np.zeros(n, dtype=np.uint32),
            "covariance_px2": np.repeat((0.05 ** 2 * np.eye(2))[None], n, axis=0)}


def clean(d):
    keep = d["flags"] == 0
    return {k: (v[keep] if isinstance(v, np.ndarray) and v.shape[:1] == keep.shape else v) for k, v in d.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--false-stars", type=int, default=0)
    ap.add_argument("--lists", choices=["detections", "truth"], default="detections",
                    help="detections: sextant.detect's clean detections of each frame; truth: its "
                         "stars to V 6 at their true pixels plus 0.05 px of Gaussian noise")
    a = ap.parse_args()
    rng = np.random.default_rng(7)
    db = tetra3rs.SolverDatabase.generate_from_gaia(max_fov_deg=20.5, min_fov_deg=19.5)
    solver = None
    model = None
    res = {"sextant": [], "tetra3rs": []}
    t3_own = []
    for k in range(a.frames):
        ra, dec, roll = rng.uniform(0, 360), math.degrees(math.asin(rng.uniform(-1, 1))), rng.uniform(-180, 180)
        img, truth = sextant.render(ra, dec, roll, seed=k)
        if solver is None:
            solver = sextant.Solver(model_toml=truth["model_toml"])
            # The pinhole's focal length and principal point, from the truth's own projection.
            t = truth
            dz = t["direction_sensor"][:, 2]
            xs, ys = t["x_px"], t["y_px"]
            # x = cx + f dx/dz, y = cy + f dy/dz: a least-squares line through the truth's stars.
            A = np.stack([np.ones_like(xs), t["direction_sensor"][:, 0] / dz], axis=1)
            (cx, f_px), *_ = np.linalg.lstsq(A, xs, rcond=None)
            B = np.stack([np.ones_like(ys), t["direction_sensor"][:, 1] / dz], axis=1)
            (cy, _), *_ = np.linalg.lstsq(B, ys, rcond=None)
            model = (float(f_px), float(cx), float(cy))
        base = truth_list(truth, rng, model) if a.lists == "truth" else clean(sextant.detect(img, model_toml=truth["model_toml"]))
        d = with_false_stars(base, a.false_stars, rng, model)
        t0 = time.perf_counter()
        s = solver.solve(d)
        dt = (time.perf_counter() - t0) * 1e3
        ok = s["valid"] and sep_arcsec(tuple(s["ra_dec_roll_deg"][:2]), (ra, dec)) < 60
        res["sextant"].append((bool(ok), dt, s["valid"] and not ok))
        arr = np.stack([d["x_px"] - 511.5, d["y_px"] - 511.5, d["flux_dn"]], axis=1) if len(d["x_px"]) else None
        t0 = time.perf_counter()
        r = db.solve_from_centroids(arr, fov_estimate_deg=FOV_DEG, image_width=1024, image_height=1024) if arr is not None else None
        dt = (time.perf_counter() - t0) * 1e3
        good = isinstance(r, tetra3rs.SolveResult)
        ok = good and sep_arcsec((r.ra_deg, r.dec_deg), (ra, dec)) < 60
        res["tetra3rs"].append((bool(ok), dt, good and not ok))
        if ok:
            t3_own.append(r.solve_time_ms)
    lists = "the truth's stars to V 6 + 0.05 px" if a.lists == "truth" else "sextant.detect's clean detections"
    print(f"{a.frames} frames, Hipparcos sky, default camera and noise, {lists}, "
          f"{a.false_stars} false stars per list; both solvers warm in one process")
    print(f"camera from the truth: f {model[0]:.2f} px, principal point ({model[1]:.2f}, {model[2]:.2f})")
    print_table(res, "  (wall time of each call)")
    if t3_own:
        print(f"tetra3rs' own solve_time_ms: median {np.median(t3_own):.3f}, p95 {np.percentile(t3_own, 95):.3f}")


if __name__ == "__main__":
    main()
