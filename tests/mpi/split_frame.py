"""Run under mpiexec: one frame's contacts split over the ranks (a LAMMPS dump by byte ranges,
an in-memory Snapshot by blocks), the field gathered on every rank.

Usage: STRESSGRID_BLOCK_ROWS=R mpiexec -n P python -m mpi4py tests/mpi/split_frame.py \
           ATOMS PAIRS WALLS OUT.npz [FORMAT SCRIPT]
Rank 0 writes the fields; an input error is printed once and every rank exits 1.
"""

import sys

import numpy as np
from mpi4py import MPI

import stressgrid as sg
from stressgrid import sums

comm = MPI.COMM_WORLD
sums.SORT_MIN_ROWS = 32             # small blocks of a small bed are reordered as big ones are
sums.FAR_SPACINGS = 0.5
atoms, pairs, walls, out = sys.argv[1:5]
extra = dict(format=sys.argv[5], input=sys.argv[6]) if len(sys.argv) > 6 else {}
try:
    with sg.open(atoms, contacts=pairs, walls=walls, **extra) as reader:
        stream = reader.stream(chunk_rows=37)
        fields = sg.grid_stress(stream, "all", (3, 3, 4), comm=comm)
        split_used = stream._split is not None
        whole = reader[0]
    split = sg.grid_stress(whole, "all", (3, 3, 4), comm=comm)
except sg.InputError as exc:
    if comm.rank == 0:
        print(f"error: {exc}", file=sys.stderr)
    sys.exit(1)
arrays = {f"stream_{n}": f.sigma for n, f in fields.items()}
arrays.update({f"snapshot_{n}": f.sigma for n, f in split.items()})
arrays["count"] = fields["bagi"].count
arrays["byte_split"] = np.array(split_used)
gathered = comm.gather(arrays, root=0)
if comm.rank == 0:
    for other in gathered[1:]:          # every rank holds the same field
        for k, v in other.items():
            assert np.array_equal(v, arrays[k]), k
    np.savez(out, **arrays)
