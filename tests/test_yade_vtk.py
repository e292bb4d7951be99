"""YADE's own VTK files (VTKRecorder .vtu/.vtp, export.VTKExporter legacy .vtk), written here the
way YADE writes them (``pkg/dem/VTKRecorder.cpp`` ``VTKRecorder::action``, ``py/export.py``
``VTKExporter.exportSpheres`` / ``exportInteractions``; the layouts are in the reader's
docstring), from real beds: the LAMMPS bed of data/lammps_bed (walls as YADE bodies listed
before the spheres, as ``aabbWalls`` puts them) and the periodic LAMMPS bed of
tests/data/lammps_peer. This is a format-faithful conversion: no YADE binary was available.

VTKRecorder: the file's normal forces give the stress of the normal forces (the shear's
direction is not in the file). VTKExporter with normalForce, shearForce and contactPoint: every
formula as from LAMMPS's own dumps, to VTKExporter's 6 printed digits."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import vtk
from vtk.util.numpy_support import numpy_to_vtk

import stressgrid as sg
from reader_contract import same_stresses

ROOT = Path(__file__).resolve().parents[1]
BED = ROOT / "data" / "lammps_bed"
PEER = ROOT / "tests" / "data" / "lammps_peer"
EXE = str(Path(sys.executable).with_name("stressgrid"))
N_WALLS = 5                       # YADE bodies 0..4 are the walls, the spheres follow


@pytest.fixture(scope="module")
def bed():
    return sg.read(BED / "bed.atoms.dump", contacts=BED / "bed.pairs.dump",
                   walls=BED / "bed.walls.dump")


@pytest.fixture(scope="module")
def peer():
    return sg.read(str(PEER / "atoms.150000.%.dump.gz"),
                   contacts=str(PEER / "pairs.150000.%.dump.gz"),
                   walls=str(PEER / "walls.150000.%.dump.gz"), input=PEER / "in.periodic")


def _add(data, name, values):
    arr = numpy_to_vtk(np.ascontiguousarray(values, dtype=np.float64), deep=True)
    arr.SetName(name)
    data.AddArray(arr)


def _points(x):
    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(x, dtype=np.float64), deep=True))
    return pts


def write_recorder(snap, folder, it=4000, ids=True, wall_lines=False):
    """``spheres.<it>.vtu`` and ``intrs.<it>.vtp`` as VTKRecorder(recorders=['spheres', 'id',
    'mass', 'velocity', 'intr']) writes them (vtkXML writers with their defaults: appended,
    base64, zlib)."""
    grid = vtk.vtkUnstructuredGrid()
    grid.SetPoints(_points(snap.x))
    for k in range(snap.n_particles):
        grid.InsertNextCell(vtk.VTK_VERTEX, 1, [k])
    pd = grid.GetPointData()
    _add(pd, "radii", snap.semi[:, 0])
    if ids:
        _add(pd, "id", N_WALLS + np.arange(snap.n_particles))
    _add(pd, "mass", snap.mass)
    _add(pd, "linVelVec", snap.v)
    _add(pd, "angVelVec", snap.w)
    w = vtk.vtkXMLUnstructuredGridWriter()
    w.SetFileName(str(folder / f"spheres.{it}.vtu"))
    w.SetInputData(grid)
    w.Write()
    # intrs: the points are every body's centre, walls first
    wall_pos = np.array([[0.015, 0.015, -0.5], [-0.5, 0.015, 0.04], [0.53, 0.015, 0.04],
                         [0.015, -0.5, 0.04], [0.015, 0.53, 0.04]])
    poly = vtk.vtkPolyData()
    poly.SetPoints(_points(np.vstack([wall_pos, snap.x])))
    cells = vtk.vtkCellArray()
    forceN, absT = [], []
    for c in range(snap.n_contacts):
        i, j = int(snap.contact_i[c]), int(snap.contact_j[c])
        a, b = sorted((i, j))                       # id1 < id2 in YADE's container
        f_on_b = snap.contact_force[c] if b == i else -snap.contact_force[c]
        n = (snap.x[b] - snap.x[a]) / np.linalg.norm(snap.x[b] - snap.x[a])
        cells.InsertNextCell(2, [N_WALLS + a, N_WALLS + b])
        forceN.append(f_on_b @ n)
        absT.append(np.abs(f_on_b - (f_on_b @ n) * n))
    if wall_lines:                                   # VTKRecorder(skipFacetIntr=False)
        for c in range(snap.n_wall_contacts):
            cells.InsertNextCell(2, [0, N_WALLS + int(snap.wall_i[c])])
            forceN.append(float(np.linalg.norm(snap.wall_force[c])))
            absT.append(np.zeros(3))
    poly.SetLines(cells)
    _add(poly.GetCellData(), "forceN", np.array(forceN))
    _add(poly.GetCellData(), "absForceT", np.array(absT).reshape(-1, 3))
    w = vtk.vtkXMLPolyDataWriter()
    w.SetFileName(str(folder / f"intrs.{it}.vtp"))
    w.SetInputData(poly)
    w.Write()


def _vec(v):
    return f"{v[0]:g} {v[1]:g} {v[2]:g}"


def write_exporter(snap, folder, n=1, floor_id=0):
    """``run-spheres-<n>.vtk`` and ``run-intrs-<n>.vtk`` as export.VTKExporter('run') writes
    them with the recipe's ``what`` (text, %g). Sphere k is body floor_id + 1 + k; the floor is
    body floor_id, at y = -1 mm."""
    x = snap.x
    sid = floor_id + 1 + np.arange(snap.n_particles)
    out = ["# vtk DataFile Version 3.0.", "comment", "ASCII", "", "DATASET POLYDATA",
           f"POINTS {snap.n_particles} double"]
    out += [_vec(p) for p in x]
    out += ["", f"POINT_DATA {snap.n_particles}", "SCALARS radius double 1",
            "LOOKUP_TABLE default"] + [f"{r:g}" for r in snap.semi[:, 0]]
    for name, vals in (("id", sid), ("mass", snap.mass)):
        out += ["", f"SCALARS {name} double 1", "LOOKUP_TABLE default"] + [f"{v:g}" for v in vals]
    for name, vals in (("vel", snap.v), ("angVel", snap.w)):
        out += ["", f"VECTORS {name} double"] + [_vec(v) for v in vals]
    (folder / f"run-spheres-{n:08d}.vtk").write_text("\n".join(out) + "\n")
    rows = []                                        # (pos1, pos2 image, Fn, Fs, cp) per line
    for c in range(snap.n_contacts):
        i, j = int(snap.contact_i[c]), int(snap.contact_j[c])
        a, b = sorted((i, j))
        f_on_b = snap.contact_force[c] if b == i else -snap.contact_force[c]
        d = snap.min_image((x[b] - x[a])[None])[0]
        nrm = d / np.linalg.norm(d)
        fn = (f_on_b @ nrm) * nrm
        cp = x[a] + snap.min_image((snap.contact_point[c] - x[a])[None])[0]
        rows.append((x[a], x[a] + d, fn, f_on_b - fn, cp))
    floor = np.array([x[:, 0].mean(), -1e-3, x[:, 2].mean()])
    for c in range(snap.n_wall_contacts):
        p = int(snap.wall_i[c])
        f = snap.wall_force[c]                            # on the sphere (id2)
        fn = np.array([0.0, f[1], 0.0])
        cp = x[p] + snap.min_image((snap.wall_point[c] - x[p])[None])[0]
        rows.append((floor, x[p], fn, f - fn, cp))
    m = len(rows)
    out = ["# vtk DataFile Version 3.0.", "comment", "ASCII", "", "DATASET POLYDATA",
           f"POINTS {2 * m} double"]
    for r in rows:
        out += [_vec(r[0]), _vec(r[1])]
    out += [f"LINES {m} {3 * m}"] + [f"2 {2 * k} {2 * k + 1}" for k in range(m)]
    out += ["", f"CELL_DATA {m}"]
    for name, col in (("normalForce", 2), ("shearForce", 3), ("contactPoint", 4)):
        out += ["", f"VECTORS {name} double"] + [_vec(r[col]) for r in rows]
    (folder / f"run-intrs-{n:08d}.vtk").write_text("\n".join(out) + "\n")


def _normal_part(snap):
    """V sigma_Weber of the normal parts of the pair forces."""
    n = snap.x[snap.contact_j] - snap.x[snap.contact_i]
    n /= np.linalg.norm(n, axis=1)[:, None]
    fn = np.sum(snap.contact_force * n, axis=1)[:, None] * n
    return np.einsum("ca,cb->ab", fn, snap.x[snap.contact_j] - snap.x[snap.contact_i])


def test_recorder_files_give_the_normal_force_stress(bed, tmp_path):
    write_recorder(bed, tmp_path)
    snap = sg.read(tmp_path / "spheres.4000.vtu", contacts=tmp_path / "intrs.4000.vtp",
                   normal_only=True)
    assert type(sg.open(tmp_path / "spheres.4000.vtu", contacts=tmp_path / "intrs.4000.vtp",
                        normal_only=True)).format_name == "yade-vtk"
    assert snap.n_particles == bed.n_particles and snap.n_contacts == bed.n_contacts
    np.testing.assert_array_equal(snap.ids, N_WALLS + np.arange(bed.n_particles))
    ours = sg.stress(snap, "weber", volume=1.0)
    ref = _normal_part(bed)
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert snap.n_wall_contacts == 0


def test_recorder_shear_is_refused_without_normal_only(bed, tmp_path):
    write_recorder(bed, tmp_path)
    with pytest.raises(sg.InputError, match=r"intrs\.4000\.vtp.*absForceT.*normal_only=True"):
        sg.read(tmp_path / "spheres.4000.vtu", contacts=tmp_path / "intrs.4000.vtp")


def test_recorder_wall_lines_are_dropped_and_counted(bed, tmp_path):
    write_recorder(bed, tmp_path, ids=False, wall_lines=True)
    with pytest.raises(sg.InputError, match=r"line \d+ .*no sphere.*walls=True"):
        sg.read(tmp_path / "spheres.4000.vtu", contacts=tmp_path / "intrs.4000.vtp",
                normal_only=True)
    snap = sg.read(tmp_path / "spheres.4000.vtu", contacts=tmp_path / "intrs.4000.vtp",
                   normal_only=True, walls=True)
    assert snap.meta["source"]["wall_lines_dropped"] == bed.n_wall_contacts
    assert snap.n_contacts == bed.n_contacts
    np.testing.assert_array_equal(snap.ids, np.arange(bed.n_particles))   # row order
    from stressgrid.kinematics import kinematics

    with pytest.raises(sg.InputError, match="no wall contacts were given"):
        kinematics(snap, "derived")


def test_recorder_series_by_glob(bed, tmp_path):
    for it in (200, 1000, 30):
        write_recorder(bed, tmp_path, it=it)
    with sg.open(str(tmp_path / "spheres.*.vtu"), contacts=str(tmp_path / "intrs.*.vtp"),
                 normal_only=True) as run:
        assert len(run) == 3
        assert run.paths[0].name == "spheres.30.vtu"


def test_recorder_interactions_of_a_periodic_scene_are_refused(bed, tmp_path):
    write_recorder(bed, tmp_path)
    with pytest.raises(sg.InputError, match=r"periodic scene.*do not line up.*VTKExporter"):
        sg.read(tmp_path / "spheres.4000.vtu", contacts=tmp_path / "intrs.4000.vtp",
                normal_only=True, cell=(1.0, 1.0, 1.0))


def test_exporter_files_of_a_periodic_bed_give_every_formula(peer, tmp_path):
    write_exporter(peer, tmp_path)
    L = peer.period
    cell = (L[0], 0.05, L[2])
    snap = sg.read(tmp_path / "run-spheres-00000001.vtk", contacts=tmp_path /
                   "run-intrs-00000001.vtk", cell=cell, gravity=(0.0, -9.81, 0.0), walls=True)
    assert snap.n_particles == peer.n_particles
    assert snap.n_contacts == peer.n_contacts
    assert snap.n_wall_contacts == peer.n_wall_contacts
    crossing = np.any(np.abs(peer.x[peer.contact_j] - peer.x[peer.contact_i])[:, [0, 2]] > L[[0, 2]] / 2,
                      axis=1)
    assert crossing.sum() > 30
    same_stresses(snap, peer, 1e-4)


def test_exporter_without_cell_finds_no_sphere_at_the_image(peer, tmp_path):
    write_exporter(peer, tmp_path)
    # without the cell, the ends at images (and the floor body) match no sphere
    with pytest.raises(sg.InputError, match=r"no sphere of run-spheres.*--cell"):
        sg.read(tmp_path / "run-spheres-00000001.vtk", contacts=tmp_path /
                "run-intrs-00000001.vtk")


def test_exporter_needs_a_force_array(peer, tmp_path):
    write_exporter(peer, tmp_path)
    f = tmp_path / "run-intrs-00000001.vtk"
    f.write_text(f.read_text().replace("normalForce", "somethingElse"))
    with pytest.raises(sg.InputError, match=r"run-intrs-00000001\.vtk.*no normal force vector "
                                            r"array.*'normalForce'"):
        sg.read(tmp_path / "run-spheres-00000001.vtk", contacts=f, walls=True,
                cell=(peer.period[0], 0.05, peer.period[2]))


def test_cli_reads_recorder_files(bed, tmp_path):
    write_recorder(bed, tmp_path)
    r = subprocess.run([EXE, "info", str(tmp_path / "spheres.4000.vtu"), "--contacts",
                        str(tmp_path / "intrs.4000.vtp"), "--normal-only"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"{bed.n_contacts} particle-particle" in r.stdout
