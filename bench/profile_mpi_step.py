"""Where a several-rank step of the 20,000-sphere deposition spends its time (issue 19).

Run by hand (2 ranks, then 1):
    .venv/bin/mpiexec -n 2 .venv/bin/python -m mpi4py bench/profile_mpi_step.py [steps]
    .venv/bin/python bench/profile_mpi_step.py [steps]

bench/deposit_20k.toml is advanced 2,000 steps, then ``steps`` more (default 5,000) timed: the
wall time per step, the simulation's own split (compute; comm: the ghost exchange after the
reduction; rebuild), and the time inside the per-step reduction (which includes waiting for the
slower rank) and inside the ghost exchanges. Results go to docs/results/bench_deposit_mpi.txt.
"""

import sys
import time
from pathlib import Path

from mpi4py import MPI

import refdem

ROOT = Path(__file__).resolve().parents[1]


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    rank = MPI.COMM_WORLD.rank
    sim = refdem.Simulation.from_config(ROOT / "bench" / "deposit_20k.toml",
                                        out_dir=ROOT / "out" / "profile_mpi_step",
                                        progress=False, overwrite=True)
    d = sim.dom
    spent = {"reduction": 0.0, "exchange": 0.0}
    reduce_, exchange = d.allreduce_max, d.exchange

    def timed_reduce(buf):
        t = time.perf_counter()
        reduce_(buf)
        spent["reduction"] += time.perf_counter() - t

    def timed_exchange(rows):
        t = time.perf_counter()
        out = exchange(rows)
        spent["exchange"] += time.perf_counter() - t
        return out

    d.allreduce_max, d.exchange = timed_reduce, timed_exchange
    sim.advance(2000)
    for k in spent:
        spent[k] = 0.0
    for k in sim.timing:
        sim.timing[k] = 0.0
    t = time.perf_counter()
    sim.advance(steps)
    wall = time.perf_counter() - t
    us = 1e6 / steps
    split = ", ".join(f"{k} {v * us:.0f}" for k, v in sim.timing.items())
    print(f"rank {rank}/{sim.size}: {sim.state.nown} owned; {wall * us:.0f} us a step; "
          f"simulation's split (us a step): {split}; inside the reduction "
          f"{spent['reduction'] * us:.0f}, inside the ghost exchanges "
          f"{spent['exchange'] * us:.0f}", flush=True)


if __name__ == "__main__":
    main()
