"""Benchmark: grid_stress (Bagi) throughput against the number of contacts, in lattice order and
shuffled, on 1 and 2 threads, and the peak memory; a figure and a table. The throughput is the
best of three calls on one snapshot; the first call (which reorders a shuffled frame once for
all later calls) is reported beside it.

Run by hand:  .venv/bin/python bench/bench_scaling.py [--sides 20,40,70,100,140]
Each size runs in a fresh process per thread count (NUMBA_NUM_THREADS is fixed at start-up).
The grid keeps about 8 particles a cell (side/2 cells a side). Writes
docs/results/scaling.csv and docs/figures/scaling.png.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time, resource, tracemalloc
sys.path.insert(0, sys.argv[1])
import numpy as np, stressgrid as sg
from bench_grid_stress import lattice, shuffle
side, order = int(sys.argv[2]), sys.argv[3]
sg.grid_stress(sg.examples.random_assembly(30, seed=0), "bagi", (2, 2, 2))
p, c, w, nbytes = lattice(side)
if order == "shuffled":
    p, c, w = shuffle(p, c, w)
snap = sg.Snapshot(p, c, w)
shape = (max(1, side // 2),) * 3
t = time.perf_counter(); sg.grid_stress(snap, "bagi", shape); first = time.perf_counter() - t
times = []
for _ in range(3):
    t = time.perf_counter(); sg.grid_stress(snap, "bagi", shape); times.append(time.perf_counter() - t)
tracemalloc.start(); sg.grid_stress(snap, "bagi", shape); _, peak = tracemalloc.get_traced_memory()
print(json.dumps({"side": side, "order": order, "contacts": snap.n_contacts,
                  "seconds": min(times), "first_seconds": first, "peak_mib": peak / 2**20, "input_mib": nbytes / 2**20,
                  "rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sides", default="20,40,70,100,140")
    args = ap.parse_args()
    rows = []
    for side in [int(s) for s in args.sides.split(",")]:
        for order in ("lattice", "shuffled"):
            for threads in (1, 2):
                env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
                out = subprocess.run([sys.executable, "-c", CHILD, str(ROOT / "bench"), str(side),
                                      order], capture_output=True, env=env, check=True)
                r = json.loads(out.stdout.decode().strip().splitlines()[-1])
                r["threads"] = threads
                r["mcontacts_per_s"] = r["contacts"] / r["seconds"] / 1e6
                r["first_mcontacts_per_s"] = r["contacts"] / r["first_seconds"] / 1e6
                rows.append(r)
                print(f"{r['contacts']:>11,} contacts  {order:8}  {threads} thread(s)  "
                      f"{r['mcontacts_per_s']:6.1f} M contacts/s  peak {r['peak_mib']:7.1f} MiB "
                      f"({r['peak_mib'] / r['input_mib']:.2f}x input)", flush=True)
    import pandas as pd

    table = pd.DataFrame(rows)
    csv = ROOT / "docs" / "results" / "scaling.csv"
    csv.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(csv, index=False, float_format="%.6g")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for (order, threads), sub in table.groupby(["order", "threads"]):
        style = "-" if threads == 1 else "--"
        marker = "o" if order == "lattice" else "s"
        a1.plot(sub["contacts"], sub["mcontacts_per_s"], style, marker=marker,
                label=f"{order}, {threads} thread{'s' if threads > 1 else ''}")
        if order == "shuffled" and threads == 1:
            a1.plot(sub["contacts"], sub["first_mcontacts_per_s"], ":", marker="x", color="0.4",
                    label="shuffled, 1 thread, first call (with the one-off reordering)")
    a1.set_xscale("log")
    a1.set_xlabel("contacts")
    a1.set_ylabel("grid_stress Bagi [M contacts/s]")
    a1.set_title("throughput (grid of side/2 cells a side)", fontsize=10)
    a1.grid(alpha=0.3, which="both")
    a1.legend(fontsize=8)
    one = table[(table["threads"] == 1) & (table["order"] == "lattice")]
    a2.loglog(one["contacts"], one["peak_mib"], "o-", label="peak extra memory (tracemalloc)")
    a2.loglog(one["contacts"], one["input_mib"], "k:", label="the snapshot's input arrays")
    a2.set_xlabel("contacts")
    a2.set_ylabel("MiB")
    a2.set_title("memory of one grid_stress call", fontsize=10)
    a2.grid(alpha=0.3, which="both")
    a2.legend(fontsize=8)
    png = ROOT / "docs" / "figures" / "scaling.png"
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=120)
    print(f"wrote {csv} and {png}")


if __name__ == "__main__":
    main()
