"""RAI, the hand-worked example, ownership, empty cells, periodic images, partial sums, sweeps,
derived measures and validation errors."""

import numpy as np
import pandas as pd
import pytest

import stressgrid as sg
from naive import naive_rai


# ---------------------------------------------------------------- RAI
TABLE4 = {  # the paper's Table 4 tensors and printed RAI (%)
    "bagi": ([[-2.09e2, -9.84, 5.25], [-9.84, -2.11e2, -4.00e-1], [5.25, -4.00e-1, -2.76e2]],
             0.028),
    "weber": ([[-1.88e2, -9.42, 4.69], [-9.95, -1.90e2, -1.05], [5.62, -5.35e-1, -2.55e2]], 5.2),
    "drescher": ([[-2.09e2, -9.84, 5.25], [-9.84, -2.11e2, -4.74e-1], [2.19e2, 2.14e2, 1.88e1]],
                 94.7),
}


@pytest.mark.parametrize("name", ["weber", "drescher"])
def test_rai_reproduces_paper_table4(name):
    sigma, printed = TABLE4[name]
    assert abs(100 * sg.rai(np.array(sigma)) - printed) <= 0.05


def test_rai_of_printed_bagi_is_small():
    # Bagi's printed tensor is symmetric to its printed digits but for one rounded entry
    sigma, _ = TABLE4["bagi"]
    assert 100 * sg.rai(np.array(sigma)) < 3.0


def test_rai_against_reference_and_edge_cases():
    rng = np.random.default_rng(0)
    stack = rng.normal(size=(4, 5, 3, 3))
    got = sg.rai(stack)
    assert got.shape == (4, 5)
    want = np.vectorize(lambda k: naive_rai(stack.reshape(-1, 3, 3)[k]))(np.arange(20))
    np.testing.assert_allclose(got.ravel(), want, rtol=1e-12)
    assert sg.rai(np.diag([1.0, 2.0, 3.0])) == 0.0          # symmetric and diagonal: 0/0 -> 0
    skew_on_diag = np.diag([1.0, 2.0, 3.0]) + np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 0.0]])
    assert sg.rai(skew_on_diag) == np.inf                    # asymmetric, diagonal sym part
    sym = np.array([[1, 2, 0], [2, 1, 0], [0, 0, 1.0]])
    assert sg.rai(sym) == 0.0
    # the axis-independent measure is finite where RAI is not
    assert 0 < sg.asymmetry(skew_on_diag) < 1


# ---------------------------------------------------------------- hand-worked example
def test_two_particles_by_hand():
    snap = sg.examples.two_spheres()   # force (-10, 0, 0) on 1 at (0.5, 0, 0); masses 1
    V = 8.0
    t = sg.compare(snap, volume=V)
    # both inside: Weber = Bagi = f⊗l / V = (-10)(1)/8
    for name in ("weber", "bagi", "nicot", "nicot2"):
        assert t.loc[name, "s_xx"] == -1.25
    assert t.loc["drescher", "s_xx"] == 0.0                  # no external contact
    # De Saxcé: sum m (x - o) (g - a): particle 2 at x = 1 with a = +10 -> -10/8
    assert t.loc["desaxce", "s_xx"] == -1.25
    # De Saxcé-2 = Bagi - sum m (x - o) a / V = -1.25 - 10/8
    assert t.loc["desaxce2", "s_xx"] == -2.5
    assert t.attrs["counts"] == {"particles": 2, "internal": 1, "external": 0, "wall": 0}
    # a box around particle 1 only: the contact is external; l^e = 0.5
    box = sg.Box((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))
    assert sg.stress(snap, "bagi", region=box)[0, 0] == -10 * 0.5 / 1.0
    assert sg.stress(snap, "weber", region=box)[0, 0] == 0.0
    assert sg.stress(snap, "drescher", region=box)[0, 0] == -10 * 0.5 / 1.0
    assert sg.stress(snap, "drescher", region=box, origin=(0.25, 0, 0))[0, 0] == -10 * 0.25
    np.testing.assert_array_equal(sg.stress(snap, "bagi", region=box)[1:, :], 0.0)


# ---------------------------------------------------------------- ownership and cells
def _line_of_spheres(xs):
    n = len(xs)
    return sg.Snapshot({"id": np.arange(n), "x": xs, "y": np.zeros(n), "z": np.zeros(n),
                        "radius": np.full(n, 0.1), "mass": np.ones(n)}, gravity=(0, 0, 0))


