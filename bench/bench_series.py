"""Benchmark: `stressgrid series` over many frames, on one process, on N processes (--jobs) and
on N MPI ranks.

Run by hand:  .venv/bin/python bench/bench_series.py [--frames 200] [--particles 20000]
Writes a stressgrid HDF5 run of FRAMES random assemblies (cached under --dir), then times the
command line end to end (start-up included, the CSV written) with --threads 1 (one process, one
thread), with the default threads, with --jobs 2, under `mpiexec -n 2` and, to show the cost of
oversubscription, `mpiexec -n 4` on the 2 cores; checks the five CSV files are byte-identical
and prints the speed-ups.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import stressgrid as sg

EXE = str(Path(sys.executable).with_name("stressgrid"))
MPIEXEC = str(Path(sys.executable).with_name("mpiexec"))


def make_run(path: Path, frames: int, particles: int):
    if path.exists():
        return
    with sg.FrameWriter(path) as out:
        for k in range(frames):
            s = sg.examples.random_assembly(particles, seed=k)
            out.append(sg.Snapshot(s.particles, s.contacts, s.wall_contacts, gravity=s.gravity,
                                   step=100 * k, time=1e-3 * k))


def timed(cmd):
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True)
    if r.returncode != 0:
        raise SystemExit(r.stderr.decode())
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--particles", type=int, default=20000)
    ap.add_argument("--shape", default="10x10x10")
    ap.add_argument("--dir", default="/tmp/sg_bench_series")
    args = ap.parse_args()
    d = Path(args.dir)
    d.mkdir(parents=True, exist_ok=True)
    run = d / f"run_{args.frames}x{args.particles}.h5"
    make_run(run, args.frames, args.particles)
    base = ["series", str(run), "--shape", args.shape, "--bounds", "fixed", "--force"]
    cases = {
        "1 process, 1 thread": [EXE, "--threads", "1", *base, "-o", str(d / "a.csv")],
        "1 process, 2 threads": [EXE, *base, "-o", str(d / "b.csv")],
        "--jobs 2": [EXE, *base, "--jobs", "2", "-o", str(d / "c.csv")],
        "mpiexec -n 2": [MPIEXEC, "-n", "2", EXE, "--threads", "1", *base, "-o",
                         str(d / "e.csv")],
        "mpiexec -n 4 (2 cores)": [MPIEXEC, "-n", "4", EXE, "--threads", "1", *base, "-o",
                                   str(d / "f.csv")],
    }
    print(f"{args.frames} frames of {args.particles:,} particles, grid {args.shape}")
    times = {}
    for name, cmd in cases.items():
        times[name] = min(timed(cmd) for _ in range(2))
        print(f"{name:22} {times[name]:7.2f} s", flush=True)
    one = times["1 process, 1 thread"]
    for name, t in times.items():
        print(f"speed-up {name:22} {one / t:5.2f}")
    csvs = [(d / f"{c}.csv").read_bytes() for c in "abcef"]
    print("CSV files identical:", all(c == csvs[0] for c in csvs))


if __name__ == "__main__":
    main()
