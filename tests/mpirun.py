"""The venv's mpiexec (MPICH from PyPI) and the mark of tests that launch it."""

import sys
from pathlib import Path

import pytest

MPIEXEC = Path(sys.executable).with_name("mpiexec")


def needs_mpi(test):
    """Mark a test as launching mpiexec (``-m "not mpi"`` leaves it out) and skip it when the
    optional mpich extra is not installed."""
    test = pytest.mark.skipif(not MPIEXEC.exists(), reason="mpich (optional extra) missing")(test)
    return pytest.mark.mpi(test)
