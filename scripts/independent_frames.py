#!/usr/bin/env python3
"""Detection on frames Sextant did not render: a numpy renderer (nothing of Sextant's code) and
tetra3rs' extractors beside `sextant detect` on the same frames (the table of docs/real-sky.md).

    cargo build --release --bin sextant
    pip install tetra3rs==0.14.0 numpy pillow
    python3 scripts/independent_frames.py --frames 50 --out out/independent

Renderer: the Hipparcos stars of data/hipparcos.csv (catalog positions, V <= 7.5) in a gnomonic
projection for seeded random attitudes; the default camera's numbers (1024x1024, f = 2909.09 px,
principal point at the centre); a Gaussian PSF of sigma 0.663 px integrated over each pixel
(erf); A = 10046.34 * 10^(-0.4 V) DN of signal at 100 e-/DN with Poisson noise on the star
electrons, 56.84 DN of background, 108 e- of Gaussian read noise, a 10-bit ADC (floor, clamp at
1023): the AST-INPE photometry of docs/model.md, written out again here.

Scores, per detector: completeness of the V <= 5.5 stars at least 4 px inside the frame (a
detection with a position within 1 px), the centroid RMS of the matched 5 <= V < 6 stars, and
the detection time per frame on one thread (Sextant: its own printed time per image; tetra3rs:
the call, `threads=1`), and the Cramér–Rao bound of those stars' positions under this
renderer's own noise model (Fisher information computed here, flux a nuisance parameter). Sextant counts every detection with a position, flagged or not (the flag
is for the user); its `--camera` is the default camera (`sextant render` writes camera.toml).
"""
import argparse
import csv
import math
import re
import subprocess
import time
from pathlib import Path

import numpy as np
from PIL import Image

W = H = 1024
F_PX = 16.0 / 5.5 * 1000.0
CX = CY = (W - 1) / 2
SIGMA = 0.663
A_REF, GAIN, BG, READ_E, ADC_MAX = 10046.34, 100.0, 56.84, 108.0, 1023


def erf(x):
    return np.vectorize(math.erf)(x)


def load_catalog(path):
    ra, dec, v = [], [], []
    for row in csv.DictReader(line for line in open(path) if not line.startswith("#")):
        if float(row["v_mag"]) <= 7.5:
            ra.append(math.radians(float(row["ra_deg"])))
            dec.append(math.radians(float(row["dec_deg"])))
            v.append(float(row["v_mag"]))
    ra, dec = np.array(ra), np.array(dec)
    return np.stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)], axis=1), np.array(v)


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def render(dirs, v, r_sensor_from_inertial, rng):
    s = dirs @ r_sensor_from_inertial.T
    front = s[:, 2] > 0.5
    s, v = s[front], v[front]
    u = F_PX * s[:, 0] / s[:, 2] + CX
    w = F_PX * s[:, 1] / s[:, 2] + CY
    inside = (u > -5) & (u < W + 4) & (w > -5) & (w < H + 4)
    u, w, v = u[inside], w[inside], v[inside]
    electrons = np.zeros((H, W))
    k = 5
    for x0, y0, m in zip(u, w, v):
        total = A_REF * 10 ** (-0.4 * m) * GAIN
        ix, iy = int(round(x0)), int(round(y0))
        xs = np.arange(ix - k, ix + k + 1)
        ys = np.arange(iy - k, iy + k + 1)
        s2 = SIGMA * math.sqrt(2)
        px = 0.5 * (erf((xs + 0.5 - x0) / s2) - erf((xs - 0.5 - x0) / s2))
        py = 0.5 * (erf((ys + 0.5 - y0) / s2) - erf((ys - 0.5 - y0) / s2))
        patch = total * np.outer(py, px)
        x_ok = (xs >= 0) & (xs < W)
        y_ok = (ys >= 0) & (ys < H)
        electrons[np.ix_(ys[y_ok], xs[x_ok])] += patch[np.ix_(y_ok, x_ok)]
    star = rng.poisson(electrons)
    e = star + BG * GAIN + rng.normal(0.0, READ_E, size=(H, W))
    dn = np.clip(np.floor(e / GAIN), 0, ADC_MAX).astype(np.uint16)
    return dn, np.stack([u, w], axis=1), v


def crlb_px2(x0, y0, m):
    """Cramér–Rao bound of (x, y) for a star of magnitude m at (x0, y0), flux a nuisance
    parameter, background known: the Fisher information of this renderer's pixel model (Poisson
    star electrons, Gaussian read noise, 1/12 DN² of quantisation), computed here, not by Sextant."""
    total = A_REF * 10 ** (-0.4 * m)
    ix, iy = int(round(x0)), int(round(y0))
    xs = np.arange(ix - 6, ix + 7)
    ys = np.arange(iy - 6, iy + 7)
    s2 = SIGMA * math.sqrt(2)

    def prof(c, grid):
        hi, lo = (grid + 0.5 - c) / s2, (grid - 0.5 - c) / s2
        val = 0.5 * (erf(hi) - erf(lo))
        d = -(1 / (s2 * math.sqrt(math.pi))) * (np.exp(-hi * hi) - np.exp(-lo * lo))
        return val, d

    px, dpx = prof(x0, xs)
    py, dpy = prof(y0, ys)
    mu = total * np.outer(py, px)
    var = (READ_E / GAIN) ** 2 + 1 / 12 + mu / GAIN
    grads = [total * np.outer(py, dpx), total * np.outer(dpy, px), np.outer(py, px)]
    fisher = np.array([[np.sum(a * b / var) for b in grads] for a in grads])
    cov = np.linalg.inv(fisher)
    return cov[0, 0] + cov[1, 1]


