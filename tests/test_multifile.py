"""A run written as one file per step is read as one reader, in natural (numeric) order."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import stressgrid as sg

BED = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"
EXE = str(Path(sys.executable).with_name("stressgrid"))
STEPS = (500, 1000, 10000)          # by name: "10000" < "1000" < "500"; by number the reverse


@pytest.fixture
def per_step(tmp_path):
    """The bed's three dumps written once per step, the particles lifted by 1 mm a step."""
    for n, step in enumerate(STEPS):
        for kind in ("atoms", "pairs", "walls"):
            text = (BED / f"bed.{kind}.dump").read_text()
            text = text.replace("ITEM: TIMESTEP\n150000\n", f"ITEM: TIMESTEP\n{step}\n", 1)
            (tmp_path / f"{kind}.{step}.dump").write_text(text)
    return tmp_path


def test_a_glob_of_files_is_one_run_in_numeric_order(per_step):
    with sg.open(per_step / "atoms.*.dump", contacts=str(per_step / "pairs.*.dump"),
                 walls=str(per_step / "walls.*.dump")) as run:
        assert len(run) == 3
        assert [run[k].meta["step"] for k in range(3)] == list(STEPS)
        assert run[-1].meta["step"] == STEPS[-1]
        one = sg.read(BED / "bed.atoms.dump", contacts=BED / "bed.pairs.dump",
                      walls=BED / "bed.walls.dump")
        for k in range(3):
            assert sg.stress(run[k], "bagi").tobytes() == sg.stress(one, "bagi").tobytes()
        field = sg.grid_stress(run.stream(1, chunk_rows=100), "bagi", (2, 2, 2))
        assert field.sigma.tobytes() == sg.grid_stress(one, "bagi", (2, 2, 2)).sigma.tobytes()
    listed = sg.open([per_step / f"atoms.{s}.dump" for s in reversed(STEPS)],
                     contacts=[per_step / f"pairs.{s}.dump" for s in STEPS])
    assert [f.meta["step"] for f in listed] == list(STEPS)


def test_mismatched_file_lists_and_empty_patterns_are_errors(per_step):
    with pytest.raises(sg.InputError, match="2 files for 3 particle files"):
        sg.open(str(per_step / "atoms.*.dump"),
                contacts=[per_step / "pairs.500.dump", per_step / "pairs.1000.dump"])
    with pytest.raises(sg.InputError, match="no file matches"):
        sg.open(str(per_step / "nothing.*.dump"))
    with pytest.raises(sg.InputError, match="not files of one run"):
        sg.open(str(per_step / "*.500.dump"))                  # atoms, pairs and walls


def test_cli_series_over_a_quoted_pattern(per_step, tmp_path):
    out = tmp_path / "series.csv"
    r = subprocess.run([EXE, "series", str(per_step / "atoms.*.dump"), "--contacts",
                        str(per_step / "pairs.*.dump"), "--walls", str(per_step / "walls.*.dump"),
                        "--shape", "1x1x2", "-o", str(out)], capture_output=True)
    assert r.returncode == 0, r.stderr.decode()
    table = pd.read_csv(out)
    assert sorted(table["step"].unique()) == list(STEPS)
    assert list(table.drop_duplicates("frame")["step"]) == list(STEPS)


def test_series_writes_a_paraview_time_series(per_step, tmp_path):
    import xml.etree.ElementTree as ET

    import pyvista as pv

    pvd = tmp_path / "out" / "fields.pvd"
    args = [EXE, "series", str(per_step / "atoms.*.dump"), "--contacts",
            str(per_step / "pairs.*.dump"), "--walls", str(per_step / "walls.*.dump"),
            "--shape", "2x2x2", "--frames", "1:", "--pvd", str(pvd)]
    r = subprocess.run(args, capture_output=True)
    assert r.returncode == 0, r.stderr.decode()
    sets = ET.parse(pvd).getroot().findall("./Collection/DataSet")
    assert [float(d.get("timestep")) for d in sets] == [1000.0, 10000.0]    # the steps
    files = [pvd.parent / d.get("file") for d in sets]
    assert [f.name for f in files] == ["fields_000001.vti", "fields_000002.vti"]
    img = pv.read(files[0])
    assert str(img.field_data["formula"][0]) == "bagi" and str(img.field_data["units"][0]) == "Pa"
    one = sg.read(BED / "bed.atoms.dump", contacts=BED / "bed.pairs.dump",
                  walls=BED / "bed.walls.dump")
    field = sg.grid_stress(one, "bagi", (2, 2, 2))
    assert np.allclose(np.sort(img.cell_data["principal_stress"].sum(axis=1)),
                       np.sort(np.trace(field.sigma, axis1=-2, axis2=-1).ravel()), rtol=1e-10)
    d1 = img.cell_data["principal_direction_1"]
    assert np.allclose(np.linalg.norm(d1, axis=1), 1.0)
    again = subprocess.run(args, capture_output=True)                 # outputs are kept
    assert again.returncode != 0 and "exists" in again.stderr.decode()


