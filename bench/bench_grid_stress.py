"""Benchmark: grid_stress on millions of contacts from in-memory arrays (one core).

Run by hand:  .venv/bin/python bench/bench_grid_stress.py [--side 100] [--grid 50] [--shuffle]
Writes nothing; paste the printed lines into docs/performance.md. The first ``grid_stress`` call
on a shuffled snapshot includes its one-off reordering (kept with the snapshot and reused by
every later call); the others are the best of three.

The assembly is a jittered cubic lattice of side**3 spheres with its 6-connected neighbours in
contact (side = 100 gives 1,000,000 particles and 2,970,000 contacts) and a floor contact under
the bottom layer; forces are random. Timings exclude numba compilation (a warm-up call on a
tiny snapshot first) and Snapshot construction (reported separately). ``--shuffle`` permutes
the particle rows, renumbers the ids at random and permutes the contact rows, as real dumps are
(YADE and MercuryDPM interaction lists, LAMMPS after atom sorting, per-processor files).
"""

from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc

import numpy as np

import stressgrid as sg


def lattice(side: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    h = 1e-3
    idx = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    n = len(idx)
    x = (idx + 0.5) * h + rng.uniform(-0.05, 0.05, (n, 3)) * h
    r = np.full(n, 0.55 * h)
    flat = np.arange(n).reshape(side, side, side)
    pi, pj = [], []
    for axis in range(3):
        a = np.take(flat, np.arange(side - 1), axis=axis).ravel()
        b = np.take(flat, np.arange(1, side), axis=axis).ravel()
        pi.append(a)
        pj.append(b)
    pi = np.concatenate(pi)
    pj = np.concatenate(pj)
    mid = 0.5 * (x[pi] + x[pj])
    f = rng.normal(0, 1e-3, (len(pi), 3))
    bottom = flat[:, :, 0].ravel()
    wpt = x[bottom] - [0, 0, 0.5 * h]
    particles = {"id": np.arange(n), "x": x[:, 0], "y": x[:, 1], "z": x[:, 2],
                 "vx": np.zeros(n), "vy": np.zeros(n), "vz": np.zeros(n),
                 "wx": rng.normal(size=n), "wy": rng.normal(size=n), "wz": rng.normal(size=n),
                 "radius": r, "mass": np.full(n, 1e-6)}
    contacts = {"i": pi, "j": pj, "cx": mid[:, 0], "cy": mid[:, 1], "cz": mid[:, 2],
                "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2]}
    walls = {"i": bottom, "wall": np.zeros(len(bottom), np.int64), "cx": wpt[:, 0],
             "cy": wpt[:, 1], "cz": wpt[:, 2], "fx": np.zeros(len(bottom)),
             "fy": np.zeros(len(bottom)), "fz": np.full(len(bottom), 1e-5)}
    nbytes = sum(np.asarray(v).nbytes for d in (particles, contacts, walls) for v in d.values())
    return particles, contacts, walls, nbytes


def shuffle(particles, contacts, walls, seed=1):
    """Rows of particles and contacts in random order, ids a random permutation."""
    rng = np.random.default_rng(seed)
    n = len(particles["id"])
    new_id = rng.permutation(n) + 1
    prow = rng.permutation(n)
    particles = {k: np.asarray(v)[prow] for k, v in particles.items()}
    particles["id"] = new_id[prow]
    crow = rng.permutation(len(contacts["i"]))
    contacts = {k: np.asarray(v)[crow] for k, v in contacts.items()}
    contacts["i"] = new_id[contacts["i"]]
    contacts["j"] = new_id[contacts["j"]]
    walls = dict(walls)
    walls["i"] = new_id[np.asarray(walls["i"])]
    return particles, contacts, walls


def best(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", type=int, default=100)
    ap.add_argument("--grid", type=int, default=50)
    ap.add_argument("--shuffle", action="store_true", help="rows and ids in random order")
    args = ap.parse_args()
    small = sg.examples.random_assembly(30, seed=0)
    sg.grid_stress(small, shape=(2, 2, 2), formulas="all")       # compile / load the kernels
    particles, contacts, walls, nbytes = lattice(args.side)
    if args.shuffle:
        particles, contacts, walls = shuffle(particles, contacts, walls)
    t = time.perf_counter()
    snap = sg.Snapshot(particles, contacts, walls)
    t_build = time.perf_counter() - t
    nc = snap.n_contacts
    shape = (args.grid,) * 3
    print(f"{snap.n_particles:,} particles, {nc:,} contacts, {snap.n_wall_contacts:,} wall "
          f"contacts ({'shuffled' if args.shuffle else 'lattice order'}); input arrays "
          f"{nbytes / 2**20:.0f} MiB; grid {shape}; "
          f"OMP/numba threads {os.environ.get('NUMBA_NUM_THREADS', 'default')}")
    print(f"Snapshot construction and validation: {t_build:.3f} s")
    t_first = best(lambda: sg.grid_stress(snap, "bagi", shape), repeat=1)
    print(f"grid_stress bagi, first call (with the one-off reordering of a shuffled frame): "
          f"{t_first:.3f} s = {nc / t_first / 1e6:.1f} M contacts/s")
    t_bagi = best(lambda: sg.grid_stress(snap, "bagi", shape))
    print(f"grid_stress bagi: {t_bagi:.3f} s = {nc / t_bagi / 1e6:.1f} M contacts/s")
    snap2 = sg.Snapshot(particles, contacts, walls)   # fresh: kinematics not cached
    t_all_first = best(lambda: sg.grid_stress(snap2, shape=shape, formulas="all"), repeat=1)
    t_all = best(lambda: sg.grid_stress(snap, shape=shape, formulas="all"))
    print(f"grid_stress all seven (kinematics derived, first call): {t_all_first:.3f} s = "
          f"{nc / t_all_first / 1e6:.1f} M contacts/s")
    print(f"grid_stress all seven (kinematics cached): {t_all:.3f} s = "
          f"{nc / t_all / 1e6:.1f} M contacts/s")
    snap3 = sg.Snapshot(particles, contacts, walls)
    tracemalloc.start()
    sg.grid_stress(snap3, shape=shape, formulas="all")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"peak additional memory (tracemalloc), all seven from a fresh snapshot: "
          f"{peak / 2**20:.0f} MiB = {peak / nbytes:.2f} x the input arrays")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max resident set size of the whole process: {rss:.0f} MiB")


if __name__ == "__main__":
    main()
