"""A real LAMMPS run read as LAMMPS wrote it (tests/data/lammps_peer, README.md there): 2 MPI
processes, gzipped per-step and per-processor dumps (``atoms.*.%.dump.gz``), a box periodic in x
and z with image flags, gravity along -y set in an included file, and c_ID[k] columns named by
the input script only.

Checked against a naive twin that parses the raw rows itself (to 1e-12: reader, merge of the
processor pieces, periodic branch vectors) and against LAMMPS's own pair virial (compute
stress/atom NULL pair summed), which LAMMPS 2021 computes in its force loop while pair/local
recomputes each pair's force afterwards (``single()``): the two agree to 1e-6 of the largest
component on the resting frames, where a wrong branch vector or a lost piece is an O(1) error.
"""

from __future__ import annotations

import gzip
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg

DATA = Path(__file__).resolve().parent / "data" / "lammps_peer"
EXE = str(Path(sys.executable).with_name("stressgrid"))
STEPS = (0, 50000, 100000, 150000)
L = 0.0105                                     # periodic edge in x and z (make_run.py)


def _open():
    return sg.open(str(DATA / "atoms.*.%.dump.gz"), contacts=str(DATA / "pairs.*.%.dump.gz"),
                   walls=str(DATA / "walls.*.%.dump.gz"), input=DATA / "in.periodic")


@pytest.fixture(scope="module")
def run():
    with _open() as frames:
        yield frames


def _rows(path):
    """The data rows and column names of a one-frame dump, parsed here without stressgrid."""
    lines = gzip.open(path, "rt").read().splitlines()
    head = next(k for k, t in enumerate(lines) if t.startswith("ITEM: ATOMS")
                or t.startswith("ITEM: ENTRIES"))
    names = lines[head].split()[2:]
    rows = [list(map(float, t.split())) for t in lines[head + 1:] if t.strip()]
    return np.array(rows, dtype=float).reshape(-1, len(names)), names


def _twin(step):
    """-sum F_I (x) (x_I - x_J), minimum image in x and z, over every processor's rows."""
    atoms = np.concatenate([_rows(DATA / f"atoms.{step}.{p}.dump.gz")[0] for p in (0, 1)])
    _, anames = _rows(DATA / f"atoms.{step}.0.dump.gz")
    pos = {int(a[0]): a[[anames.index(c) for c in "xyz"]] for a in atoms}
    pairs = np.concatenate([_rows(DATA / f"pairs.{step}.{p}.dump.gz")[0] for p in (0, 1)])
    w = np.zeros((3, 3))
    for row in pairs:           # index patom1 patom2 dist fx fy fz p1 p2 p3 ...
        f = row[4:7] + row[7:10]
        r = pos[int(row[1])] - pos[int(row[2])]
        r[[0, 2]] -= L * np.round(r[[0, 2]] / L)
        w -= np.outer(f, r)
    return w, len(atoms), len(pairs)


def test_processor_pieces_steps_and_gzip_are_one_run(run):
    assert len(run) == len(STEPS)
    assert [run[k].meta["step"] for k in range(len(run))] == list(STEPS)
    snap = run[-1]
    assert snap.n_particles == 117 and snap.n_contacts > 200 and snap.n_wall_contacts > 0
    assert snap.meta["periodic"] == (True, False, True)
    np.testing.assert_array_equal(snap.gravity, [0.0, -9.81, 0.0])   # the included fix gravity
    assert "%" in snap.meta["source"]["files"][0]


@pytest.mark.parametrize("k", range(1, len(STEPS)))
def test_pair_sums_equal_the_naive_twin(run, k):
    w, n_atoms, n_pairs = _twin(STEPS[k])
    snap = run[k]
    assert snap.n_particles == n_atoms and snap.n_contacts == n_pairs
    ours = sg.stress(snap, "weber", volume=1.0)
    np.testing.assert_allclose(ours, w, rtol=0, atol=1e-12 * np.abs(w).max())


def test_weber_equals_lammps_pair_virial_on_resting_frames(run):
    virial = np.loadtxt(DATA / "virial.txt")
    assert [int(s) for s in virial[:, 0]] == list(STEPS)
    for k in (2, 3):
        w = sg.stress(run[k], "weber", volume=1.0)
        ours = np.array([w[0, 0], w[1, 1], w[2, 2], w[1, 0], w[2, 0], w[2, 1]])
        np.testing.assert_allclose(ours, virial[k, 1:], rtol=0,
                                   atol=1e-6 * np.abs(virial[k, 1:]).max())


def test_streamed_field_equals_the_whole_frame(run):
    snap = run[-1]
    lo, hi = snap.meta["domain"]
    grid = sg.Grid(lo, (hi[0], 0.02, hi[2]), (1, 4, 1))
    whole = sg.grid_stress(snap, "bagi", grid)
    streamed = sg.grid_stress(run.stream(-1, chunk_rows=50), "bagi", grid)
    np.testing.assert_array_equal(streamed.sigma, whole.sigma)


