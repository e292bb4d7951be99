"""The fast formulas against the loop-per-contact reference, and the identities of SPEC §3."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stressgrid as sg
from naive import cell_of, in_box, naive_kinematics, naive_stress

SETTINGS = settings(max_examples=15, deadline=None)


def assert_close(a, b, scale=None, rtol=1e-10):
    scale = scale if scale is not None else max(np.abs(b).max(), 1e-300)
    np.testing.assert_allclose(a, b, rtol=0, atol=rtol * scale)


@st.composite
def assemblies(draw):
    n = draw(st.integers(8, 60))
    seed = draw(st.integers(0, 10_000))
    ell = draw(st.booleans())
    return sg.examples.random_assembly(n, seed=seed, ellipsoids=ell, walls=draw(st.booleans()))


@SETTINGS
@given(snap=assemblies(), f=st.tuples(*[st.floats(0.0, 0.45)] * 3),
       g=st.tuples(*[st.floats(0.55, 1.0)] * 3),
       origin=st.tuples(*[st.floats(-1e-3, 1e-3)] * 3))
def test_every_formula_matches_reference_on_a_box(snap, f, g, origin):
    lo0, hi0 = snap.extent()
    lo = lo0 + np.asarray(f) * (hi0 - lo0)
    hi = lo0 + np.asarray(g) * (hi0 - lo0)
    inside = [in_box(x, lo, hi) for x in snap.x]
    if not any(inside):      # an empty region has no stress: an error, never a zero tensor
        with pytest.raises(sg.InputError, match="holds no particles"):
            sg.stress(snap, "bagi", region=sg.Box(lo, hi), origin=origin)
        return
    a, dw = naive_kinematics(snap)
    vol = float(np.prod(hi - lo))
    for name in sg.FORMULAS:
        got = sg.stress(snap, name, region=sg.Box(lo, hi), origin=origin)
        want = naive_stress(snap, name, inside, vol, a, dw, origin=origin)
        assert_close(got, want, scale=max(np.abs(want).max(), 1e-3))


@SETTINGS
@given(snap=assemblies(), shape=st.tuples(st.integers(1, 3), st.integers(1, 3), st.integers(1, 4)))
def test_every_formula_matches_reference_on_every_cell(snap, shape):
    lo, hi = snap.extent()
    a, dw = naive_kinematics(snap)
    fields = sg.grid_stress(snap, formulas="all", shape=shape)
    cells = [cell_of(x, lo, hi, shape) for x in snap.x]
    vol = float(np.prod((hi - lo) / np.asarray(shape)))
    for ix in range(shape[0]):
        for iy in range(shape[1]):
            for iz in range(shape[2]):
                inside = [c == (ix, iy, iz) for c in cells]
                for name in sg.FORMULAS:
                    want = naive_stress(snap, name, inside, vol, a, dw)
                    got = fields[name].sigma[ix, iy, iz]
                    assert_close(got, want, scale=max(np.abs(want).max(), 1e-3))
                assert fields["bagi"].count[ix, iy, iz] == sum(inside)


def test_general_region_matches_reference():
    snap = sg.examples.random_assembly(60, seed=5, ellipsoids=True)
    centre = snap.x.mean(axis=0)
    test = lambda x: np.linalg.norm(x - centre, axis=1) < 1.6e-3  # noqa: E731
    region = sg.Region(test, 1.0e-8, name="ball")
    inside = list(test(snap.x))
    assert 0 < sum(inside) < snap.n_particles
    a, dw = naive_kinematics(snap)
    for name in sg.FORMULAS:
        want = naive_stress(snap, name, inside, 1.0e-8, a, dw)
        assert_close(sg.stress(snap, name, region=region), want)


# ---------------------------------------------------------------- identities (SPEC §3)

def _pieces(snap, region, origin=(0, 0, 0)):
    inside = region.contains(snap.x)
    a, dw, _ = sg.kinematics(snap, "derived")
    F = {n: sg.stress(snap, n, region=region, origin=origin, kinematics="derived")
         for n in sg.FORMULAS}
    return inside, a, dw, F


@SETTINGS
@given(snap=assemblies(), origin=st.tuples(*[st.floats(-2e-3, 2e-3)] * 3))
def test_identities_on_dynamic_data(snap, origin):
    lo, hi = snap.extent()
    mid = (lo + hi) / 2
    region = sg.Box(lo, np.array([hi[0], hi[1], mid[2]]))
    V = region.volume
    inside, a, dw, F = _pieces(snap, region, origin)
    o = np.asarray(origin)
    m = snap.mass[inside]
    x = snap.x[inside]
    bagi = F["bagi"]
    scale = np.abs(bagi).max()
    # Bagi - Bagi^T = -(1/V) eps . sum tau
    from stressgrid.kinematics import contact_sums
    _, tau, _ = contact_sums(snap)
    t = tau[inside].sum(axis=0)
    eps = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps[i, j, k], eps[j, i, k] = 1, -1
    assert_close(bagi - bagi.T, -np.einsum("ijk,k->ij", eps, t) / V, scale=scale)
    # Drescher = Bagi + (1/V) sum m (a - g) ⊗ (x - o)
    corr = np.einsum("p,pi,pj->ij", m, a[inside] - snap.gravity, x - o) / V
    assert_close(F["drescher"], bagi + corr, scale=scale)
    # De Saxcé = Nicot2^T, both symmetric
    assert_close(F["desaxce"], F["nicot2"].T, scale=scale)
    assert_close(F["desaxce"], F["desaxce"].T, scale=scale)
    assert_close(F["nicot2"], F["nicot2"].T, scale=scale)
    # De Saxcé-2 = De Saxcé + (Bagi - Bagi^T) - (1/V) sum m (x - o) ⊗ a
    ma = np.einsum("p,pi,pj->ij", m, x - o, a[inside]) / V
    assert_close(F["desaxce2"], F["desaxce"] + (bagi - bagi.T) - ma, scale=scale)


@SETTINGS
@given(snap=assemblies(), shift=st.tuples(*[st.floats(-1e-2, 1e-2)] * 3),
       o1=st.tuples(*[st.floats(-1e-2, 1e-2)] * 3))
def test_origin_and_translation(snap, shift, o1):
    region = sg.default_region(snap)
    V = region.volume
    d0 = sg.stress(snap, "desaxce2", region=region)
    d1 = sg.stress(snap, "desaxce2", region=region, origin=o1)
    a, _, _ = sg.kinematics(snap)
    msum = (snap.mass[:, None] * a).sum(axis=0)
    scale = np.abs(d0).max()
    # De Saxcé-2(o') - De Saxcé-2(o) = (1/V) (o' - o) ⊗ sum m a
    assert_close(d1 - d0, np.outer(np.asarray(o1), msum) / V, scale=scale)
    # De Saxcé and Nicot-2 are translation invariant: move everything and the region together
    s = np.asarray(shift)
    moved = _translated(snap, s)
    box2 = sg.Box(region.lo + s, region.hi + s)
    for name in ("desaxce", "nicot2", "bagi", "weber", "nicot"):
        assert_close(sg.stress(moved, name, region=box2), sg.stress(snap, name, region=region),
                     scale=scale, rtol=1e-8)


def _translated(snap, s):
    p = snap.particles
    for k, c in enumerate("xyz"):
        p[c] = p[c] + s[k]
    c = snap.contacts
    for k, name in enumerate(("cx", "cy", "cz")):
        c[name] = c[name] + s[k]
    w = snap.wall_contacts if snap.has_wall_contacts else None
    if w is not None:
        for k, name in enumerate(("cx", "cy", "cz")):
            w[name] = w[name] + s[k]
    return sg.Snapshot(p, c, w, gravity=snap.gravity, **dict(snap.meta))


def _balanced_at_rest(snap):
    """The same assembly with extra wall contacts that balance every particle's force and torque,
    and zero velocities: a truly static state (a = w = dw = 0 consistent with the forces)."""
    n = snap.n_particles
    F = np.zeros((n, 3))
    tau = np.zeros((n, 3))
    for rows, pts, fs in ((snap.contact_i, snap.contact_point, snap.contact_force), (snap.contact_j, snap.contact_point, -snap.contact_force),
                          (snap.wall_i, snap.wall_point, snap.wall_force)):
        np.add.at(F, rows, fs)
        np.add.at(tau, rows, np.cross(pts - snap.x[rows], fs))
    F += snap.mass[:, None] * snap.gravity
    r = 0.5 * snap.semi.min(axis=1)
    # a direction d perpendicular to tau, |d| = r
    trial = np.where(np.abs(tau[:, :1]) < np.abs(tau[:, 1:2]), [[1.0, 0, 0]], [[0, 1.0, 0]])
    d = np.cross(tau, trial)
    d *= (r / np.linalg.norm(d, axis=1))[:, None]
    f = -np.cross(tau, d) / (2 * r ** 2)[:, None]
    pts = np.concatenate([snap.x, snap.x + d, snap.x - d])
    forces = np.concatenate([-F, f, -f])
    ids = np.tile(snap.ids, 3)
    w = snap.wall_contacts if snap.has_wall_contacts else snap.wall_contacts.iloc[:0]
    extra = {"i": ids, "wall": np.full(3 * n, 99), "cx": pts[:, 0], "cy": pts[:, 1],
             "cz": pts[:, 2], "fx": forces[:, 0], "fy": forces[:, 1], "fz": forces[:, 2]}
    import pandas as pd
    walls = pd.concat([w, pd.DataFrame(extra)], ignore_index=True)
    p = snap.particles
    for c in ("vx", "vy", "vz", "wx", "wy", "wz"):
        p[c] = 0.0
    return sg.Snapshot(p, snap.contacts, walls, gravity=snap.gravity, **dict(snap.meta))


@pytest.mark.parametrize("ell", [False, True])
def test_at_rest_formulas_coincide(ell):
    snap = _balanced_at_rest(sg.examples.random_assembly(64, seed=11, ellipsoids=ell))
    a, dw, _ = sg.kinematics(snap, "derived")
    assert np.abs(a).max() < 1e-9 and np.abs(dw).max() < 1e-6
    region = sg.default_region(snap)
    F = {n: sg.stress(snap, n, region=region, kinematics="derived") for n in sg.FORMULAS}
    scale = np.abs(F["bagi"]).max()
    assert_close(F["bagi"], F["bagi"].T, scale=scale, rtol=1e-9)
    assert_close(F["nicot2"], F["bagi"], scale=scale, rtol=1e-9)
    assert_close(F["desaxce2"], F["bagi"], scale=scale, rtol=1e-9)
    assert_close(F["desaxce"].T, F["bagi"], scale=scale, rtol=1e-9)
    assert_close(F["nicot"], F["weber"], scale=scale, rtol=1e-9)
    assert sg.rai(F["bagi"]) < 1e-8
    # Weber is not symmetric even at rest: its RAI is far from zero
    assert sg.rai(F["weber"]) > 1e-3


def test_additivity_over_cells_and_weber_failure():
    snap = sg.examples.random_assembly(300, seed=2, ellipsoids=True)
    lo, hi = snap.extent()
    fields = sg.grid_stress(snap, formulas="all", shape=(3, 2, 4), bounds=(lo, hi))
    for name in sg.FORMULAS:
        whole = sg.stress(snap, name, region=sg.Box(lo, hi))
        total = fields[name].total()
        scale = np.abs(whole).max()
        if name in sg.ADDITIVE:
            assert_close(total, whole, scale=scale)
        else:
            assert np.abs(total - whole).max() > 1e-3 * scale, name


def test_kinetic_term():
    snap = sg.examples.random_assembly(40, seed=4)
    region = sg.default_region(snap)
    kin = sg.kinetic_stress(snap, region=region)
    m, v = snap.mass, snap.v
    vbar = (m[:, None] * v).sum(0) / m.sum()
    vp = v - vbar
    want = -np.einsum("p,pi,pj->ij", m, vp, vp) / region.volume
    assert_close(kin, want)
    assert sg.stress(snap, "bagi", region=region).shape == (3, 3)     # one return type
