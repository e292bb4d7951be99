"""Where a several-rank step of the 20,000-sphere deposition spends its time (issue 19).

Run by hand (2 ranks, then 1):
    .venv/bin/mpiexec -n 2 .venv/bin/python -m mpi4py bench/profile_mpi_step.py [steps [first]]
        [--case CASE] [--checkpoint FILE] [--save-at STEP,STEP,...]
    .venv/bin/python bench/profile_mpi_step.py [steps [first]] [...]

bench/deposit_20k.toml (or ``--case``) is advanced ``first`` steps (default 2,000), then
``steps`` more (default 5,000) timed: the wall time per step, the simulation's own split
(compute; comm: the ghost exchange with the step's reduction; rebuild), the time inside the
ghost exchanges (the wait for the slower rank falls in them) and inside the compiled kernels
(the rest of compute is the Python around them), and each rank's particles, ghosts and touching
pairs. On one rank the step loop is one compiled call and none of these are timed.

``--checkpoint FILE`` starts from a checkpoint of the case instead (written with any number of
ranks; the blocks are cut afresh first), so that a late stage of a deposition is profiled
without running up to it; ``--save-at`` writes such checkpoints (``out/profile_mpi_step/
checkpoint_<step>.h5``) while running up to each step, and stops. Results go to
docs/results/bench_deposit_mpi.txt.
"""

import argparse
import time
from pathlib import Path

from mpi4py import MPI

import refdem

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "profile_mpi_step"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("steps", nargs="?", type=int, default=5000)
    ap.add_argument("first", nargs="?", type=int, default=2000)
    ap.add_argument("--case", type=Path, default=ROOT / "bench" / "deposit_20k.toml")
    ap.add_argument("--checkpoint", type=Path)
    ap.add_argument("--save-at", default="")
    args = ap.parse_args()
    rank = MPI.COMM_WORLD.rank
    if args.checkpoint:
        sim = refdem.Simulation.from_checkpoint(args.checkpoint, refdem.config.load(args.case),
                                                out_dir=OUT, progress=False, overwrite=True)
        sim.rebuild()               # the blocks cut for this rank count and balance now
    else:
        sim = refdem.Simulation.from_config(args.case, out_dir=OUT, progress=False,
                                            overwrite=True)
    if args.save_at:
        for step in sorted(int(s) for s in args.save_at.split(",")):
            sim.advance(step - sim.step)
            path = sim.save_checkpoint(OUT / f"checkpoint_{sim.step}.h5", overwrite=True)
            if rank == 0:
                print(f"step {sim.step}: {path}", flush=True)
        return
    d, model = sim.dom, sim.model
    spent = {"exchange": 0.0, "kernels": 0.0}

    def timed(obj, name, key):
        f = getattr(obj, name)

        def wrapper(*a, **kw):
            t = time.perf_counter()
            out = f(*a, **kw)
            spent[key] += time.perf_counter() - t
            return out
        setattr(obj, name, wrapper)

    timed(d, "exchange", "exchange")
    for name in ("open_step", "close_open_step", "force_step", "kick", "receive"):
        timed(model, name, "kernels")
    sim.advance(args.first)
    for k in spent:
        spent[k] = 0.0
    for k in sim.timing:
        sim.timing[k] = 0.0
    begin, rebuilds = sim.step, sim.rebuilds
    t = time.perf_counter()
    sim.advance(args.steps)
    wall = time.perf_counter() - t
    us = 1e6 / args.steps
    st = sim.state
    split = ", ".join(f"{k} {v * us:.0f}" for k, v in sim.timing.items())
    print(f"rank {rank}/{sim.size}: steps {begin}-{sim.step}, {st.nown} owned, "
          f"{st.nlocal - st.nown} ghosts, {int(sim.counts[0])} touching pairs; "
          f"{wall * us:.0f} us a step; {sim.rebuilds - rebuilds} rebuilds; "
          f"simulation's split (us a step): {split}; inside the ghost exchanges "
          f"{spent['exchange'] * us:.0f}, inside the compiled kernels "
          f"{spent['kernels'] * us:.0f}", flush=True)


if __name__ == "__main__":
    main()
