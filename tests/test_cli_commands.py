"""The console script driven as a user would: series, 3-D and slice figures, field files."""

import json
import struct
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

import stressgrid as sg

BED = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"
EXE = str(Path(sys.executable).with_name("stressgrid"))
TABLES = [str(BED / "particles.csv"), "--contacts", str(BED / "contacts.csv"),
          "--walls", str(BED / "walls.csv")]


def run(*args, ok=True):
    r = subprocess.run([EXE, *map(str, args)], capture_output=True, text=True,
                       env={"VTK_DEFAULT_OPENGL_WINDOW": "vtkEGLRenderWindow",
                            "MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"})
    if ok:
        assert r.returncode == 0, r.stderr
    return r


def png_size(path):
    head = Path(path).read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


@pytest.fixture(scope="module")
def run_h5(tmp_path_factory):
    """Three frames: the bed, lifted by 1 mm and 2 mm (a run whose grid must follow it)."""
    bed = sg.read(BED / "particles.csv", contacts=BED / "contacts.csv", walls=BED / "walls.csv")
    frames = []
    for k in range(3):
        p, c, w = bed.particles, bed.contacts, bed.wall_contacts
        for t, cols in ((p, ("z",)), (c, ("cz",)), (w, ("cz",))):
            for col in cols:
                t[col] = t[col] + 1e-3 * k
        frames.append(sg.Snapshot(p, c, w, gravity=bed.gravity, time=0.1 * k, step=1000 * k))
    path = tmp_path_factory.mktemp("run") / "run.h5"
    sg.write(path, frames)
    return path, bed


def test_series_follow_fixed_plot_and_movie(run_h5, tmp_path):
    path, bed = run_h5
    csv = tmp_path / "series.csv"
    fig = tmp_path / "series.png"
    movie = tmp_path / "frames"
    r = run("series", path, "--shape", "3x3x4", "-o", csv, "--plot", fig, "--movie", movie)
    assert "3/3 frames" in r.stderr                       # the progress line
    t = pd.read_csv(csv)
    assert sorted(t["frame"].unique()) == [0, 1, 2] and len(t) == 3 * 36
    # the grid follows the lifted bed: the same stresses in every frame
    zz = t.pivot_table(index=["ix", "iy", "iz"], columns="frame", values="s_zz")
    np.testing.assert_allclose(zz[1], zz[0], rtol=1e-9)
    np.testing.assert_allclose(zz[2], zz[0], rtol=1e-9)
    w, h = png_size(fig)
    assert w > 600 and h > 400
    assert len(list(movie.glob("frame_*.png"))) == 3
    # a fixed grid (the first frame's) does not follow: the top layer empties
    run("series", path, "--shape", "3x3x4", "--bounds", "fixed", "-o", tmp_path / "fixed.csv")
    t2 = pd.read_csv(tmp_path / "fixed.csv")
    counts = t2.groupby("frame")["count"].sum()
    assert counts[0] == 600 and counts[2] < 600


@pytest.mark.slow
def test_plot_zebra_horizontal_and_isosurface(tmp_path):
    zebra = tmp_path / "zebra.png"
    run("plot", *TABLES, "--shape", "6x6x8", "--slice", "z=0.005", "--style", "zebra", "-o", zebra)
    assert png_size(zebra)[0] > 500
    iso = tmp_path / "iso.png"
    run("plot", *TABLES, "--shape", "6x6x8", "--isosurface", "-150", "-o", iso)
    assert png_size(iso) == (900, 750)
    nested = tmp_path / "nested.png"
    run("plot", *TABLES, "--shape", "6x6x8", "--isosurface=-100,-150,-200", "-o", nested)
    assert png_size(nested) == (900, 750) and nested.read_bytes() != iso.read_bytes()
    r = run("plot", *TABLES, "--shape", "6x6x8", "--isosurface=-150,5", "-o",
            tmp_path / "z.png", ok=False)
    assert r.returncode == 2 and "5 Pa is outside the field's range" in r.stderr
    r = run("plot", *TABLES, "--shape", "6x6x8", "--isosurface=-150,x", "-o",
            tmp_path / "z.png", ok=False)
    assert r.returncode == 2 and "--isosurface" in r.stderr
    r = run("plot", *TABLES, "--shape", "6x6x8", "--isosurface", "5", "-o", tmp_path / "x.png",
            ok=False)
    assert r.returncode == 2 and "outside the field's range" in r.stderr
    r = run("plot", *TABLES, "--shape", "6x6x8", "--slice", "w=1", "-o", tmp_path / "y.png",
            ok=False)
    assert r.returncode == 2 and "--slice" in r.stderr


def test_grid_outputs(tmp_path):
    run("grid", *TABLES, "--shape", "3x3x4", "-o", tmp_path / "f.h5")
    run("grid", *TABLES, "--shape", "3x3x4", "-o", tmp_path / "f.parquet")
    bed = sg.read(BED / "particles.csv", contacts=BED / "contacts.csv", walls=BED / "walls.csv")
    field = sg.grid_stress(bed, "bagi", (3, 3, 4))
    with h5py.File(tmp_path / "f.h5") as f:
        np.testing.assert_allclose(f["sigma"][()], field.sigma, rtol=1e-12)
        assert f.attrs["formula"] == "bagi" and list(f.attrs["shape"]) == [3, 3, 4]
    t = pd.read_parquet(tmp_path / "f.parquet")
    np.testing.assert_allclose(t["s_zz"], field.sigma[..., 2, 2].ravel(), rtol=1e-12)
    r = run("grid", *TABLES, "--shape", "3x3x4", "-o", tmp_path / "f.txt", ok=False)
    assert r.returncode == 2 and "expected a file name ending in .vti, .csv, .parquet, .h5" in r.stderr


def test_info_and_json(run_h5):
    path, _ = run_h5
    r = run("info", path)
    assert "h5, 3 frames" in r.stdout and "at rest" in r.stdout
    r = run("compare-formulas", path, "--json")
    report = json.loads(r.stdout)                          # nothing else on stdout
    assert report["counts"]["particles"] == 600
    r = run("--debug", "info", "/nonexistent.csv", ok=False)
    assert "Traceback" in r.stderr


def test_positional_contact_and_wall_files(capsys):
    from stressgrid.cli import main
    files = [str(BED / f) for f in ("bed.atoms.dump", "bed.pairs.dump", "bed.walls.dump")]
    assert main(["compare-formulas", *files, "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(["compare-formulas", files[0], "--contacts", files[1], "--walls", files[2],
                 "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a == b and a["counts"]["wall"] == 207
    assert main(["info", *files, files[0]]) == 2
    assert "at most 3" in capsys.readouterr().err


def test_large_blocks_report_progress(monkeypatch, capsys):
    from stressgrid.io import _text
    monkeypatch.setattr(_text, "PROGRESS_MB", 0.0)
    monkeypatch.setattr(_text, "PIECE_BYTES", 1 << 16)
    snap = sg.read(BED / "bed.atoms.dump", contacts=BED / "bed.pairs.dump")
    assert snap.n_contacts == 1224
    err = capsys.readouterr().err
    assert "bed.pairs.dump: parsing" in err and "MB/s" in err
