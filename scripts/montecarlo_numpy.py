#!/usr/bin/env python3
"""The paper's Monte Carlo for ALG-1..5, vectorised with numpy: an implementation independent of
Sextant's code (written from docs/model.md and docs/algorithms.md, nothing imported from Sextant),
used as the peer of `sextant montecarlo` in docs/benchmarks.md and as a statistical cross-check of
its results (tests/integration/numpy_reference.rs).

    python3 scripts/montecarlo_numpy.py [--runs 10000] [--mags 0:7:0.2] [--seed 1] [--out FILE.csv]

Per magnitude, `runs` 7x7 windows: the star uniform over the central pixel, a Gaussian PSF
(sigma 0.663 px) averaged over a 10x10 sub-grid of each pixel, Poisson photo-electrons
(A_ref = 10046.34 DN at m = 0, 100 e-/DN), a constant background of 56.84 DN, Gaussian read noise
of 108 e- rms, DN = floor(e / 100) clipped to [0, 1023]. Background and noise from the 24 ring
pixels (mean, sample std); the algorithms on the inner 5x5: ALG-1 CoG of I' above T = b + 3.5
sigma, ALG-2 CoG of I', ALG-3 IWCoG (Gaussian weight 0.7 px, 10 iterations from the centre),
ALG-4 weights I'^2, ALG-5 (I - b)^2 above T. Writes one CSV row per (algorithm, magnitude):
`algorithm,magnitude,runs,valid,centroid_err_rms_px,centroid_err_rms_se_px,mag_err_mean,mag_err_std`
(the RMS's standard error by the delta method, sd(e^2) / (2 RMS sqrt(n))) and prints the
wall time of the computation (generation and algorithms, not the start-up) on stderr.
"""
import argparse
import math
import sys
import time

import numpy as np

SIZE, INNER = 7, 5
SIGMA_PSF = 0.663
SUB = 10
A_REF_DN, GAIN, BG_DN, READ_E, ADC_MAX = 10046.34, 100.0, 56.84, 108.0, 1023
K_SIGMA, IWCOG_SIGMA, IWCOG_ITER, Q = 3.5, 0.7, 10, 2.0
ALGORITHMS = ["cog_threshold", "cog", "iwcog", "iwc", "iwc_threshold"]


def magnitudes(spec):
    if ":" in spec:
        start, stop, step = (float(x) for x in spec.split(":"))
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        return [round(start + k * step, 10) for k in range(n)]
    return [float(x) for x in spec.split(",")]


def pixel_fractions(x):
    """Per window column, the fraction of a 1-D Gaussian of centre `x` (n,) in each pixel, as the
    mean over SUB equally spaced sub-pixel centres (times the pixel's width, 1): shape (n, SIZE)."""
    offsets = (np.arange(SUB) + 0.5) / SUB - 0.5
    u = np.arange(SIZE)[None, :, None] + offsets[None, None, :] - x[:, None, None]
    g = np.exp(-0.5 * (u / SIGMA_PSF) ** 2) / (SIGMA_PSF * math.sqrt(2 * math.pi))
    return g.mean(axis=2)


def windows(m, runs, rng):
    """`runs` windows (runs, 7, 7) in DN at magnitude `m`, and their true centroids."""
    x = rng.uniform(2.5, 3.5, runs)
    y = rng.uniform(2.5, 3.5, runs)
    p = pixel_fractions(y)[:, :, None] * pixel_fractions(x)[:, None, :]  # rows v, columns u
    flux_e = A_REF_DN * 10 ** (-0.4 * m) * GAIN
    e = rng.poisson(flux_e * p) + BG_DN * GAIN + rng.normal(0.0, READ_E, p.shape)
    dn = np.clip(np.floor(e / GAIN), 0, ADC_MAX)
    return dn, x, y


def centroids(dn):
    """ALG-1..5 on each window: {name: (x, y, brightness, valid)}."""
    ring = np.concatenate([dn[:, 0, :], dn[:, -1, :], dn[:, 1:-1, 0], dn[:, 1:-1, -1]], axis=1)
    b = ring.mean(axis=1)
    s = ring.std(axis=1, ddof=1)
    inner = dn[:, 1:-1, 1:-1]
    ip = inner - b[:, None, None]
    above = inner > (b + K_SIGMA * s)[:, None, None]
    u = np.arange(1, SIZE - 1, dtype=float)[None, None, :]
    v = np.arange(1, SIZE - 1, dtype=float)[None, :, None]

    def cog(w):
        total = w.sum(axis=(1, 2))
        with np.errstate(invalid="ignore", divide="ignore"):
            return (w * u).sum(axis=(1, 2)) / total, (w * v).sum(axis=(1, 2)) / total

    out = {}
    a_all = ip.sum(axis=(1, 2))
    w1 = np.where(above, ip, 0.0)
    a_thr = w1.sum(axis=(1, 2))
    x1, y1 = cog(w1)
    out["cog_threshold"] = (x1, y1, a_thr, above.any(axis=(1, 2)) & (a_thr > 0))
    x2, y2 = cog(ip)
    out["cog"] = (x2, y2, a_all, a_all > 0)
    xc = np.full(len(dn), (SIZE - 1) / 2)
    yc = xc.copy()
    for _ in range(IWCOG_ITER):
        w = np.exp(-((u - xc[:, None, None]) ** 2 + (v - yc[:, None, None]) ** 2) / (2 * IWCOG_SIGMA**2)) * ip
        xc, yc = cog(w)
    out["iwcog"] = (xc, yc, a_all, (a_all > 0) & np.isfinite(xc) & np.isfinite(yc))
    x4, y4 = cog(np.abs(ip) ** Q)
    out["iwc"] = (x4, y4, a_all, a_all > 0)
    x5, y5 = cog(np.where(above, ip, 0.0) ** Q)
    out["iwc_threshold"] = (x5, y5, a_thr, above.any(axis=(1, 2)) & (a_thr > 0))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10000)
    ap.add_argument("--mags", default="0:7:0.2")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=None, help="CSV file (default: standard output)")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    rows = ["algorithm,magnitude,runs,valid,centroid_err_rms_px,centroid_err_rms_se_px,mag_err_mean,mag_err_std"]
    t0 = time.perf_counter()
    for m in magnitudes(a.mags):
        dn, x, y = windows(m, a.runs, rng)
        flux_dn = A_REF_DN * 10 ** (-0.4 * m)
        for name, (cx, cy, bright, valid) in centroids(dn).items():
            ok = valid & np.isfinite(cx) & np.isfinite(cy)
            n = int(ok.sum())
            if n == 0:
                rows.append(f"{name},{m},{a.runs},0,,,,")
                continue
            err2 = (cx[ok] - x[ok]) ** 2 + (cy[ok] - y[ok]) ** 2
            dm = -2.5 * np.log10(bright[ok] / flux_dn)
            std = float(dm.std(ddof=1)) if n > 1 else float("nan")
            rms = math.sqrt(err2.mean())
            se = float(err2.std(ddof=1)) / (2 * rms * math.sqrt(n)) if n > 1 and rms > 0 else float("nan")
            rows.append(f"{name},{m},{a.runs},{n},{rms:.6e},{se:.6e},{dm.mean():.6e},{std:.6e}")
    wall = time.perf_counter() - t0
    text = "\n".join(rows) + "\n"
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    print(f"numpy Monte Carlo (ALG-1..5, {len(magnitudes(a.mags))} magnitudes x {a.runs} windows): {wall:.3f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
