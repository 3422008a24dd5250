#!/usr/bin/env python3
"""Sextant beside cedar-solve on real night-sky photographs (the table of docs/real-sky.md).

    cargo build --release --bin sextant
    python3 -m venv /tmp/cedar && /tmp/cedar/bin/pip install cedar-solve pillow   # numpy < 2
    /tmp/cedar/bin/python scripts/compare_real_sky.py --images ../shared/real-sky --out out/real-sky

For every image: cedar-solve 0.5 (`Tetra3().solve_from_image`, its bundled default database)
with no hint and with `fov_estimate` = the reference field rounded to a whole degree
(`fov_max_error` 10 %), and `sextant solve IMAGE [--fov-deg F]` the same two ways. Times:
cedar's `T_solve` (identification, without its star extraction `T_extract`) and Sextant's
printed `solved in` (identification and attitude, without detection and database build).
Boresight errors are against `reference.csv` (cedar-solve's own no-hint answers).
"""
import argparse
import csv
import math
import re
import statistics
import subprocess
from pathlib import Path


def sep_deg(ra1, dec1, ra2, dec2):
    r1, d1, r2, d2 = map(math.radians, (ra1, dec1, ra2, dec2))
    c = math.sin(d1) * math.sin(d2) + math.cos(d1) * math.cos(d2) * math.cos(r1 - r2)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def sextant(exe, image, fov):
    args = [exe, "solve", str(image)] + (["--fov-deg", str(fov)] if fov else [])
    p = subprocess.run(args, capture_output=True, text=True)
    m = re.search(r"boresight RA ([-\d.]+)°, Dec ([-\d.]+)°", p.stdout)
    if p.returncode != 0 or not m:
        return None
    t = float(re.search(r"solved in ([\d.]+) ms", p.stdout).group(1))
    f = float(re.search(r"field of view ([\d.]+)°", p.stdout).group(1))
    n = int(re.search(r"(\d+) stars matched", p.stdout).group(1))
    return float(m.group(1)), float(m.group(2)), f, n, t


def cedar(t3, image, fov):
    from PIL import Image
    kw = {"fov_estimate": fov, "fov_max_error": 0.1 * fov} if fov else {}
    s = t3.solve_from_image(Image.open(image), **kw)
    if s.get("RA") is None:
        return None, s.get("T_solve")
    return (s["RA"], s["Dec"], s["FOV"], s["Matches"], s["T_solve"]), s["T_solve"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", default="../shared/real-sky")
    ap.add_argument("--sextant", default="target/release/sextant")
    ap.add_argument("--out", default="out/real-sky")
    a = ap.parse_args()
    import tetra3

    t3 = tetra3.Tetra3()
    root = Path(a.images)
    ref = {r["image"]: r for r in csv.DictReader(open(root / "reference.csv"))}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, times = [], {k: [] for k in ("cedar", "cedar_hint", "sextant", "sextant_hint")}
    solved = {k: 0 for k in times}
    for name, r in ref.items():
        fov = round(float(r["fov_deg"])) if r["fov_deg"] else 15
        cells = [name, str(fov)]
        for key, res in (
            ("cedar", cedar(t3, root / name, None)[0]),
            ("cedar_hint", cedar(t3, root / name, fov)[0]),
            ("sextant", sextant(a.sextant, root / name, None)),
            ("sextant_hint", sextant(a.sextant, root / name, fov)),
        ):
            if res is None:
                cells.append("no attitude")
                continue
            ra, dec, f, n, t = res
            times[key].append(t)
            if r["ra_deg"]:
                err = sep_deg(ra, dec, float(r["ra_deg"]), float(r["dec_deg"]))
                solved[key] += err < 0.1
                cells.append(f"{err:.3f}° / {f:.3f}° / {n} / {t:.1f} ms")
            else:
                cells.append(f"WRONG? RA {ra:.2f} Dec {dec:.2f}")
        rows.append(cells)
    lines = [
        "| image | hint (°) | cedar-solve, no hint | cedar-solve, hint | Sextant, no hint | Sextant, `--fov-deg` |",
        "|---|---|---|---|---|---|",
    ]
    lines += ["| " + " | ".join(c) + " |" for c in rows]
    lines.append(
        "| **solved within 0.1°** | | "
        + " | ".join(f"**{solved[k]}**" for k in ("cedar", "cedar_hint", "sextant", "sextant_hint"))
        + " |"
    )
    lines.append(
        "| **median solve time** | | "
        + " | ".join(
            f"**{statistics.median(times[k]):.1f} ms**" if times[k] else "-"
            for k in ("cedar", "cedar_hint", "sextant", "sextant_hint")
        )
        + " |"
    )
    text = "\n".join(lines) + "\n"
    (out / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