def test_particles_on_cell_faces_belong_to_one_cell():
    # centroids exactly on the interior face x = 1 and on the closed outer faces x = 0 and 2
    snap = _line_of_spheres([0.0, 1.0, 2.0, 0.5])
    f = sg.grid_stress(snap, "bagi", (2, 1, 1), bounds=((0, -1, -1), (2, 1, 1)))
    assert f.count[:, 0, 0].tolist() == [2, 2]   # 0 and 0.5 in cell 0; 1 and 2 in cell 1
    assert sg.Grid((0, -1, -1), (2, 1, 1), (2, 1, 1)).cell_of(np.array([[2.0000001, 0, 0]]))[0] == -1
    # a box over the same bounds holds exactly the particles of its cells
    box = sg.partial_sums(snap, sg.Box((0, -1, -1), (2, 1, 1)))
    assert box.scalars[0, 0] == 4


def test_empty_cells_are_zero_and_flagged():
    snap = sg.examples.random_assembly(27, seed=1)
    lo, hi = snap.extent()
    hi2 = hi + (hi - lo)           # doubles the box: the upper cells are empty
    f = sg.grid_stress(snap, formulas="all", shape=(2, 2, 2), bounds=(lo, hi2))
    empty = f["bagi"].count == 0
    assert empty.sum() == 7
    assert np.all(f["bagi"].sigma[empty] == 0)
    assert np.all(np.isnan(f["bagi"].coordination[empty]))
    assert np.all(f["bagi"].rai()[empty] == 0)
    assert np.all(f["bagi"].solid_fraction[empty] == 0)


def test_cell_packing_and_fabric():
    snap = sg.examples.random_assembly(64, seed=3, walls=False)
    f = sg.grid_stress(snap, "bagi", (1, 1, 1))
    vol = snap.volume_p.sum()
    assert f.solid_fraction[0, 0, 0] == pytest.approx(vol / np.prod(np.subtract(*snap.extent()[::-1])))
    assert f.coordination[0, 0, 0] == pytest.approx(2 * snap.n_contacts / snap.n_particles)
    assert np.trace(f.fabric[0, 0, 0]) == pytest.approx(1.0)
    table = f.to_frame()
    assert len(table) == 1 and {"s_zz", "rai", "solid_fraction", "coordination"} <= set(table)


# ---------------------------------------------------------------- periodic images
def _wrapped_in_x(snap, xm, L):
    """Wrap positions and contact points into a periodic x-range [xm, xm + L)."""
    w = lambda v: xm + np.mod(v - xm, L)  # noqa: E731
    p = snap.particles
    p["x"] = w(p["x"].to_numpy())
    c = snap.contacts
    c["cx"] = w(c["cx"].to_numpy())
    walls = snap.wall_contacts
    walls["cx"] = w(walls["cx"].to_numpy())
    lo, hi = snap.extent()
    domain = ((xm, lo[1], lo[2]), (xm + L, hi[1], hi[2]))
    return sg.Snapshot(p, c, walls, gravity=snap.gravity, periodic=(True, False, False),
                       domain=domain), domain


def test_periodic_assembly_equals_the_unwrapped_one():
    snap = sg.examples.random_assembly(216, seed=9, ellipsoids=True)
    lo, hi = snap.extent()
    L = 1.3 * (hi[0] - lo[0])
    xm = 0.5 * (lo[0] + hi[0])           # the periodic boundary cuts the assembly in half
    per, domain = _wrapped_in_x(snap, xm, L)
    assert np.any(per.x[:, 0] > hi[0])   # some particles really were moved by L
    V = float(np.prod(np.subtract(domain[1], domain[0])))
    whole = sg.Box(*domain)
    for name in ("weber", "bagi", "nicot", "nicot2"):
        np.testing.assert_allclose(sg.stress(per, name, region=whole),
                                   sg.stress(snap, name, volume=V), rtol=1e-10, atol=1e-12)
    # cell k of a periodic grid = cells k and k + n of the unwrapped grid over twice the range
    n = 4
    fp = sg.grid_stress(per, "bagi", (n, 1, 1), bounds=domain)
    lo2 = (xm - L, domain[0][1], domain[0][2])
    fu = sg.grid_stress(snap, "bagi", (2 * n, 1, 1), bounds=(lo2, domain[1]))
    np.testing.assert_allclose(fp.sigma[:, 0, 0], fu.sigma[:n, 0, 0] + fu.sigma[n:, 0, 0],
                               rtol=1e-10, atol=1e-9)
    assert fp.count.sum() == snap.n_particles


