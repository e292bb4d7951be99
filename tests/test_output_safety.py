"""Outputs are never half-written, never overwritten without --force, and two writers of one
path give one complete file and one clean error (the hard-link publish of output/files.py)."""

from __future__ import annotations

import multiprocessing as mp
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import stressgrid as sg
from stressgrid.output import OutputExistsError, atomic_output

EXE = str(Path(sys.executable).with_name("stressgrid"))
BED = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"


def _writer(path, payload, barrier, kind, results):
    """One writer process: prepare a complete file, wait for the other, then publish."""
    try:
        if kind == "text":
            with atomic_output(path) as tmp:
                tmp.write_bytes(payload)
                barrier.wait(timeout=20)
        else:
            snap = sg.examples.two_spheres()
            w = sg.FrameWriter(path)
            w.append(snap)
            barrier.wait(timeout=20)
            w.close()
        results.put(("wrote", payload))
    except OutputExistsError as exc:
        results.put(("exists", str(exc)))
    except BaseException as exc:      # anything else is a failure of the test
        results.put(("other", repr(exc)))


@pytest.mark.parametrize("kind,rounds", [("text", 20), ("hdf5", 10)])
def test_two_writers_one_path(tmp_path, kind, rounds):
    ctx = mp.get_context("fork")
    for k in range(rounds):
        path = tmp_path / (f"out{k}.json" if kind == "text" else f"out{k}.h5")
        barrier, results = ctx.Barrier(2), ctx.Queue()
        payloads = [os.urandom(50_000 + 1000 * j) for j in range(2)]
        procs = [ctx.Process(target=_writer, args=(path, payloads[j], barrier, kind, results))
                 for j in range(2)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(30)
        got = sorted(results.get(timeout=5) for _ in procs)
        assert [g[0] for g in got] == ["exists", "wrote"], got
        assert "exists; not overwritten" in got[0][1]
        if kind == "text":
            assert path.read_bytes() == got[1][1]         # the winner's whole file
        else:
            with h5py.File(path, "r") as f:               # complete and readable
                assert f.attrs["n_frames"] == 1
            assert len(sg.open(path)) == 1
        assert sorted(q.name for q in tmp_path.iterdir() if q.name.startswith(".")) == []


def test_failed_write_leaves_nothing(tmp_path):
    target = tmp_path / "t.csv"
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("the writer died")
    assert list(tmp_path.iterdir()) == []
    keep = tmp_path / "keep.h5"
    keep.write_bytes(b"mine")
    with pytest.raises(OutputExistsError):
        sg.FrameWriter(keep)
    with pytest.raises(ValueError):
        with sg.FrameWriter(tmp_path / "f.h5") as w:
            w.append(sg.examples.two_spheres())
            raise ValueError("failed half way")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.h5"]
    assert keep.read_bytes() == b"mine"


def test_force_replaces_whole_file(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with atomic_output(target, overwrite=True) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"


def test_two_cli_runs_one_target(tmp_path):
    """Two `stressgrid compare-formulas -o same.json` at once: one writes, one says exists."""
    out = tmp_path / "same.json"
    args = [EXE, "compare-formulas", str(BED / "particles.csv"), str(BED / "contacts.csv"),
            str(BED / "walls.csv"), "--json", "-o", str(out)]
    procs = [subprocess.Popen(args, stderr=subprocess.PIPE, stdout=subprocess.PIPE)
             for _ in range(2)]
    res = [(p.wait(60), p.stderr.read().decode()) for p in procs]
    codes = sorted(c for c, _ in res)
    assert "Traceback" not in "".join(e for _, e in res)
    # both may pass the early check; the publish decides: exactly one file, complete JSON
    assert codes == [0, 1]
    import json

    report = json.loads(out.read_text())
    assert set(report["formulas"]) == set(sg.FORMULAS)
    assert np.isfinite(report["formulas"]["bagi"]["sigma"][2][2])
