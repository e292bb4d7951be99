"""A series over processes (--jobs) or MPI ranks is the same table, bitwise, as one process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import stressgrid as sg
from mpirun import MPIEXEC, needs_mpi

EXE = str(Path(sys.executable).with_name("stressgrid"))


@pytest.fixture(scope="module")
def run_h5(tmp_path_factory):
    path = tmp_path_factory.mktemp("series") / "run.h5"
    frames = []
    for k in range(7):
        s = sg.examples.random_assembly(150 + 10 * k, seed=k)
        frames.append(sg.Snapshot(s.particles, s.contacts, s.wall_contacts, gravity=s.gravity,
                                  step=1000 * k, time=0.01 * k))
    sg.write(path, frames)
    return path


def _table(path, **kw):
    with sg.open(path) as frames:
        return sg.series(frames, "bagi", (2, 2, 3), **kw)


@pytest.mark.parametrize("bounds", ["follow", "fixed"])
def test_jobs_give_the_same_table(run_h5, bounds):
    one = _table(run_h5, bounds=bounds)
    for jobs in (2, 3):
        many = _table(run_h5, bounds=bounds, jobs=jobs)
        pd.testing.assert_frame_equal(one, many, check_exact=True)
    assert list(one["frame"].unique()) == list(range(7))


def test_jobs_report_progress_and_errors(run_h5):
    done = []
    _table(run_h5, jobs=2, progress=lambda: done.append(1), every=2)
    assert len(done) == 4
    with pytest.raises(sg.InputError, match="jobs"):
        _table(run_h5, jobs=0)


def test_a_bad_frame_in_a_worker_is_an_input_error(tmp_path):
    good = sg.examples.random_assembly(100, seed=1)
    p = tmp_path / "bad.h5"
    sg.write(p, [good, good])
    import h5py

    with h5py.File(p, "r+") as f:
        del f["frames/00000001/particles/x"]
    with sg.open(p) as frames, pytest.raises(sg.InputError, match="dataset is missing"):
        sg.series(frames, "bagi", (1, 1, 1), jobs=2)


def _cli(args, mpi=None):
    cmd = [EXE, *args]
    if mpi:
        cmd = [str(MPIEXEC), "-n", str(mpi), *cmd]
    return subprocess.run(cmd, capture_output=True, timeout=120)


@needs_mpi
def test_cli_jobs_and_mpi_ranks_write_the_same_csv(run_h5, tmp_path):
    base = ["series", str(run_h5), "--shape", "2x2x2", "--bounds", "fixed"]
    outs = {}
    for label, extra, mpi in (("serial", [], None), ("jobs2", ["--jobs", "2"], None),
                              ("mpi2", [], 2), ("mpi3", [], 3)):
        out = tmp_path / f"{label}.csv"
        r = _cli(base + extra + ["-o", str(out)], mpi)
        assert r.returncode == 0, r.stderr.decode()
        assert b"Traceback" not in r.stderr
        outs[label] = out.read_bytes()
    assert outs["serial"] == outs["jobs2"] == outs["mpi2"] == outs["mpi3"]


@needs_mpi
def test_mpi_bad_frame_ends_every_rank_with_one_line(tmp_path):
    good = sg.examples.random_assembly(100, seed=1)
    p = tmp_path / "bad.h5"
    sg.write(p, [good, good, good])
    import h5py

    with h5py.File(p, "r+") as f:
        del f["frames/00000001/particles/x"]
    r = _cli(["series", str(p), "--shape", "1x1x1", "-o", str(tmp_path / "s.csv")], mpi=2)
    err = r.stderr.decode()
    assert r.returncode != 0
    assert err.count("stressgrid: error:") == 1 and "dataset is missing" in err, err
    assert not (tmp_path / "s.csv").exists()
