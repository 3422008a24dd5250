#!/usr/bin/env python3
"""How often does this machine take the CPU away? Runs a fixed ~1.4 ms busy loop back to back for
SECONDS (default 20) and prints the distribution of its durations: on an idle bare-metal core every
run takes the same time; on a shared VM some runs stretch by tens of milliseconds. Used to explain
the latency tail in docs/benchmarks.md.

    python3 scripts/vm_stalls.py [SECONDS]
"""
import sys
import time


def steal_ticks():
    with open("/proc/stat") as f:
        return int(f.readline().split()[8])


seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
s0 = steal_ticks()
end = time.time() + seconds
d = []
while time.time() < end:
    t = time.perf_counter()
    s = 0
    for k in range(20000):
        s += k
    d.append((time.perf_counter() - t) * 1e3)
s1 = steal_ticks()
d.sort()
n = len(d)
print(f"runs {n}: p50 {d[n // 2]:.2f} ms, p99 {d[int(n * 0.99)]:.2f} ms, max {d[-1]:.1f} ms; "
      f"beyond 10 ms: {sum(x > 10 for x in d)}, beyond 30 ms: {sum(x > 30 for x in d)}; "
      f"steal {s1 - s0} ticks in {seconds:g} s")
