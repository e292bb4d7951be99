"""Benchmark: the speed-up of a deposition on 2 MPI ranks, refdem against LIGGGHTS (issue 19).

Run by hand:  .venv/bin/python bench/bench_deposit_mpi.py [--steps 40000] [--blocks 2,1,1]
              [--repeat N] [--no-liggghts | --no-refdem]

The case is bench/deposit_20k.toml: 20,000 spheres of 1.5 mm dropped from a lattice, the
paper's material, 40,000 steps. refdem runs it on 1 and 2 ranks (the venv's mpiexec), with the
default [parallel] (or ``--blocks``); LIGGGHTS 3.8 (Debian's ``liggghts``, under Debian's
``mpirun``) runs the same initial state (refdem's data file) with the same contact law, walls,
time step and steps, on 1 and 2 processes, with its default decomposition (or
``--liggghts-processors 2,1,1``, the layout refdem chooses). Each engine's
speed-up is its own 1-process time over its 2-process time (LIGGGHTS: its "Loop time"; refdem:
the wall time of the run's steps, from run.txt). Prints one line per run and the speed-ups;
paste them into docs/results/bench_deposit_mpi.txt.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "bench" / "deposit_20k.toml"
sys.path.insert(0, str(ROOT / "bench"))


def refdem_time(ranks, steps, blocks, work):
    text = CASE.read_text().replace("steps = 40000", f"steps = {steps}")
    if blocks:
        text += f"\n[parallel]\nblocks = [{blocks}]\n"
    case = work / f"case_{ranks}.toml"
    case.write_text(text)
    out = work / f"refdem_{ranks}"
    cmd = [sys.executable, "-m", "refdem", "run", str(case), "--out", str(out), "--force",
           "--quiet"]
    if ranks > 1:
        cmd = [str(Path(sys.executable).with_name("mpiexec")), "-n", str(ranks),
               sys.executable, "-m", "mpi4py"] + cmd[1:]
    subprocess.run(cmd, check=True)
    info = dict(line.split(maxsplit=1) for line in (out / "run.txt").read_text().splitlines())
    return float(info["wall_seconds"]), info.get("blocks", "")


def liggghts_time(ranks, steps, work, processors=""):
    """LIGGGHTS on the same initial state (refdem's data file of the case); ``processors``
    ("2,1,1") sets its decomposition (its ``processors`` command), else its default."""
    import bench_refdem as B

    import refdem

    exe = shutil.which("liggghts")
    if exe is None:
        return None
    case = tomllib.loads(CASE.read_text())
    m = case["material"]
    data = work / "initial.data"
    if not data.exists():
        refdem.Simulation.from_config(CASE, progress=False).write_data_file(data)
    b = m["damping_ratio"] * math.sqrt(6 / 5)
    e = math.exp(-math.pi * b / math.sqrt(1 - b * b))
    lo, hi = case["container"]["lo"], case["container"]["hi"]
    deck = work / "in.deposit"
    text = B.DECK
    if processors:
        text = text.replace("read_data", f"processors {processors.replace(',', ' ')}\nread_data")
    deck.write_text(text.format(data=data, skin=0.2 * case["particles"]["radius"],
                                  E=m["youngs_modulus"], nu=m["poisson_ratio"], e=e,
                                  mu=m["friction"], dt=case["run"]["dt"], xlo=lo[0], ylo=lo[1],
                                  zlo=lo[2], xhi=hi[0], yhi=hi[1], steps=steps))
    log = work / f"log.liggghts_{ranks}"
    cmd = [exe, "-in", str(deck), "-log", str(log)]
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
    r = subprocess.run(cmd, cwd=work, capture_output=True, text=True)
    loops = [float(line.split()[3]) for line in log.read_text().splitlines()
             if line.startswith("Loop time of")] if log.exists() else []
    if r.returncode != 0 or len(loops) < 2:
        print("LIGGGHTS failed:", r.stdout[-1500:], r.stderr[-1500:])
        return None
    return loops[-1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=40000)
    ap.add_argument("--blocks", default="", help="refdem's [parallel] blocks, e.g. 2,1,1")
    ap.add_argument("--no-liggghts", action="store_true")
    ap.add_argument("--liggghts-processors", default="",
                    help="LIGGGHTS's decomposition on 2 processes, e.g. 2,1,1 (default: its own)")
    ap.add_argument("--no-refdem", action="store_true")
    ap.add_argument("--repeat", type=int, default=1,
                    help="refdem's pair of runs (1 rank, then 2) this many times, one after the "
                         "other; the speed-up of each pair and their median (this VM's speed "
                         "drifts by 10-40 %% over minutes)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        times = {}
        ratios = []
        for _ in range(0 if args.no_refdem else args.repeat):
            for ranks in (1, 2):
                t, blocks = refdem_time(ranks, args.steps, args.blocks, work)
                times[("refdem", ranks)] = t
                print(f"refdem   {ranks} rank(s), blocks {blocks}: {args.steps} steps in "
                      f"{t:.1f} s", flush=True)
            ratios.append(times[("refdem", 1)] / times[("refdem", 2)])
            if args.repeat > 1:
                print(f"refdem: pair {len(ratios)}: speed-up {ratios[-1]:.2f}", flush=True)
        if args.repeat > 1:
            print(f"refdem: median speed-up of {len(ratios)} pairs {np.median(ratios):.2f} "
                  f"(from {min(ratios):.2f} to {max(ratios):.2f})")
        if not args.no_liggghts:
            for ranks in (1, 2):
                t = liggghts_time(ranks, args.steps, work,
                                  args.liggghts_processors if ranks > 1 else "")
                if t is not None:
                    times[("liggghts", ranks)] = t
                    how = f", processors {args.liggghts_processors}" if \
                        args.liggghts_processors and ranks > 1 else ""
                    print(f"LIGGGHTS {ranks} process(es){how}: {args.steps} steps in {t:.1f} s "
                          f"(loop time)", flush=True)
        for engine in ("refdem", "liggghts") if args.repeat == 1 else ("liggghts",):
            if (engine, 1) in times and (engine, 2) in times:
                print(f"{engine}: speed-up on 2 ranks {times[(engine, 1)] / times[(engine, 2)]:.2f}")


if __name__ == "__main__":
    main()
