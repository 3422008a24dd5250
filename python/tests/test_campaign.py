"""Campaigns through the Python package: a Dask LocalCluster (two worker processes) runs the
shards and must give the table the CLI gives in one process, byte for byte; pyarrow, a Parquet
reader nobody here wrote, reads it.

SEXTANT_BIN names the `sextant` binary (launch-scripts/test sets it); without it the test looks
in $CARGO_TARGET_DIR/release and target/release, and fails if there is none.
"""

import os
import pathlib
import subprocess

import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from dask.distributed import Client, LocalCluster

import sextant
from sextant.campaign import run_dask

REPO = pathlib.Path(__file__).resolve().parents[2]
CONFIG = REPO / "campaigns" / "exposure-by-algorithm.toml"


def _sextant_bin() -> str:
    candidates = [os.environ.get("SEXTANT_BIN")]
    if os.environ.get("CARGO_TARGET_DIR"):
        candidates.append(os.path.join(os.environ["CARGO_TARGET_DIR"], "release", "sextant"))
    candidates.append(str(REPO / "target" / "release" / "sextant"))
    for c in candidates:
        if c and os.access(c, os.X_OK):
            return c
    raise AssertionError(f"no sextant binary: set SEXTANT_BIN (looked at {candidates})")


def test_a_dask_local_cluster_gives_the_clis_table(tmp_path):
    cli = tmp_path / "cli"
    subprocess.run([_sextant_bin(), "campaign", str(CONFIG), "--out", str(cli)], check=True, cwd=REPO)
    out = tmp_path / "dask"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            summary = run_dask(CONFIG, out, shards=5, client=client)
            assert summary["rows"] == 24 and summary["parts"] == 5
            assert summary["statuses"] == ["written"] * 5
            assert (out / "campaign.parquet").read_bytes() == (cli / "campaign.parquet").read_bytes()
            # Again: every part is complete, nothing runs, the same table.
            again = run_dask(CONFIG, out, shards=5, client=client)
            assert again["statuses"] == ["complete"] * 5
    assert (out / "campaign.parquet").read_bytes() == (cli / "campaign.parquet").read_bytes()
    assert pathlib.Path(summary["report"]).read_text().startswith("# Campaign ")

    t = pq.read_table(out / "campaign.parquet")
    assert t.num_rows == 24
    assert t.column("index").to_pylist() == list(range(24))
    assert sorted(set(t.column("algorithm").to_pylist())) == ["cog_threshold", "gauss_fit"]
    assert sorted(set(t.column("model.exposure_s").to_pylist())) == [0.05, 0.1, 0.2]
    # Grid order: exposure slowest, then algorithm, then the 4 repeats.
    assert t.column("model.exposure_s").to_pylist()[:8] == [0.05] * 8
    assert t.column("algorithm").to_pylist()[:8] == ["gauss_fit"] * 4 + ["cog_threshold"] * 4
    solved = t.column("solved").to_pylist()
    assert solved == [o == "solved" for o in t.column("outcome").to_pylist()]
    errs = t.column("cross_boresight_err_arcsec").to_pylist()
    assert all((e is not None) == s for e, s in zip(errs, solved))
    assert sum(solved) >= 22, t.column("outcome").to_pylist()
    assert pc.max(t.column("cross_boresight_err_arcsec")).as_py() < 10.0
    assert len(set(t.column("seed").to_pylist())) == 24
    meta = pq.read_metadata(out / "campaign.parquet").metadata
    assert meta[b"sextant.campaign_runs"] == b"24"


def test_campaign_calls_raise_value_errors_with_the_clis_words(tmp_path):
    assert sextant.campaign_runs(CONFIG) == 24
    with pytest.raises(ValueError, match="need 0 <= I < N"):
        sextant.campaign_shard(CONFIG, tmp_path, 5, 5)
    bad = tmp_path / "bad.toml"
    bad.write_text('[[axis]]\nfield = "algorithm"\nvalues = ["nope"]\n')
    with pytest.raises(ValueError, match="axis 1"):
        sextant.campaign_runs(bad)
    with pytest.raises(ValueError, match="a campaign directory"):
        sextant.campaign_merge(tmp_path / "empty")
    # One shard of three from Python, then the merge names the two missing.
    assert sextant.campaign_shard(CONFIG, tmp_path / "c", 1, 3) == "written"
    with pytest.raises(ValueError, match="2 of 3 parts missing: shards 0/3, 2/3"):
        sextant.campaign_merge(tmp_path / "c")


def test_the_dask_driver_script_runs_on_a_real_scheduler(tmp_path):
    """campaigns/dask-run.py against `dask scheduler` and two `dask worker` processes on loopback
    (what a user's cluster is): the CLI's table, byte for byte; an unreachable scheduler is a
    clear error."""
    import socket
    import sys
    import time

    cli = tmp_path / "cli"
    subprocess.run([_sextant_bin(), "campaign", str(CONFIG), "--out", str(cli)], check=True, cwd=REPO)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    bindir = pathlib.Path(sys.executable).parent
    procs = [
        subprocess.Popen(
            [str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0",
             "--no-show"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
    ]
    try:
        time.sleep(1)
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [str(bindir / "dask"), "worker", address, "--nthreads", "1", "--no-dashboard",
                     "--local-directory", str(tmp_path / "dask-worker")],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                )
            )
        out = tmp_path / "dask"
        run = subprocess.run(
            [sys.executable, str(REPO / "campaigns" / "dask-run.py"), address, str(CONFIG), str(out), "--shards", "4"],
            capture_output=True, text=True, timeout=300, cwd=REPO,
        )
        assert run.returncode == 0, run.stderr
        assert "merged 24 runs from 4 parts (written 4)" in run.stdout, run.stdout
        assert (out / "campaign.parquet").read_bytes() == (cli / "campaign.parquet").read_bytes()
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        dead = s.getsockname()[1]
    bad = subprocess.run(
        [sys.executable, str(REPO / "campaigns" / "dask-run.py"), f"tcp://127.0.0.1:{dead}", str(CONFIG),
         str(tmp_path / "x"), "--shards", "2", "--timeout", "2"],
        capture_output=True, text=True, timeout=120, cwd=REPO,
    )
    assert bad.returncode == 1 and "cannot reach the scheduler" in bad.stderr, bad.stderr
