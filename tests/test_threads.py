"""Any contact order, any number of threads: the per-cell sums are bitwise those of one thread
in the input's order of each cell's contacts, and equal (to round-off) to the naive twin's
whatever the order of the rows."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from naive import cell_of, naive_kinematics, naive_stress
from stressgrid import _kernels as K
from stressgrid.sums import _positions, cell_membership

EXE = str(Path(sys.executable).with_name("stressgrid"))
BED = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"


def shuffled(snap, seed):
    """The same assembly with its particle rows, ids and contact rows in random order."""
    rng = np.random.default_rng(seed)
    p = snap.particles.copy()
    c = snap.contacts.copy()
    w = snap.wall_contacts.copy() if snap.has_wall_contacts else None
    new_id = dict(zip(p["id"], rng.permutation(len(p)) + 1000))
    p["id"] = p["id"].map(new_id)
    c["i"] = c["i"].map(new_id)
    c["j"] = c["j"].map(new_id)
    p = p.iloc[rng.permutation(len(p))].reset_index(drop=True)
    c = c.iloc[rng.permutation(len(c))].reset_index(drop=True)
    if w is not None:
        w["i"] = w["i"].map(new_id)
        w = w.iloc[rng.permutation(len(w))].reset_index(drop=True)
    return sg.Snapshot(p, c, w, gravity=snap.gravity, **{k: v for k, v in snap.meta.items()
                                                         if k in ("periodic", "domain")})


def _sides(snap, grid, parts=None, owned=None):
    buf = np.zeros((grid.n_cells, K.WIDTH))
    pcell = cell_membership(snap, grid)
    x = _positions(snap, grid)
    owned = np.ones(snap.n_particles, np.bool_) if owned is None else owned
    normal = snap.normal if snap.normal is not None else np.zeros((0, 3))
    args = (pcell, owned, x, snap.contact_i, snap.contact_j, snap.contact_point, snap.contact_force, normal,
            snap.normal is not None, snap.wall_i, snap.wall_point, snap.wall_force, np.array([1e-3, 0, 0]),
            snap.period, buf)
    if parts is None:
        K.accumulate_sides(*args)
    else:
        K.accumulate_sides_parallel(*args, parts)
    return buf


@pytest.mark.parametrize("ellipsoids", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cell_ranges_give_bitwise_the_one_thread_sums(seed, ellipsoids):
    snap = shuffled(sg.examples.random_assembly(250, seed=seed, ellipsoids=ellipsoids), seed)
    rng = np.random.default_rng(seed)
    owned = rng.random(snap.n_particles) < 0.7        # an MPI rank's view: ghosts present
    for shape in [(1, 1, 1), (2, 3, 4), (6, 6, 6), (17, 1, 9)]:
        grid = sg.Grid(*snap.extent(), shape)
        for own in (None, owned):
            one = _sides(snap, grid, owned=own)
            for parts in (1, 2, 3, 5, 64):
                assert np.array_equal(one, _sides(snap, grid, parts, owned=own))


def test_threads_do_not_change_any_formula_on_shuffled_rows():
    snap = shuffled(sg.examples.random_assembly(300, seed=7), 7)
    with sg.threads(1):
        one = sg.grid_stress(snap, formulas="all", shape=(4, 3, 5))
        ps1 = sg.particle_stress(snap)
    with sg.threads(sg.get_threads() if sg.get_threads() > 1 else 1):
        many = sg.grid_stress(snap, formulas="all", shape=(4, 3, 5))
        psn = sg.particle_stress(snap)
    for name in sg.FORMULAS:
        assert np.array_equal(one[name].sigma, many[name].sigma)
    assert np.array_equal(ps1, psn)


@pytest.mark.parametrize("seed", [3, 4])
def test_shuffled_rows_match_the_naive_twin(seed):
    base = sg.examples.random_assembly(200, seed=seed)
    snap = shuffled(base, seed)
    shape = (3, 2, 3)
    lo, hi = snap.extent()
    fields = sg.grid_stress(snap, formulas="all", shape=shape)
    ordered = sg.grid_stress(base, formulas="all", shape=shape)
    a, dw = naive_kinematics(snap)
    cells = [cell_of(x, lo, hi, shape) for x in snap.x]
    vol = float(np.prod((hi - lo) / np.asarray(shape)))
    for name in sg.FORMULAS:
        np.testing.assert_allclose(fields[name].sigma, ordered[name].sigma, rtol=1e-10,
                                   atol=1e-12 * np.abs(ordered[name].sigma).max())
        for ix in range(shape[0]):
            for iy in range(shape[1]):
                for iz in range(shape[2]):
                    inside = [c == (ix, iy, iz) for c in cells]
                    want = naive_stress(snap, name, inside, vol, a, dw)
                    got = fields[name].sigma[ix, iy, iz]
                    np.testing.assert_allclose(got, want, rtol=1e-9,
                                               atol=1e-9 * max(np.abs(want).max(), 1e-3))


def test_periodic_sums_on_threads(tmp_path):
    snap = sg.examples.random_assembly(216, seed=5, walls=False)
    lo, hi = snap.extent()
    per = sg.Snapshot(snap.particles, snap.contacts, None, gravity=snap.gravity,
                      periodic=(True, True, False), domain=(lo - 1e-4, hi + 1e-4))
    grid = sg.Grid(*per.extent(), (3, 3, 3))
    one = _sides(per, grid)
    assert np.array_equal(one, _sides(per, grid, 2))


def test_cli_output_is_the_same_bytes_on_one_and_two_threads(tmp_path):
    outs = []
    for n in ("1", "2"):
        out = tmp_path / f"t{n}.json"
        env = {**os.environ, "NUMBA_NUM_THREADS": "2"}
        subprocess.run([EXE, "--threads", n, "compare-formulas", str(BED / "particles.csv"),
                        str(BED / "contacts.csv"), str(BED / "walls.csv"), "--json", "-o",
                        str(out)], check=True, env=env, capture_output=True, timeout=120)
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    assert json.loads(outs[0])["counts"]["particles"] == 600


def test_threads_refuses_a_bad_count():
    with pytest.raises(sg.InputError, match="threads"):
        sg.set_threads(0)
    with pytest.raises(sg.InputError, match="threads"):
        sg.set_threads(10_000)