def test_series_plot_runs_against_timestep_and_names_its_column(per_step, tmp_path,
                                                                monkeypatch):
    from stressgrid.output import plots

    seen = {}
    real = plots._save_figure

    def keep(fig, p, overwrite, **kw):
        ax = fig.axes[0]
        seen.update(x=ax.get_xlabel(), title=ax.get_title(),
                    xs=sorted({float(v) for line in ax.get_lines() for v in line.get_xdata()}))
        return real(fig, p, overwrite, **kw)

    monkeypatch.setattr(plots, "_save_figure", keep)
    with sg.open(per_step / "atoms.*.dump", contacts=str(per_step / "pairs.*.dump")) as run:
        for shape, central in (((2, 2, 3), False), ((3, 3, 2), True)):
            table = sg.series(run, "bagi", shape)
            plots.plot_series(table, tmp_path / f"s{shape[0]}.png")
            assert seen["x"] == "timestep" and seen["xs"] == [float(s) for s in STEPS]
            assert ("central" in seen["title"]) == central
            assert f"({shape[0] // 2}, {shape[1] // 2}, k)" in seen["title"]
            assert (tmp_path / f"s{shape[0]}.png").stat().st_size > 1000


def test_movie_frames_share_the_colour_scale_given(per_step, tmp_path, monkeypatch):
    from stressgrid.output import plots

    limits = []
    real = plots._save_figure

    def keep(fig, p, overwrite, **kw):
        mesh = fig.axes[0].collections[0]
        limits.append(tuple(round(v, 9) for v in mesh.get_clim()))
        return real(fig, p, overwrite, **kw)

    monkeypatch.setattr(plots, "_save_figure", keep)
    with sg.open(per_step / "atoms.*.dump", contacts=str(per_step / "pairs.*.dump")) as run:
        field = sg.grid_stress(run[0], "bagi", (3, 3, 3))
    plots.plot_slice(field, tmp_path / "a.png", vmin=-500.0, vmax=100.0)
    plots.plot_slice(field, tmp_path / "b.png")
    assert limits[0] == (-0.5, 0.1) and limits[1] != limits[0]      # kPa on the bar
    with pytest.raises(sg.InputError, match="expected vmin < vmax"):
        plots.plot_slice(field, tmp_path / "c.png", vmin=10.0, vmax=-10.0)
    r = subprocess.run([EXE, "series", str(per_step / "atoms.*.dump"), "--contacts",
                        str(per_step / "pairs.*.dump"), "--shape", "3x3x3", "--vmin", "1"],
                       capture_output=True)
    assert r.returncode == 2 and "only used with --movie" in r.stderr.decode()
    movie = tmp_path / "movie"
    r = subprocess.run([EXE, "series", str(per_step / "atoms.*.dump"), "--contacts",
                        str(per_step / "pairs.*.dump"), "--shape", "3x3x3", "--movie",
                        str(movie), "--vmin", "-500", "--vmax", "0"], capture_output=True)
    assert r.returncode == 0, r.stderr.decode()
    assert len(list(movie.glob("frame_*.png"))) == 3


def test_mercury_multiple_files_series(tmp_path):
    """MercuryDPM's MULTIPLE_FILES output: run.data.0000, run.data.0001, ... with run.fstat.0000
    ...; the numbered extension does not hide the format (it is sniffed from the content)."""
    mercury = Path(__file__).resolve().parent / "data" / "mercury"
    for n in range(3):
        for kind in ("data", "fstat"):
            (tmp_path / f"run.{kind}.{n:04d}").write_bytes((mercury / f"run.{kind}").read_bytes())
    with sg.open(str(tmp_path / "run.data.*"), contacts=str(tmp_path / "run.fstat.*"),
                 density=2650) as run:
        assert len(run) == 3 and run.format_name == "mercury"
        one = sg.read(mercury / "run.data", contacts=mercury / "run.fstat", density=2650)
        assert sg.stress(run[2], "bagi").tobytes() == sg.stress(one, "bagi").tobytes()