def score(found, truth, v, label, rows):
    inside = (truth[:, 0] > 3.5) & (truth[:, 0] < W - 4.5) & (truth[:, 1] > 3.5) & (truth[:, 1] < H - 4.5)
    bright = inside & (v <= 5.5)
    mid = inside & (v >= 5.0) & (v < 6.0)
    hit, err2 = 0, []
    for i in np.nonzero(bright | mid)[0]:
        if len(found) == 0:
            continue
        d = np.hypot(found[:, 0] - truth[i, 0], found[:, 1] - truth[i, 1])
        j = np.argmin(d)
        if d[j] < 1.0:
            if bright[i]:
                hit += 1
            if mid[i]:
                err2.append(d[j] ** 2)
                if label == "sextant":
                    rows["bound"]["err2"].append(crlb_px2(truth[i, 0], truth[i, 1], v[i]))
    rows[label]["bright"] += int(bright.sum())
    rows[label]["hit"] += hit
    rows[label]["err2"] += err2


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--sextant", default="target/release/sextant")
    ap.add_argument("--out", default="out/independent")
    a = ap.parse_args()
    import tetra3rs

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(a.seed)
    dirs, v = load_catalog("data/hipparcos.csv")
    # Sextant's default camera, as a file for --camera.
    subprocess.run([a.sextant, "render", "--ra", "0", "--dec", "0", "--out", str(out / "camera")], check=True,
                   capture_output=True)
    camera = out / "camera" / "camera.toml"
    variants = {
        "tetra3rs extract_centroids": lambda img: tetra3rs.extract_centroids(img, threads=1),
        "tetra3rs extract_centroids, max_sharpness=None": lambda img: tetra3rs.extract_centroids(
            img, threads=1, max_sharpness=None),
        "tetra3rs extract_centroids_fast": lambda img: tetra3rs.extract_centroids_fast(img, threads=1),
        "tetra3rs extract_centroids_fast, max_sharpness=None": lambda img: tetra3rs.extract_centroids_fast(
            img, threads=1, max_sharpness=None),
    }
    rows = {k: {"bright": 0, "hit": 0, "err2": [], "ms": []}
            for k in ["sextant", "sextant --algorithm fast_gauss"] + list(variants) + ["bound"]}
    for k in range(a.frames):
        dn, truth, mags = render(dirs, v, random_rotation(rng), rng)
        png = out / f"frame{k:03}.png"
        Image.fromarray(dn).save(png)
        for label, alg in (("sextant", "gauss_fit"), ("sextant --algorithm fast_gauss", "fast_gauss")):
            p = subprocess.run([a.sextant, "detect", str(png), "--camera", str(camera), "--algorithm", alg,
                                "--out", str(out / alg)], capture_output=True, text=True, check=True)
            rows[label]["ms"].append(float(re.search(r"in ([\d.]+) ms", p.stdout).group(1)))
            det = [r for r in csv.DictReader(open(out / alg / f"frame{k:03}.csv")) if r["flux_dn"]]
            score(np.array([[float(r["x_px"]), float(r["y_px"])] for r in det]).reshape(-1, 2), truth, mags, label, rows)
        img = dn  # uint16, as the file holds it
        for label, fn in variants.items():
            t0 = time.perf_counter()
            res = fn(img)
            rows[label]["ms"].append((time.perf_counter() - t0) * 1e3)
            # tetra3rs centroids: x, y from the image centre (pixel-centre convention).
            pts = np.array([[c.x + W / 2 - 0.5, c.y + H / 2 - 0.5] for c in res.centroids]).reshape(-1, 2)
            score(pts, truth, mags, label, rows)
    lines = ["| detector | completeness V <= 5.5 | centroid RMS, 5 <= V < 6 | time per frame (median) |",
             "|---|---|---|---|"]
    for label, r in rows.items():
        rms = math.sqrt(sum(r["err2"]) / len(r["err2"])) if r["err2"] else float("nan")
        if label == "bound":
            lines.append(f"| Cramér–Rao bound (this renderer's model, Sextant's matched stars) | | {rms:.4f} px | |")
            continue
        lines.append(f"| {label} | {100 * r['hit'] / max(r['bright'], 1):.2f} % ({r['hit']}/{r['bright']}) | "
                     f"{rms:.4f} px ({len(r['err2'])} stars) | {np.median(r['ms']):.2f} ms |")
    text = "\n".join(lines) + "\n"
    (out / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
