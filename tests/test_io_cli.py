"""Own-format round trips, table reading errors, VTK and PNG output, and the command lines."""

import json
import subprocess
from pathlib import Path
import sys

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stressgrid as sg
from stressgrid.cli import main as cli
from stressgrid.io import table as table_io


def _same(a, b):
    for attr in ("ids", "x", "v", "w", "mass", "semi", "contact_i", "contact_j", "contact_point",
                 "contact_force", "wall_i", "wall_point", "wall_force", "gravity"):
        np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr), err_msg=attr)


@settings(max_examples=10, deadline=None)
@given(n=st.integers(1, 40), seed=st.integers(0, 1000), ell=st.booleans(), walls=st.booleans())
def test_hdf5_round_trip(tmp_path_factory, n, seed, ell, walls):
    snap = sg.examples.random_assembly(max(n, 8), seed=seed, ellipsoids=ell, walls=walls)
    path = tmp_path_factory.mktemp("h5") / "snap.h5"
    sg.write(path, [snap, snap])
    back = sg.read(path)
    _same(snap, back)
    assert back.meta["walls"] == walls
    for name in ("bagi", "desaxce"):
        np.testing.assert_array_equal(sg.stress(back, name), sg.stress(snap, name))


def test_table_round_trip_and_no_overwrite(tmp_path):
    snap = sg.examples.random_assembly(30, seed=2)
    files = table_io.write(tmp_path, snap)
    back = sg.read(files[0], contacts=files[1], walls=files[2])
    _same(snap, back)
    with pytest.raises(sg.InputError, match="exists; not overwritten"):
        table_io.write(tmp_path, snap)
    with pytest.raises(sg.InputError, match="exists; not overwritten"):
        sg.write(tmp_path / "particles.csv", snap)
    assert (tmp_path / "particles.csv").read_text().startswith("id,")


def test_bad_table_names_line_and_column(tmp_path):
    snap = sg.examples.random_assembly(8, seed=1, walls=False)
    files = table_io.write(tmp_path, snap)
    lines = files[1].read_text().splitlines()
    cells = lines[3].split(",")
    cells[5] = "oops"                       # column 6 (fx) of line 4
    lines[3] = ",".join(cells)
    files[1].write_text("\n".join(lines) + "\n")
    with pytest.raises(sg.ReadError, match=r"contacts.csv, line 4, column 6: value 'oops' is "
                                           r"not a number \(expected a number in column 'fx'\)"):
        sg.read(files[0], contacts=files[1])
    (tmp_path / "p2.csv").write_text("id,x,y\n1,0,0\n")
    with pytest.raises(sg.ReadError, match=r"p2.csv, line 1: the particle table has no column 'z'"):
        sg.read(tmp_path / "p2.csv", format="table")
    with pytest.raises(sg.UnknownFormatError, match="known formats: h5, lammps"):
        (tmp_path / "x.bin").write_bytes(b"\0\1")
        sg.read(tmp_path / "x.bin")


@pytest.fixture
def bed(tmp_path):
    snap = sg.examples.random_assembly(216, seed=5)
    path = tmp_path / "bed.h5"
    sg.write(path, snap)
    return snap, path


