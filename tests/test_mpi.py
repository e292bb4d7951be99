"""Partial sums reduced over real MPI ranks equal the serial field (mpiexec from the venv)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from mpirun import MPIEXEC, needs_mpi

SCRIPT = Path(__file__).parent / "mpi" / "partial_sums_ranks.py"



@needs_mpi
@pytest.mark.parametrize("ranks", [2, 3])
def test_allreduce_of_rank_sums_equals_serial(tmp_path, ranks):
    out = tmp_path / "fields.npz"
    subprocess.run([str(MPIEXEC), "-n", str(ranks), sys.executable, "-m", "mpi4py", str(SCRIPT),
                    str(out)], check=True, timeout=300, capture_output=True)
    got = np.load(out)
    assert np.all(got["owned"] > 0)          # every rank really owned particles
    snap = sg.examples.random_assembly(400, seed=21, ellipsoids=True)
    serial = sg.grid_stress(snap, formulas="all", shape=(3, 2, 4))
    for name in sg.FORMULAS:
        np.testing.assert_allclose(got[name], serial[name].sigma, rtol=1e-10,
                                   atol=1e-10 * np.abs(serial[name].sigma).max())