def test_a_missing_processor_file_is_named(tmp_path):
    for f in DATA.glob("atoms.150000.*.dump.gz"):
        (tmp_path / f.name).write_bytes(f.read_bytes())
    (tmp_path / "atoms.150000.2.dump.gz").write_bytes(
        (DATA / "atoms.150000.1.dump.gz").read_bytes())
    (tmp_path / "atoms.150000.1.dump.gz").unlink()
    with pytest.raises(sg.InputError, match="processor 1 is missing"):
        sg.open(str(tmp_path / "atoms.150000.%.dump.gz"))
    with pytest.raises(sg.InputError, match="no per-processor file"):
        sg.open(str(tmp_path / "nothing.%.dump"))
    with pytest.raises(sg.InputError, match="has no per-processor files"):
        sg.open(str(tmp_path / "nothing.%.csv"), format="table")


def test_pieces_of_different_timesteps_are_refused(tmp_path):
    for p in (0, 1):
        text = gzip.open(DATA / f"atoms.150000.{p}.dump.gz", "rt").read()
        if p == 1:
            text = text.replace("ITEM: TIMESTEP\n150000\n", "ITEM: TIMESTEP\n150001\n")
        (tmp_path / f"atoms.{p}.dump").write_text(text)
    with pytest.raises(sg.InputError, match=r"atoms\.1\.dump.*timestep 150001"):
        sg.read(str(tmp_path / "atoms.%.dump"))


def test_cli_reads_the_run_with_its_script(tmp_path):
    out = tmp_path / "series.csv"
    r = subprocess.run([EXE, "series", str(DATA / "atoms.*.%.dump.gz"),
                        "--contacts", str(DATA / "pairs.*.%.dump.gz"),
                        "--walls", str(DATA / "walls.*.%.dump.gz"),
                        "--script", str(DATA / "in.periodic"), "--shape", "1x2x1",
                        "--formula", "weber", "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    import pandas as pd

    table = pd.read_csv(out)
    assert sorted(set(table["step"])) == list(STEPS) and len(table) == 2 * len(STEPS)


def _movie_limits(monkeypatch, tmp_path, *extra):
    """The colour limits of every --movie image of the run (through the CLI, in process)."""
    from stressgrid.cli import main
    from stressgrid.output import plots

    limits = []
    real = plots._save_figure

    def keep(fig, p, overwrite, **kw):
        limits.append(tuple(round(v, 9) for v in fig.axes[0].collections[0].get_clim()))
        return real(fig, p, overwrite, **kw)

    monkeypatch.setattr(plots, "_save_figure", keep)
    movie = tmp_path / f"movie{len(extra)}"
    code = main(["series", str(DATA / "atoms.*.%.dump.gz"), "--contacts",
                 str(DATA / "pairs.*.%.dump.gz"), "--walls", str(DATA / "walls.*.%.dump.gz"),
                 "--script", str(DATA / "in.periodic"), "--shape", "2x3x2", "--bounds",
                 "0,0,0,0.0105,0.012,0.0105", "--frames", "1:", "--movie", str(movie),
                 "--component", "yy", *extra])
    assert code in (0, None)
    assert len(list(movie.glob("frame_*.png"))) == 3
    return limits


def test_movie_images_share_one_colour_scale_by_default(monkeypatch, tmp_path):
    shared = _movie_limits(monkeypatch, tmp_path)
    assert len(shared) == 3 and len(set(shared)) == 1
    own = _movie_limits(monkeypatch, tmp_path, "--own-scale")
    assert len(set(own)) == 3
    # the shared scale spans every image's own range
    assert shared[0][0] <= min(o[0] for o in own) and shared[0][1] >= max(o[1] for o in own)


def test_convert_to_a_paraview_series_with_wall_contacts(run, tmp_path):
    import pyvista as pv

    out = tmp_path / "bed.pvd"
    r = subprocess.run([EXE, "convert", str(DATA / "atoms.*.%.dump.gz"), "--contacts",
                        str(DATA / "pairs.*.%.dump.gz"), "--walls",
                        str(DATA / "walls.*.%.dump.gz"), "--script", str(DATA / "in.periodic"),
                        "--frames", "1:", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    for k, step in zip(range(1, 4), STEPS[1:]):
        for part, suffix in enumerate(("", "_contacts", "_walls")):
            name = f"bed/bed_{k:06d}{suffix}.vtp"
            assert f'timestep="{float(step)!r}" group="" part="{part}" file="{name}"' in text
        snap = run[k]
        walls = pv.read(tmp_path / f"bed/bed_{k:06d}_walls.vtp")
        assert walls.n_cells == snap.n_wall_contacts
        np.testing.assert_array_equal(walls.cell_data["force"], snap.wall_force)
        # the floor pushes up: compressive normal force, and the line ends on the floor
        assert np.all(walls.cell_data["normal_force"] > 0)
        np.testing.assert_allclose(walls.points[1::2, 1], snap.wall_point[:, 1])
        contacts = pv.read(tmp_path / f"bed/bed_{k:06d}_contacts.vtp")
        assert contacts.n_cells == snap.n_contacts
    # a second run without --force leaves every file as it was
    before = out.read_bytes()
    r = subprocess.run([EXE, "convert", str(DATA / "atoms.*.%.dump.gz"), "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "exists" in r.stderr and out.read_bytes() == before
    r = subprocess.run([EXE, "convert", str(DATA / "atoms.*.%.dump.gz"), "--frames", "1:",
                        "-o", str(tmp_path / "one.vtp")], capture_output=True, text=True)
    assert r.returncode == 2 and "--frames: only for a series" in r.stderr
