#!/usr/bin/env python3
"""Check a Sextant .rrd with the matching Rerun SDK (PyPI rerun-sdk 0.36.3): `rerun rrd verify`,
then read every chunk with `rerun.experimental.RrdReader` and print, as JSON, the entity paths
(with their chunk and row counts), whether a blueprint is present, the values of the scalar
series under errors/ (so the Rust test compares them with frames.csv), and for encoded images
(PNG/JPEG) the media type and the first one as Pillow decodes it (size, mode).

    check_rrd.py FILE.rrd
"""

import json
import subprocess
import sys

import pyarrow as pa
import rerun.experimental as rrx

path = sys.argv[1]
subprocess.run(["rerun", "analytics", "disable"], check=False, capture_output=True)
verify = subprocess.run(["rerun", "rrd", "verify", path], capture_output=True, text=True)

reader = rrx.RrdReader(path)
entities = {}
scalars = {}
encoded = {}
for chunk in reader.stream():
    ep = str(chunk.entity_path)
    batch = chunk.to_record_batch()
    e = entities.setdefault(ep, {"chunks": 0, "rows": 0, "columns": set()})
    e["chunks"] += 1
    e["rows"] += batch.num_rows
    for name in batch.schema.names:
        e["columns"].add(name)
    if "EncodedImage:blob" in batch.schema.names and ep not in encoded:
        import io

        from PIL import Image as PilImage

        blob = batch.column("EncodedImage:blob").to_pylist()[0][0]
        media = batch.column("EncodedImage:media_type").to_pylist()[0][0]
        with PilImage.open(io.BytesIO(bytes(blob))) as im:
            encoded[ep] = {"media_type": media, "format": im.format, "size": list(im.size), "mode": im.mode}
    if ep.startswith("/errors/"):
        for name in batch.schema.names:
            if name.endswith("scalars"):
                col = batch.column(name).to_pylist()
                vals = [v[0] if isinstance(v, list) and v else v for v in col]
                scalars.setdefault(ep, []).extend(vals)

print(json.dumps({
    "verify_rc": verify.returncode,
    "verify_out": (verify.stdout + verify.stderr)[-2000:],
    "blueprints": len(reader.blueprints()),
    "recordings": len(reader.recordings()),
    "entities": {k: {"chunks": v["chunks"], "rows": v["rows"], "columns": sorted(v["columns"])} for k, v in entities.items()},
    "scalars": scalars,
    "encoded": encoded,
}))
