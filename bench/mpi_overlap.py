"""Does a non-blocking ghost exchange progress while a rank computes? (issue 19)

Run by hand:  .venv/bin/mpiexec -n 2 .venv/bin/python -m mpi4py bench/mpi_overlap.py [DELAY_US]

Each of 3,000 iterations: about 400 us of compiled compute on each rank, and the per-step
messages of the 20,000-sphere deposition (a 72 kB neighbourhood exchange and a 16-byte
max-reduction), either after the compute (blocking) or posted before it and waited for after it
(overlap). With DELAY_US, rank 1 starts each iteration later by that much compute (a slower
rank). Prints, per rank and mode, the median and mean time spent waiting at the end and the
median iteration. Results go to docs/results/bench_deposit_mpi.txt.
"""

import sys
import time

import numba
import numpy as np
from mpi4py import MPI


@numba.njit
def busy(n):
    s = 0.0
    for i in range(n):
        s += np.sin(i * 1e-3)
    return s


def main():
    comm = MPI.COMM_WORLD
    rank = comm.rank
    other = 1 - rank
    graph = comm.Create_dist_graph_adjacent([other], [other], reorder=False)
    rows = 1000
    send = np.random.default_rng(rank).random((rows, 9))
    recv = np.empty_like(send)
    count, displ = np.array([rows * 9]), np.array([0])
    spec = ([send, count, displ, MPI.DOUBLE], [recv, count, displ, MPI.DOUBLE])
    busy(10)
    t = time.perf_counter()
    busy(100000)
    per = (time.perf_counter() - t) / 100000
    work = int(400e-6 / per)
    delay = int(float(sys.argv[1]) * 1e-6 / per) if len(sys.argv) > 1 else 0
    flag = np.zeros(2, np.int64)
    for mode in ("blocking", "overlap"):
        waits, steps = [], []
        for _ in range(3000):
            comm.Barrier()
            t0 = time.perf_counter()
            if rank == 1 and delay:
                busy(delay)
            if mode == "blocking":
                busy(work)
                tw = time.perf_counter()
                comm.Allreduce(MPI.IN_PLACE, flag, op=MPI.MAX)
                graph.Neighbor_alltoallv(*spec)
            else:
                requests = [comm.Iallreduce(MPI.IN_PLACE, flag, op=MPI.MAX),
                            graph.Ineighbor_alltoallv(*spec)]
                busy(work)
                tw = time.perf_counter()
                MPI.Request.Waitall(requests)
            t1 = time.perf_counter()
            waits.append(t1 - tw)
            steps.append(t1 - t0)
        print(f"rank {rank} {mode}: wait {np.median(waits) * 1e6:.0f} us (mean "
              f"{np.mean(waits) * 1e6:.0f}), iteration {np.median(steps) * 1e6:.0f} us", flush=True)


if __name__ == "__main__":
    main()