def test_cli_compare_json_matches_library(bed, capsys):
    snap, path = bed
    assert cli(["compare-formulas", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"region", "counts", "formulas", "checks"}
    assert report["counts"]["particles"] == snap.n_particles
    assert report["counts"]["wall"] == snap.n_wall_contacts
    assert list(report["formulas"]) == list(sg.FORMULAS)
    np.testing.assert_allclose(report["formulas"]["bagi"]["sigma"], sg.stress(snap, "bagi"),
                               rtol=1e-12)
    assert report["formulas"]["weber"]["rai"] == pytest.approx(float(sg.rai(sg.stress(snap, "weber"))))
    assert report["region"]["volume"] == pytest.approx(sg.default_region(snap).volume)
    assert cli(["compare-formulas", str(path), "--markdown"]) == 0
    assert "| bagi |" in capsys.readouterr().out


def test_cli_grid_vtk_and_plot(bed, tmp_path, capsys):
    import pyvista as pv

    snap, path = bed
    vti = tmp_path / "field.vti"
    assert cli(["grid", str(path), "--shape", "3x2x4", "-o", str(vti)]) == 0
    img = pv.read(vti)
    field = sg.grid_stress(snap, "bagi", (3, 2, 4))
    assert img.n_cells == 24
    # VTK cell order is x fastest; compare one off-centre cell
    k = 1 + 3 * (1 + 2 * 2)   # (ix, iy, iz) = (1, 1, 2)
    assert img.cell_data["s_zz"][k] == pytest.approx(field.sigma[1, 1, 2, 2, 2])
    assert img.cell_data["count"][k] == field.count[1, 1, 2]
    out = capsys.readouterr().out
    assert "whole-region check" in out
    assert cli(["grid", str(path), "--shape", "3x2x4", "-o", str(vti)]) == 1   # exists
    assert "exists; not overwritten" in capsys.readouterr().err
    png = tmp_path / "slice.png"
    assert cli(["plot", str(path), "--shape", "4x4x6", "--slice", "y", "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    sweep_png = tmp_path / "sweep.png"
    assert cli(["sweep", str(path), "--shapes", "1x1x1,3x3x3", "--plot", str(sweep_png)]) == 0
    assert sweep_png.stat().st_size > 10_000


def test_cli_errors_are_one_line_with_exit_codes(tmp_path, capsys):
    assert cli(["info", str(tmp_path / "missing.csv")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("stressgrid: error:") and "missing.csv: no such file" in err
    assert "\n" not in err
    snap = sg.examples.random_assembly(8, seed=1)
    path = tmp_path / "s.h5"
    sg.write(path, snap)
    assert cli(["grid", str(path), "--shape", "3x3"]) == 2
    assert "NXxNYxNZ" in capsys.readouterr().err
    assert cli(["compare-formulas", str(path), "--formulas", "love"]) == 2
    assert "unknown formula 'love'" in capsys.readouterr().err


def test_console_scripts_run():
    out = subprocess.run([sys.executable, "-m", "stressgrid", "formats"], capture_output=True,
                         text=True, check=True).stdout
    assert "h5" in out and "table" in out
    r = subprocess.run([sys.executable, "-m", "refdem", "timestep", "--radius", "0.0015",
                        "--dt", "5e-7"], capture_output=True, text=True)
    assert r.returncode == 0 and "0.254 T_R" in r.stdout      # SPEC §5: 0.25 T_R at 1.5 mm
    r = subprocess.run([sys.executable, "-m", "refdem", "timestep", "--radius", "0.0015",
                        "--dt", "2e-6"], capture_output=True, text=True)
    assert r.returncode == 1 and "TOO LARGE" in r.stdout


def test_parquet_and_h5_tables(tmp_path):
    import h5py

    snap = sg.examples.random_assembly(30, seed=3)
    files = table_io.write(tmp_path, snap, kind="parquet")
    back = sg.read(files[0], contacts=files[1], walls=files[2])
    _same(snap, back)
    h5 = tmp_path / "p.h5"
    with h5py.File(h5, "w") as f:
        for col in snap.particles.columns:
            f[col] = snap.particles[col].to_numpy()
    back = sg.read(h5, format="table", contacts=files[1], walls=files[2])
    _same(snap, back)


def test_mapping_file_renames_and_scales(tmp_path):
    snap = sg.examples.random_assembly(20, seed=4, walls=False)
    p = snap.particles
    theirs = pd.DataFrame({"ID": p["id"], "PosX": p["x"] * 1e3, "PosY": p["y"] * 1e3,
                           "PosZ": p["z"] * 1e3, "Diameter": 2e3 * p["radius"]})
    c = snap.contacts
    ctheirs = pd.DataFrame({"P1": c["i"], "P2": c["j"], "CX": c["cx"] * 1e3, "CY": c["cy"] * 1e3,
                            "CZ": c["cz"] * 1e3, "FX": c["fx"], "FY": c["fy"], "FZ": c["fz"]})
    theirs.to_csv(tmp_path / "parts.csv", index=False, float_format="%.17g")
    ctheirs.to_csv(tmp_path / "cts.csv", index=False, float_format="%.17g")
    mapping = tmp_path / "map.toml"
    mapping.write_text('[particles]\nid = "ID"\n'
                       'x = { column = "PosX", factor = 1e-3 }\n'
                       'y = { column = "PosY", factor = 1e-3 }\n'
                       'z = { column = "PosZ", factor = 1e-3 }\n'
                       'radius = { column = "Diameter", factor = 0.5e-3 }\n'
                       'density = { value = 2650.0 }\n'
                       '[contacts]\ni = "P1"\nj = "P2"\n'
                       'cx = { column = "CX", factor = 1e-3 }\n'
                       'cy = { column = "CY", factor = 1e-3 }\n'
                       'cz = { column = "CZ", factor = 1e-3 }\n'
                       'fx = "FX"\nfy = "FY"\nfz = "FZ"\n')
    back = sg.read(tmp_path / "parts.csv", format="table", contacts=tmp_path / "cts.csv",
                   mapping=mapping)
    np.testing.assert_allclose(back.x, snap.x, rtol=1e-14)
    np.testing.assert_allclose(back.mass, snap.mass, rtol=1e-12)
    np.testing.assert_allclose(sg.stress(back, "bagi"), sg.stress(snap, "bagi"), rtol=1e-10)
    mapping.write_text('[particles]\nid = "NOPE"\n')
    with pytest.raises(sg.ReadError, match=r"parts.csv, line 1: the mapping names column 'NOPE' "
                                           r"for 'id'"):
        sg.read(tmp_path / "parts.csv", format="table", mapping=mapping)
    mapping.write_text('[particle]\nid = "ID"\n')
    with pytest.raises(sg.ReadError, match=r"map.toml: unknown section \[particle\]"):
        sg.read(tmp_path / "parts.csv", format="table", mapping=mapping)


def test_particle_stress_sums_to_region_bagi():
    snap = sg.examples.random_assembly(64, seed=9, ellipsoids=True)
    ps = sg.particle_stress(snap)
    region = sg.default_region(snap)
    total = np.einsum("n,nij->ij", snap.volume_p, ps) / region.volume
    np.testing.assert_allclose(total, sg.stress(snap, "bagi", region=region), rtol=1e-10)


def test_particles_and_contacts_vtk(tmp_path):
    import pyvista as pv
    from stressgrid.output.vtk import write_contacts, write_particles

    snap = sg.examples.random_assembly(27, seed=2)
    pp = write_particles(snap, tmp_path / "p.vtp", stress=sg.particle_stress(snap))
    cp = write_contacts(snap, tmp_path / "c.vtp")
    parts = pv.read(pp)
    assert parts.n_points == snap.n_particles
    np.testing.assert_array_equal(parts.point_data["radius"], snap.semi[:, 0])
    np.testing.assert_allclose(parts.point_data["bagi_stress"].reshape(-1, 3, 3),
                               sg.particle_stress(snap))
    lines = pv.read(cp)
    assert lines.n_cells == snap.n_contacts and lines.n_points == 2 * snap.n_contacts
    np.testing.assert_array_equal(lines.cell_data["force"], snap.contact_force)
    with pytest.raises(sg.InputError, match="exists; not overwritten"):
        write_particles(snap, pp)


def test_cli_convert_subprocess(tmp_path):
    """The real console script: dumps -> HDF5 -> tables, and VTK particles + contacts."""
    import pyvista as pv

    bed = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"
    exe = Path(sys.executable).with_name("stressgrid")
    dumps = [str(bed / "bed.atoms.dump"), "--contacts", str(bed / "bed.pairs.dump"),
             "--walls", str(bed / "bed.walls.dump")]
    h5 = tmp_path / "bed.h5"
    r = subprocess.run([str(exe), "convert", *dumps, "-o", str(h5)], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe), "convert", str(h5), "-o", str(tmp_path / "tables")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    a = sg.read(h5)
    b = sg.read(tmp_path / "tables" / "particles.csv", contacts=tmp_path / "tables" / "contacts.csv",
                walls=tmp_path / "tables" / "walls.csv")
    _same(a, b)
    vtp = tmp_path / "bed.vtp"
    r = subprocess.run([str(exe), "convert", *dumps, "-o", str(vtp)], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    assert pv.read(vtp).n_points == 600 and pv.read(tmp_path / "bed_contacts.vtp").n_cells == 1224
    r = subprocess.run([str(exe), "convert", *dumps, "-o", str(vtp)], capture_output=True,
                       text=True)
    assert r.returncode == 1 and "exists; not overwritten" in r.stderr
