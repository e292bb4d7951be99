"""A real LIGGGHTS 3.8.0 run in a box of primitive walls (tests/data/liggghts_primitive, README
there): one file per step, gravity along -y from an included file, ``compute pair/gran/local``
with no keywords (LIGGGHTS's default set), and the wall contacts rebuilt from the per-atom wall
forces ``f_force_<ID>[1..3]`` of ``store_force yes`` and the wall planes of the input script.

Checked against LIGGGHTS's own numbers: the summed ``compute stress/atom pair`` (Weber's sum),
each particle's total force ``fx fy fz`` (the linear force balance needs every wall force), and
its total torque ``tqx tqy tqz`` (the torque balance needs the walls' contact points)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from stressgrid.kinematics import kinematics

DATA = Path(__file__).resolve().parent / "data" / "liggghts_primitive"
EXE = str(Path(sys.executable).with_name("stressgrid"))
STEPS = (0, 25000, 50000, 75000, 100000)
WALLS = ("floor", "xlo", "xhi", "zlo", "zhi")


def _open(folder=DATA, **options):
    return sg.open(str(folder / "atoms.*.dump"), contacts=str(folder / "pairs.*.dump"),
                   input=DATA / "in.box", format="liggghts", **options)


@pytest.fixture(scope="module")
def run():
    with _open() as frames:
        yield frames


def _weight(snap):
    return float(snap.mass.max() * 9.81)


def test_steps_gravity_default_keywords_and_walls(run):
    assert [run[k].meta["step"] for k in range(len(run))] == list(STEPS)
    snap = run[-1]
    np.testing.assert_array_equal(snap.gravity, [0.0, -9.81, 0.0])
    assert snap.n_contacts > 50 and snap.n_wall_contacts > 20
    assert snap.meta["source"]["primitive_walls"] == dict(enumerate(WALLS))
    floor = snap.wall_label == 0
    np.testing.assert_allclose(snap.wall_point[floor, 1], 0.0, atol=0)         # on the plane
    assert np.all(snap.wall_force[floor, 1] > 0)                               # pushes up (+y)
    xhi = snap.wall_label == 2
    np.testing.assert_allclose(snap.wall_point[xhi, 0], 0.012, rtol=1e-15)
    # the floor carries the bed's weight less what the side walls' friction holds
    assert 0.5 < snap.wall_force[floor, 1].sum() / (snap.mass.sum() * 9.81) <= 1.0 + 1e-9


@pytest.mark.parametrize("k", range(1, len(STEPS)))
def test_weber_equals_liggghts_pair_stress(run, k):
    ref = np.loadtxt(DATA / "stress.txt")
    row = ref[ref[:, 0] == STEPS[k]][0, 1:]
    w = sg.stress(run[k], "weber", volume=1.0)
    ours = np.array([w[0, 0], w[1, 1], w[2, 2], w[1, 0], w[2, 0], w[2, 1]])
    # the landing frame (25000) moves: the recomputed pair forces differ from the force loop's
    tol = 1e-6 if STEPS[k] == 25000 else 1e-9
    np.testing.assert_allclose(ours, row, rtol=0, atol=tol * np.abs(row).max())


@pytest.mark.parametrize("k", (2, 3, 4))
def test_wall_forces_close_every_particles_force_balance(run, k):
    snap = run[k]
    a, _, _ = kinematics(snap, "derived")
    m = snap.mass[:, None]
    assert np.abs(m * (a - snap.data_acceleration)).max() < 1e-10 * _weight(snap)
    # without one wall's forces the balance is broken by a sizeable fraction of a weight
    side = snap.wall_label == 1
    assert np.abs(snap.wall_force[side]).max() > 1e-3 * _weight(snap)


def test_lever_arm_contact_points_close_the_torque_balance():
    snap = _open(wall_point="lever_arm")[-1]
    _, dw, _ = kinematics(snap, "derived")
    inertia = 0.4 * snap.mass * snap.semi[:, 0] ** 2
    arm = np.linalg.norm(snap.wall_point - snap.x[snap.wall_i], axis=1)
    r = snap.semi[snap.wall_i, 0]
    np.testing.assert_allclose(arm, r - 0.5 * (r - _gap(snap)), rtol=1e-12)   # r - overlap/2
    torque = np.abs(np.cross(snap.wall_point - snap.x[snap.wall_i], snap.wall_force)).max()
    err = np.abs((dw - snap.data_angular_acceleration) * inertia[:, None]).max()
    assert err < 1e-9 * torque
    # the surface point (the default) gives the engine's torque only to the overlap's order
    snap = _open()[-1]
    _, dw, _ = kinematics(snap, "derived")
    assert np.abs((dw - snap.data_angular_acceleration) * inertia[:, None]).max() > 1e-6 * torque


def _gap(snap):
    """Distance from each wall contact's particle centre to its wall plane."""
    axis = {0: 1, 1: 0, 2: 0, 3: 2, 4: 2}
    value = {0: 0.0, 1: 0.0, 2: 0.012, 3: 0.0, 4: 0.012}
    ax = np.array([axis[int(w)] for w in snap.wall_label])
    at = np.array([value[int(w)] for w in snap.wall_label])
    return np.abs(snap.x[snap.wall_i, ax] - at)


def _copy_without(tmp_path, columns):
    for f in DATA.glob("*.dump"):
        lines = f.read_text().splitlines()
        if f.name.startswith("atoms."):
            head = next(k for k, t in enumerate(lines) if t.startswith("ITEM: ATOMS"))
            names = lines[head].split()[2:]
            keep = [k for k, n in enumerate(names) if n not in columns]
            lines[head] = "ITEM: ATOMS " + " ".join(names[k] for k in keep)
            lines[head + 1:] = [" ".join(t.split()[k] for k in keep) for t in lines[head + 1:]]
        (tmp_path / f.name).write_text("\n".join(lines) + "\n")
    return tmp_path


def test_one_walls_missing_columns_are_an_error(tmp_path):
    folder = _copy_without(tmp_path, {f"f_force_xhi[{k}]" for k in (1, 2, 3)})
    with pytest.raises(sg.InputError, match=r"no wall force columns for fix xhi.*store_force"):
        _open(folder)[-1]


def test_no_wall_columns_read_without_walls_and_say_how_to_get_them(tmp_path):
    folder = _copy_without(tmp_path, {f"f_force_{w}[{k}]" for w in WALLS for k in (1, 2, 3)})
    snap = _open(folder)[-1]
    assert not snap.has_wall_contacts
    with pytest.raises(sg.InputError, match=r"f_force_floor\[1\].*--walls infer"):
        kinematics(snap, "derived")
    r = subprocess.run([EXE, "info", str(folder / "atoms.100000.dump"), "--contacts",
                        str(folder / "pairs.100000.dump"), "--format", "liggghts", "--script",
                        str(DATA / "in.box")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "store_force yes" in r.stdout