def test_region_straddling_a_periodic_boundary():
    snap = sg.examples.random_assembly(216, seed=4)
    lo, hi = snap.extent()
    L = 1.3 * (hi[0] - lo[0])
    xm = 0.5 * (lo[0] + hi[0])
    per, domain = _wrapped_in_x(snap, xm, L)
    # the box [lo, xm] of the unwrapped assembly is [lo + L, xm + L] of the periodic one
    a = sg.stress(snap, "bagi", region=sg.Box(lo, (xm - 1e-12, hi[1], hi[2])))
    b = sg.stress(per, "bagi", region=sg.Box((lo[0] + L, lo[1], lo[2]), (xm + L - 1e-12, hi[1], hi[2])))
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-9)


# ---------------------------------------------------------------- partial sums
def test_partial_sums_merge_over_owners_and_chunks():
    snap = sg.examples.random_assembly(125, seed=6, ellipsoids=True)
    grid = sg.Grid(*snap.extent(), (2, 3, 2))
    whole = sg.partial_sums(snap, grid)
    owner = np.random.default_rng(0).integers(0, 3, snap.n_particles)
    merged = sg.partial_sums(snap, grid, owned=owner == 0)
    for r in (1, 2):
        merged += sg.partial_sums(snap, grid, owned=owner == r)
    np.testing.assert_allclose(merged.buffer, whole.buffer, rtol=1e-12, atol=1e-15)
    # contacts without particle terms + particle terms without contacts = everything
    parts = sg.partial_sums(snap, grid, contact_terms=False) + \
        sg.partial_sums(snap, grid, particle_terms=False)
    np.testing.assert_allclose(parts.buffer, whole.buffer, rtol=1e-12, atol=1e-15)
    for name in sg.FORMULAS:
        np.testing.assert_allclose(sg.StressField(merged, name).sigma,
                                   sg.grid_stress(snap, name, grid).sigma, rtol=1e-10, atol=1e-9)
    with pytest.raises(sg.InputError, match="same grid"):
        whole + sg.partial_sums(snap, sg.Grid(*snap.extent(), (1, 1, 1)))
    with pytest.raises(sg.InputError, match="needs the particle terms"):
        sg.partial_sums(snap, grid, formulas="bagi").sigma("desaxce")


# ---------------------------------------------------------------- sweep and compare
def test_sweep_table():
    snap = sg.examples.random_assembly(343, seed=8)
    lo, hi = snap.extent()
    t = sg.sweep(snap, "bagi", [(1, 1, 1), (3, 3, 3), (5, 5, 5)], probes="center")
    assert list(t["shape"]) == ["1x1x1", "3x3x3", "5x5x5"]
    assert list(t["ix"]) == [0, 1, 2]
    assert t["whole_region_check"].max() < 1e-12
    # 1x1x1 is the whole region
    np.testing.assert_allclose(t.loc[0, ["s_xx", "s_yy", "s_zz"]].to_numpy(dtype=float),
                               np.diag(sg.stress(snap, "bagi")), rtol=1e-12)
    tw = sg.sweep(snap, "weber", [(3, 3, 3)], probes=[(lo + hi) / 2, lo])
    assert len(tw) == 2 and tw["whole_region_check"].iloc[0] > 1e-3
    with pytest.raises(sg.InputError, match="outside the grid"):
        sg.sweep(snap, "bagi", [(2, 2, 2)], probes=[hi + 1])


# ---------------------------------------------------------------- derived measures
def test_derived_measures():
    s = np.array([[-100.0, 10, 0], [10, -100, 0], [0, 0, -300]])
    vals, vecs = sg.principal(s)
    np.testing.assert_allclose(vals, [-300, -110, -90])
    np.testing.assert_allclose(s @ vecs, vecs * vals, atol=1e-12)
    assert sg.mean_stress(s) == pytest.approx(500 / 3)
    dev = s + sg.mean_stress(s) * np.eye(3)
    assert sg.deviatoric_stress(s) == pytest.approx(np.sqrt(1.5 * np.sum(dev * dev)))
    assert sg.k0(s) == pytest.approx(100 / 300)
    assert sg.k0(s, vertical=(1, 0, 0)) == pytest.approx(200 / 100)


# ---------------------------------------------------------------- validation
def _good():
    p = {"id": [1, 2], "x": [0.0, 1.0], "y": [0.0, 0.0], "z": [0.0, 0.0],
         "radius": [0.5, 0.5], "mass": [1.0, 1.0]}
    c = {"i": [1], "j": [2], "cx": [0.5], "cy": [0.0], "cz": [0.0],
         "fx": [-1.0], "fy": [0.0], "fz": [0.0]}
    return p, c


