#!/usr/bin/env python3
"""Put JPL's DE421 ephemeris at data/de421.bsp, from PyPI's skyfield-data package (offline).

    pip install skyfield-data==7.0.0
    python3 data/fetch_de421.py            # writes data/de421.bsp (16.8 MB), checks its SHA-256

DE421 (Folkner et al. 2008, JPL IOM 343R-08-003) covers 1899-07-28 to 2053-10-08 in NAIF's SPK
format: the Sun, the planets' barycentres, the Earth and the Moon. Sextant reads it with
sextant_core::spk ([environment] ephemeris_spk = "data/de421.bsp"); it is never fetched at run
time. The file is not in git (data/.gitignore). Like the catalog (data/make_catalog.py), it comes
from a pinned package, so every machine gets the same bytes.
"""
import hashlib
import shutil
import sys
import warnings
from pathlib import Path

SHA256 = "a20a7139da04cbc462454634918e9a9ca69127044e2cc9d4f9c16e238d2deedc"
OUT = Path(__file__).resolve().parent / "de421.bsp"


def digest(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def main():
    if OUT.exists() and digest(OUT) == SHA256:
        print(f"{OUT}: present, SHA-256 verified")
        return 0
    warnings.simplefilter("ignore")  # skyfield-data warns that its Earth-orientation table expired
    try:
        from skyfield_data import get_skyfield_data_path
    except ImportError:
        print("skyfield-data is not installed: pip install skyfield-data==7.0.0", file=sys.stderr)
        return 1
    source = Path(get_skyfield_data_path()) / "de421.bsp"
    if not source.exists():
        print(f"{source} is missing from the skyfield-data package", file=sys.stderr)
        return 1
    got = digest(source)
    if got != SHA256:
        print(f"{source}: SHA-256 {got}, expected {SHA256} (skyfield-data==7.0.0)", file=sys.stderr)
        return 1
    tmp = OUT.with_suffix(".bsp.part")
    shutil.copyfile(source, tmp)
    tmp.replace(OUT)
    print(f"{OUT}: written from {source} ({OUT.stat().st_size} bytes, SHA-256 verified)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
