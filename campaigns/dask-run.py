#!/usr/bin/env python3
"""A Sextant campaign on a running Dask cluster: one task per shard, retried by Dask, then merged.

    python campaigns/dask-run.py tcp://SCHEDULER:8786 CONFIG.toml OUT_DIR --shards 8

OUT_DIR must be visible to every worker (a shared file system). Workers need the `sextant`
Python package (the wheel of python/, docs/python.md). A shard whose part is already complete
is skipped, so running the same command again after a failure finishes the campaign.
"""

import argparse
import sys

from dask.distributed import Client

from sextant.campaign import run_dask


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scheduler", help="the scheduler's address, e.g. tcp://10.0.0.5:8786")
    p.add_argument("config", help="the campaign file (docs/campaigns.md)")
    p.add_argument("out", help="the output directory, on a file system every worker sees")
    p.add_argument("--shards", type=int, required=True, help="the number of shards (tasks)")
    p.add_argument("--threads-per-shard", type=int, default=1, help="worker threads each shard uses")
    p.add_argument("--retries", type=int, default=2, help="how often Dask retries a failed shard")
    p.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for the scheduler")
    a = p.parse_args()
    try:
        client = Client(a.scheduler, timeout=a.timeout)
    except OSError as e:
        print(f"dask-run: cannot reach the scheduler at {a.scheduler}: {e}", file=sys.stderr)
        return 1
    with client:
        s = run_dask(
            a.config, a.out, shards=a.shards, client=client, threads_per_shard=a.threads_per_shard, retries=a.retries
        )
    statuses = ", ".join(f"{k} {v}" for k, v in sorted(_count(s["statuses"]).items()))
    print(f"merged {s['rows']} runs from {s['parts']} parts ({statuses}) -> {s['table']}; report {s['report']}")
    return 0


def _count(statuses):
    out: dict[str, int] = {}
    for v in statuses:
        out[v] = out.get(v, 0) + 1
    return out


if __name__ == "__main__":
    sys.exit(main())
