"""Benchmark: peak memory and time of `stressgrid grid` on LAMMPS dumps, whole and streamed
(`--chunk`).

Run by hand:  .venv/bin/python bench/bench_stream.py [--side 70] [--chunk 100000] [--shuffle]
                                                   [--ranks 2]
Writes an atoms dump and a `compute pair/local` dump of the jittered lattice of
bench_grid_stress.py (side**3 spheres, their 6-connected neighbours in contact; with --shuffle
atom rows, ids and contact rows in random order) under --dir, then runs the command line on
them with and without --chunk (and with --ranks, under `mpiexec -n P`, which splits the contact
dump's bytes between the ranks), each in a fresh process, and prints wall time and peak
resident memory (ru_maxrss of the child: for mpiexec, of its largest process) and whether the
CSV fields are byte-identical.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_grid_stress import lattice, shuffle  # noqa: E402

EXE = str(Path(sys.executable).with_name("stressgrid"))


def write_dumps(d: Path, side: int, shuffled: bool = False):
    name = f"lattice{side}{'s' if shuffled else ''}"
    atoms, pairs = d / f"{name}.atoms.dump", d / f"{name}.pairs.dump"
    if atoms.exists() and pairs.exists():
        return atoms, pairs
    p, c, w, _ = lattice(side)
    if shuffled:
        p, c, w = shuffle(p, c, w)
        p["id"], c["i"], c["j"] = p["id"] - 1, c["i"] - 1, c["j"] - 1     # ids written + 1
    n = len(p["id"])
    x = np.column_stack([p["x"], p["y"], p["z"]])
    lo, hi = x.min(axis=0) - 1e-3, x.max(axis=0) + 1e-3
    box = "".join(f"{a:.17g} {b:.17g}\n" for a, b in zip(lo, hi))
    ids = np.asarray(p["id"]) + 1
    f = np.zeros((n, 3))
    cols = np.column_stack([ids, np.ones(n), x, np.zeros((n, 6)), f, p["radius"], p["mass"]])
    with open(atoms, "w") as fh:
        fh.write(f"ITEM: TIMESTEP\n1000\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n"
                 f"{box}ITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz fx fy fz radius "
                 f"mass\n")
        np.savetxt(fh, cols, fmt=["%d", "%d"] + ["%.17g"] * 14)
    m = len(c["i"])
    fn = np.column_stack([c["fx"], c["fy"], c["fz"]])
    rows = np.column_stack([np.arange(1, m + 1), np.asarray(c["i"]) + 1, np.asarray(c["j"]) + 1,
                            fn, np.zeros((m, 3))])
    with open(pairs, "w") as fh:
        fh.write(f"ITEM: TIMESTEP\n1000\nITEM: NUMBER OF ENTRIES\n{m}\nITEM: BOX BOUNDS ff ff "
                 f"ff\n{box}ITEM: ENTRIES index patom1 patom2 fx fy fz p1 p2 p3\n")
        np.savetxt(fh, rows, fmt=["%d", "%d", "%d"] + ["%.17g"] * 6)
    return atoms, pairs


_WRAP = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
         "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); "
         "sys.exit(r.returncode)")


def run(cmd, env=None):
    """Wall time and peak resident memory (MiB) of a command, in its own wrapper process so
    each run's peak is its own (for mpiexec: the largest of its processes)."""
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _WRAP, *cmd], capture_output=True, env=env)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(r.stderr.decode())
    peak = int(r.stderr.decode().strip().splitlines()[-1])
    return wall, peak / 1024


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", type=int, default=70)
    ap.add_argument("--chunk", type=int, default=100_000)
    ap.add_argument("--dir", default="/tmp/sg_bench_stream")
    ap.add_argument("--shuffle", action="store_true")
    ap.add_argument("--ranks", type=int, default=0, help="also under mpiexec -n RANKS")
    ap.add_argument("--block-rows", type=int, default=0,
                    help="STRESSGRID_BLOCK_ROWS for every run (a frame is split over at most "
                         "as many ranks as it has blocks)")
    args = ap.parse_args()
    env = dict(os.environ)
    if args.block_rows:
        env["STRESSGRID_BLOCK_ROWS"] = str(args.block_rows)
    d = Path(args.dir)
    d.mkdir(parents=True, exist_ok=True)
    atoms, pairs = write_dumps(d, args.side, args.shuffle)
    mb = (atoms.stat().st_size + pairs.stat().st_size) / 1e6
    print(f"{args.side ** 3:,} atoms{' (shuffled)' if args.shuffle else ''}; dumps {mb:.0f} MB "
          f"(contacts {pairs.stat().st_size / 1e6:.0f} MB); block rows "
          f"{args.block_rows or 'default'}")
    base = [EXE, "grid", str(atoms), str(pairs), "--shape", "20x20x20", "--force"]
    t_s, m_s = run(base + ["--chunk", str(args.chunk), "-o", str(d / "streamed.csv")], env)
    print(f"--chunk {args.chunk}: {t_s:.2f} s, peak {m_s:.0f} MiB")
    t_w, m_w = run(base + ["-o", str(d / "whole.csv")], env)
    print(f"whole frame: {t_w:.2f} s, peak {m_w:.0f} MiB")
    same = (d / "streamed.csv").read_bytes() == (d / "whole.csv").read_bytes()
    if args.ranks:
        mpiexec = str(Path(sys.executable).with_name("mpiexec"))
        t_m, m_m = run([mpiexec, "-n", str(args.ranks)] + base + ["-o", str(d / "ranks.csv")],
                       env)
        print(f"mpiexec -n {args.ranks}: {t_m:.2f} s, peak {m_m:.0f} MiB")
        same = same and (d / "ranks.csv").read_bytes() == (d / "whole.csv").read_bytes()
    print(f"fields identical: {same}")


if __name__ == "__main__":
    main()
