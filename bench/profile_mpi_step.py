"""Where a several-rank step of the 20,000-sphere deposition spends its time (issue 19).

Run by hand (2 ranks, then 1):
    .venv/bin/mpiexec -n 2 .venv/bin/python -m mpi4py bench/profile_mpi_step.py [steps [first]]
    .venv/bin/python bench/profile_mpi_step.py [steps [first]]

bench/deposit_20k.toml is advanced ``first`` steps (default 2,000), then ``steps`` more (default
5,000) timed: the
wall time per step, the simulation's own split (compute; comm: the reduction and the ghost
exchange, which overlap; rebuild), and the time inside the per-step reduction's calls, inside the
ghost exchanges (the wait for the slower rank falls in one of them) and inside the compiled
kernels (the rest of compute is the Python around them). On one rank the step loop is one
compiled call and none of these are timed. Results go to docs/results/bench_deposit_mpi.txt.
"""

import sys
import time
from pathlib import Path

from mpi4py import MPI

import refdem

ROOT = Path(__file__).resolve().parents[1]


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    first = int(sys.argv[2]) if len(sys.argv) > 2 else 2000
    rank = MPI.COMM_WORLD.rank
    case = Path(sys.argv[3]) if len(sys.argv) > 3 else ROOT / "bench" / "deposit_20k.toml"
    sim = refdem.Simulation.from_config(case,
                                        out_dir=ROOT / "out" / "profile_mpi_step",
                                        progress=False, overwrite=True)
    d, model = sim.dom, sim.model
    spent = {"reduction": 0.0, "exchange": 0.0, "kernels": 0.0}

    def timed(obj, name, key):
        f = getattr(obj, name)

        def wrapper(*args, **kw):
            t = time.perf_counter()
            out = f(*args, **kw)
            spent[key] += time.perf_counter() - t
            return out
        setattr(obj, name, wrapper)

    # the reduction is begun (non-blocking) before the exchange and finished after it
    timed(d, "allreduce_max", "reduction")
    timed(d, "start_allreduce_max", "reduction")
    timed(d, "finish", "reduction")
    timed(d, "exchange", "exchange")
    for name in ("open_step", "close_open_step", "force_step", "kick", "receive"):
        timed(model, name, "kernels")
    sim.advance(first)
    for k in spent:
        spent[k] = 0.0
    for k in sim.timing:
        sim.timing[k] = 0.0
    t = time.perf_counter()
    sim.advance(steps)
    wall = time.perf_counter() - t
    us = 1e6 / steps
    split = ", ".join(f"{k} {v * us:.0f}" for k, v in sim.timing.items())
    print(f"rank {rank}/{sim.size}: steps {first}-{first + steps}, {sim.state.nown} owned; "
          f"{wall * us:.0f} us a step; {sim.rebuilds} rebuilds in all; "
          f"simulation's split (us a step): {split}; inside the reduction "
          f"{spent['reduction'] * us:.0f}, inside the ghost exchanges "
          f"{spent['exchange'] * us:.0f}, inside the compiled kernels "
          f"{spent['kernels'] * us:.0f}", flush=True)


if __name__ == "__main__":
    main()
