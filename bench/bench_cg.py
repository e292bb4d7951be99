"""Benchmark: coarse-graining millions of contacts (issue targets: Lucy, w = 2 r̄, a 50³ mesh,
3 M contacts in shuffled order: >= 2 M contacts/s on one core, >= 1.8x on two; a depth profile
(dims="z") >= 20 M contacts/s; memory <= 2x the input arrays).

Run by hand:  .venv/bin/python bench/bench_cg.py [--side 100] [--mesh 50] [--threads 1,2]
Results go to docs/results/bench_cg.txt (pasted from what it prints).

The assembly is bench_grid_stress.py's: a jittered cubic lattice of side**3 spheres (radius
0.55 mm, spacing 1 mm) with its 6-connected neighbours in contact (side = 100: 1,000,000
particles, 2,970,000 contacts) and floor contacts, rows and ids shuffled. The first call on a
frame orders its particles and contacts (kept with the snapshot, reused by every later
coarse-graining of it) and is reported apart; the others are the best of three (numba
compilation excluded). The mesh spans the particles' extent.
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import numpy as np

import stressgrid as sg
from bench_grid_stress import best, lattice, shuffle


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", type=int, default=100)
    ap.add_argument("--mesh", type=int, default=50)
    ap.add_argument("--threads", default="1,2")
    args = ap.parse_args()
    small = sg.examples.random_assembly(30, seed=0)
    for dims, mesh in (("xyz", 3), ("z", 3)):
        sg.coarse_grain(small, "lucy", 1e-3, mesh=mesh, dims=dims)
    particles, contacts, walls, nbytes = lattice(args.side)
    particles, contacts, walls = shuffle(particles, contacts, walls)
    snap = sg.Snapshot(particles, contacts, walls)
    nc = snap.n_contacts
    rbar = float(np.mean(snap.bounding_radius))
    w = 2 * rbar
    print(f"{snap.n_particles:,} particles, {nc:,} contacts (shuffled), {snap.n_wall_contacts:,} "
          f"wall contacts; input arrays {nbytes / 2**20:.0f} MiB; Lucy, width (cutoff radius) "
          f"{w * 1e3:.2f} mm = 2 r_mean")
    t = time.perf_counter()
    sg.coarse_grain(snap, "lucy", w, mesh=args.mesh)
    t_first = time.perf_counter() - t
    print(f"first call, {args.mesh}^3 mesh (with the one-off ordering of the frame's particles "
          f"and contacts, kept with the snapshot): {t_first:.3f} s = {nc / t_first / 1e6:.2f} "
          f"M contacts/s")
    for nt in (int(t) for t in args.threads.split(",")):
        with sg.threads(nt):
            t3 = best(lambda: sg.coarse_grain(snap, "lucy", w, mesh=args.mesh))
            tz = best(lambda: sg.coarse_grain(snap, "lucy", w, mesh=args.mesh, dims="z"))
        print(f"threads {nt}: {args.mesh}^3 mesh {t3:.3f} s = {nc / t3 / 1e6:.2f} M contacts/s; "
              f"depth profile (dims z, {args.mesh} points) {tz:.3f} s = "
              f"{nc / tz / 1e6:.2f} M contacts/s")
    fresh = sg.Snapshot(particles, contacts, walls)
    tracemalloc.start()
    sg.coarse_grain(fresh, "lucy", w, mesh=args.mesh)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"peak additional memory (tracemalloc) of a {args.mesh}^3 field from a fresh snapshot "
          f"(the ordering included): {peak / 2**20:.0f} MiB "
          f"= {peak / nbytes:.2f} x the input arrays")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max resident set size of the whole process: {rss:.0f} MiB")


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"({time.perf_counter() - t0:.0f} s in all)")
