#!/usr/bin/env python3
"""Pack the `sextant` wheel from the workspace build's extension module.

    python3 python/pack_wheel.py TARGET_DIR/release/lib_sextant.so OUT_DIR

The workspace build (`cargo build --release --workspace --features ...`, launch-scripts/cargo-env)
already compiles python/ as a cdylib, abi3 for CPython >= 3.9. maturin builds the same module
again with the python crate's features alone, which compiles ~76 dependencies a second time
(256 s in the test command on 2 cores); this packs the module that is there into a wheel with the
layout maturin gives (pyproject.toml: module `sextant._sextant`, package `sextant/`): the module
stripped of its debug information, the package's Python files, and a `.dist-info` with METADATA,
WHEEL and RECORD (PEP 427). Prints the wheel's path.
"""

import base64
import hashlib
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import zipfile

HERE = pathlib.Path(__file__).resolve().parent
TAG = "cp39-abi3-linux_x86_64"


def version() -> str:
    text = (HERE.parent / "Cargo.toml").read_text()
    m = re.search(r'^\[workspace\.package\][^\[]*?^version\s*=\s*"([^"]+)"', text, re.M | re.S)
    if not m:
        raise SystemExit("pack_wheel: no [workspace.package] version in Cargo.toml")
    return m.group(1)


def record_line(name: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}"


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    module, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    if not module.is_file():
        print(f"pack_wheel: {module} is missing: build the workspace first (launch-scripts/cargo-env)", file=sys.stderr)
        return 1
    v = version()
    with tempfile.TemporaryDirectory() as tmp:
        stripped = pathlib.Path(tmp) / "_sextant.abi3.so"
        subprocess.run(["strip", "--strip-unneeded", "-o", str(stripped), str(module)], check=True)
        files = {f"sextant/{p.name}": p.read_bytes() for p in sorted((HERE / "sextant").iterdir()) if p.is_file()}
        files["sextant/_sextant.abi3.so"] = stripped.read_bytes()
    info = f"sextant-{v}.dist-info"
    pyproject = (HERE / "pyproject.toml").read_text()
    summary = re.search(r'^description\s*=\s*"([^"]*)"', pyproject, re.M)
    files[f"{info}/METADATA"] = (
        "Metadata-Version: 2.1\n"
        "Name: sextant\n"
        f"Version: {v}\n"
        f"Summary: {summary.group(1) if summary else 'Sextant'}\n"
        "License: Apache-2.0\n"
        "Requires-Python: >=3.9\n"
        "Requires-Dist: numpy>=1.21\n"
    ).encode()
    files[f"{info}/WHEEL"] = (
        f"Wheel-Version: 1.0\nGenerator: sextant pack_wheel.py\nRoot-Is-Purelib: false\nTag: {TAG}\n"
    ).encode()
    record = "\n".join(record_line(n, d) for n, d in files.items()) + f"\n{info}/RECORD,,\n"
    files[f"{info}/RECORD"] = record.encode()
    out.mkdir(parents=True, exist_ok=True)
    wheel = out / f"sextant-{v}-{TAG}.whl"
    with zipfile.ZipFile(wheel, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            zi = zipfile.ZipInfo(name, date_time=(2026, 1, 1, 0, 0, 0))
            zi.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            zi.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(zi, data)
    print(wheel)
    return 0


if __name__ == "__main__":
    sys.exit(main())