@pytest.mark.parametrize("change, match", [
    (lambda p, c: p.update(id=[1, 1]), r"duplicate id 1 \(rows 0 and 1\)"),
    (lambda p, c: c.update(j=[7]), r"row 0 names particle id 7 in column 'j'"),
    (lambda p, c: p.update(x=[0.0, np.nan]), r"column 'x' row 1 \(particle id 2\) is nan"),
    (lambda p, c: c.update(fx=[np.inf]), r"column 'fx' row 0 is inf"),
    (lambda p, c: p.update(y=[0.0]), r"column 'y' has 1 rows but column 'id' has 2"),
    (lambda p, c: p.pop("mass"), r"no 'mass' column, and no 'density'"),
    (lambda p, c: p.pop("radius"), r"no shape columns"),
    (lambda p, c: p.pop("z"), r"missing column 'z'"),
    (lambda p, c: c.update(cx=[5.0]), r"row 0 \(i=1, j=2\): the contact point is 10 radii from particle 1"),
    (lambda p, c: c.update(i=[2]), r"contact of particle 2 with itself"),
    (lambda p, c: p.update(radius=[0.5, -1.0]), r"row 1 \(id 2\) has a non-positive size"),
    (lambda p, c: p.update(x=np.zeros((2, 3))), r"column 'x' has shape \(2, 3\)"),
    (lambda p, c: p.update(vx=[0.0, 0.0]), r"has 'vx' but not \['vy', 'vz'\]"),
])
def test_validation_errors_name_the_problem(change, match):
    p, c = _good()
    change(p, c)
    with pytest.raises(sg.InputError, match=match) as info:
        sg.Snapshot(p, c)
    assert isinstance(info.value, ValueError)
    assert "\n" not in str(info.value)


def test_density_gives_mass_and_dataframes_round_trip():
    p, c = _good()
    p.pop("mass")
    p["density"] = [1000.0, 1000.0]
    snap = sg.Snapshot(pd.DataFrame(p), pd.DataFrame(c))
    assert snap.mass[0] == pytest.approx(1000 * 4 / 3 * np.pi * 0.125)
    again = sg.Snapshot(snap.particles, snap.contacts)
    np.testing.assert_array_equal(again.x, snap.x)
    assert not snap.x.flags.writeable


def test_other_argument_errors():
    snap = sg.examples.two_spheres()
    with pytest.raises(sg.InputError, match="unknown name 'love'"):
        sg.stress(snap, "love")
    with pytest.raises(sg.InputError, match="expected 3 positive integers"):
        sg.grid_stress(snap, "bagi", (2, 0, 1))
    with pytest.raises(sg.InputError, match="kinematics='data': the particle table has no ax"):
        sg.stress(snap, "desaxce", kinematics="data")
    with pytest.raises(sg.InputError, match="volume"):
        sg.stress(snap, "bagi", volume=-1)
    walls = sg.Snapshot(snap.particles, snap.contacts, gravity=(0, 0, -9.81), walls=True)
    with pytest.raises(sg.InputError, match="has walls and no wall contacts"):
        sg.stress(walls, "desaxce")
    assert np.isfinite(sg.stress(walls, "bagi")).all()   # Bagi needs no kinematics


def test_the_old_attribute_names_still_work_with_a_deprecation_warning():
    from stressgrid.snapshot import RENAMED

    snap = sg.examples.random_assembly(12, seed=1)
    for old, new in RENAMED.items():
        with pytest.warns(DeprecationWarning, match=f"Snapshot.{old} is deprecated; use "
                                                    f"Snapshot.{new}"):
            value = getattr(snap, old)
        assert value is getattr(snap, new)
    with pytest.raises(AttributeError, match="no attribute 'bogus'"):
        snap.bogus


def test_grid_stress_one_formula_gives_a_field_several_give_a_dict():
    snap = sg.examples.random_assembly(40, seed=2)
    one = sg.grid_stress(snap, "weber", (2, 2, 1))
    several = sg.grid_stress(snap, shape=(2, 2, 1), formulas=["weber", "bagi"])
    assert isinstance(one, sg.StressField) and list(several) == ["weber", "bagi"]
    assert one.sigma.tobytes() == several["weber"].sigma.tobytes()
    # the spelling of earlier releases (several names as `formula`) still works, and warns
    with pytest.warns(DeprecationWarning, match="use grid_stress\\(snap, shape=..., formulas"):
        old = sg.grid_stress(snap, ["weber", "bagi"], (2, 2, 1))
    assert old["bagi"].sigma.tobytes() == several["bagi"].sigma.tobytes()
    # series' bounds default means what grid_stress's does: each frame's particle extent
    table = sg.series([snap], "bagi", (2, 2, 1))
    assert table.equals(sg.series([snap], "bagi", (2, 2, 1), bounds="follow"))
    bagi = sg.grid_stress(snap, "bagi", (2, 2, 1)).sigma
    np.testing.assert_array_equal(table["s_xx"].to_numpy(), bagi[..., 0, 0].ravel())
