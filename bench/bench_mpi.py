"""Benchmark: refdem on 1 and 2 MPI ranks (one numba thread each) on a bed of spheres.

Run by hand:  .venv/bin/python bench/bench_mpi.py [--n 50000] [--steps 2000] [--bed lattice]

The bed (``--bed settled``, the default): n settled spheres of 1.5 mm, made of n / 10,000 copies
of bench_refdem's settled 10,000-sphere bed side by side along x (the walls between them
removed; settling 50,000 spheres directly would take over an hour here). ``--bed lattice``: a
simple cubic lattice with a 1e-4 relative overlap (the earlier benchmark). The paper's material,
five walls, gravity, dt = 5e-7 s. Each
rank count runs under the venv's mpiexec after a warm-up; rank 0 reports particle-steps per
second, the time per step split into compute (kernels) and communication (ghost exchange and
the per-step reductions, waiting included), rebuild time (migration, ghost selection, pair list),
and the ghost fraction (ghosts / owned particles).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def worker(n, steps, out, bed):
    from mpi4py import MPI

    sys.path.insert(0, str(Path(__file__).parent))
    import bench_refdem as B

    import refdem

    comm = MPI.COMM_WORLD
    if bed == "settled":
        x, (lo, hi) = B.settled_tiled(n)
    else:
        (x, hi), lo = B.packed(n), [0.0, 0.0, 0.0]
    sim = refdem.Simulation.from_state(
        x, np.full(len(x), B.R), material=B.MATERIAL,
        container=dict(lo=lo, hi=hi, walls=["x-", "x+", "y-", "y+", "z-"]),
        run=dict(dt=5e-7, steps=1), progress=False,
        parallel={"blocks": [comm.size, 1, 1], "rebalance_every": 100})
    sim.advance(200)                          # warm-up: compiled, contacts formed, and the
    sim.dom.rebalance_every = 0               # cuts balanced by count once (at step 100)
    best = None
    for _ in range(3):                        # best of three (this VM's timing noise is ~15 %)
        for k in sim.timing:
            sim.timing[k] = 0.0
        comm.Barrier()
        t = time.perf_counter()
        sim.advance(steps)
        comm.Barrier()
        wall = comm.allreduce(time.perf_counter() - t, op=MPI.MAX)
        if best is None or wall < best[0]:
            best = (wall, dict(sim.timing))
    wall, timing = best
    ghosts = comm.allreduce(len(sim.gid) - sim.nown)
    timing = {k: comm.allreduce(v, op=MPI.MAX) for k, v in timing.items()}
    contacts = comm.allreduce(int(sim.counts[0]))
    if comm.rank == 0:
        Path(out).write_text(json.dumps({
            "ranks": comm.size, "n": sim.n, "steps": steps, "wall": wall, "bed": bed,
            "particle_steps_per_s": sim.n * steps / wall, "ghost_fraction": ghosts / sim.n,
            "contacts_per_particle": contacts / sim.n, "timing_max_over_ranks": timing}))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=50_000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=1, help="alternate 1 and 2 ranks this often")
    ap.add_argument("--bed", choices=("settled", "lattice"), default="settled")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a.n, a.steps, a.worker, a.bed)
        return
    if a.bed == "settled":                    # make (or check) the cached base bed once
        sys.path.insert(0, str(Path(__file__).parent))
        import bench_refdem as B

        B.settled_tiled(a.n)
    mpiexec = Path(sys.executable).with_name("mpiexec")
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    ratios = []
    for _ in range(a.repeat):
        ratios.append(compare(a, mpiexec, env))
    if a.repeat > 1:
        print(f"speed-up over {a.repeat} alternations: median {np.median(ratios):.2f}, "
              f"range {min(ratios):.2f} .. {max(ratios):.2f}")


def compare(a, mpiexec, env):
    res = {}
    for p in (1, 2):
        out = Path(f"/tmp/bench_mpi_{p}.json")
        subprocess.run([str(mpiexec), "-n", str(p), sys.executable, "-m", "mpi4py", __file__,
                        "--n", str(a.n), "--steps", str(a.steps), "--bed", a.bed,
                        "--worker", str(out)],
                       check=True, env=env)
        res[p] = json.loads(out.read_text())
        r = res[p]
        t = r["timing_max_over_ranks"]
        per = 1e3 / r["steps"]
        print(f"{p} rank(s), {r['bed']} bed: {r['n']} spheres, {r['contacts_per_particle']:.2f} contacts per "
              f"particle, {r['steps']} steps in {r['wall']:.2f} s = "
              f"{r['particle_steps_per_s']:.3g} particle-steps/s; per step (ms, slowest rank): "
              f"compute {t['compute'] * per:.3f}, communication {t['comm'] * per:.3f}, "
              f"rebuilds {t['rebuild'] * per:.3f}; ghosts {100 * r['ghost_fraction']:.2f} % of "
              f"the particles", flush=True)
    ratio = res[1]["wall"] / res[2]["wall"]
    print(f"speed-up 2 ranks / 1 rank: {ratio:.2f}", flush=True)
    return ratio


if __name__ == "__main__":
    main()
