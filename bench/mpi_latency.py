"""The MPI costs of one step on this machine (issue 19): a 16-byte Allreduce, and 72 kB (the
ghost rows of the 20,000-sphere deposition on 2 ranks) by Sendrecv and by
Neighbor_alltoallv (what refdem's ghost exchange uses).

Run by hand:  .venv/bin/mpiexec -n 2 .venv/bin/python -m mpi4py bench/mpi_latency.py
Results go to docs/results/bench_deposit_mpi.txt.
"""

import time

import numpy as np
from mpi4py import MPI


def per_call(fn, n, warm=100):
    for _ in range(warm):
        fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e6


def main():
    c = MPI.COMM_WORLD
    if c.size != 2:
        raise SystemExit("run on 2 ranks")
    flag = np.zeros(2, np.int64)
    peer = 1 - c.rank
    s, r = np.zeros(9000), np.zeros(9000)
    g = c.Create_dist_graph_adjacent([peer], [peer])
    counts, displs = np.array([9000]), np.array([0])
    ar = per_call(lambda: c.Allreduce(MPI.IN_PLACE, flag, op=MPI.MAX), 20000)
    sr = per_call(lambda: c.Sendrecv(s, peer, 0, r, peer, 0), 5000)
    na = per_call(lambda: g.Neighbor_alltoallv([s, counts, displs, MPI.DOUBLE],
                                               [r, counts, displs, MPI.DOUBLE]), 5000)
    print(f"rank {c.rank}: Allreduce of 16 bytes {ar:.1f} us; 72 kB by Sendrecv {sr:.1f} us, "
          f"by Neighbor_alltoallv {na:.1f} us ({MPI.Get_library_version().split(chr(10))[0]})")


if __name__ == "__main__":
    main()
