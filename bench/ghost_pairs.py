"""How many of a rank's pair entries involve a ghost (computed by both owners), issue 19.

Run by hand (2 ranks, then 1):
    .venv/bin/mpiexec -n 2 .venv/bin/python -m mpi4py bench/ghost_pairs.py [first]
    .venv/bin/python bench/ghost_pairs.py [first]

bench/deposit_20k.toml is advanced ``first`` steps (default 2,000); each rank prints its pair
list's entries, those with a ghost, and its owned and ghost particles. Results go to
docs/results/bench_deposit_mpi.txt.
"""

import sys
from pathlib import Path

import numpy as np
from mpi4py import MPI

import refdem

ROOT = Path(__file__).resolve().parents[1]


def main():
    first = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    sim = refdem.Simulation.from_config(ROOT / "bench" / "deposit_20k.toml",
                                        out_dir=ROOT / "out" / "ghost_pairs", progress=False,
                                        overwrite=True)
    sim.advance(first)
    st, pl = sim.state, sim.pairs
    rows = np.repeat(np.arange(pl.row_start.shape[0] - 1), np.diff(pl.row_start))
    ghost = (rows >= st.nown) | (pl.nb_j[:len(rows)] >= st.nown)
    print(f"rank {MPI.COMM_WORLD.rank}/{sim.size}, step {first}: {len(rows)} pair entries, "
          f"{int(ghost.sum())} with a ghost ({100 * ghost.mean():.1f} %); {st.nown} owned, "
          f"{st.nlocal - st.nown} ghosts", flush=True)


if __name__ == "__main__":
    main()
