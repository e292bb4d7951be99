"""refdem's periodic cells: the forces of a periodic bed are those of the centre copy of the bed
replicated 3 x 3 x 3 (spheres and ellipsoids); contacts across a face, an edge and a corner; the
stress the cell reports is stressgrid's Bagi stress of the gathered snapshot; a deforming cell
follows its rate exactly, a stress-controlled one holds its target, and a restart continues
exactly; the case's errors."""

import numpy as np
import pandas as pd
import pytest

import refdem
import stressgrid as sg
from refdem.kernels import cell as KC

MATERIAL = dict(youngs_modulus=1e7, poisson_ratio=0.25, density=2650.0, friction=0.4,
                damping_ratio=0.2)
CODES = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], float)


def jittered_bed(seed=1, shape=(6, 5, 4), L=(0.012, 0.010, 0.011)):
    """A dense, moving bed of ~1 mm spheres in a periodic box (many contacts across faces)."""
    rng = np.random.default_rng(seed)
    L = np.asarray(L)
    g = np.stack(np.meshgrid(*[np.arange(k) for k in shape], indexing="ij"), -1).reshape(-1, 3)
    x = np.mod((g + 0.5) * (L / np.array(shape)) + rng.normal(0, 2e-4, g.shape), L)
    n = len(x)
    r = rng.uniform(0.00095, 0.00115, n)
    return L, x, r, rng.normal(0, 0.05, (n, 3)), rng.normal(0, 20, (n, 3)), rng


def by_id(sim):
    o = np.argsort(sim.ids)
    n = sim.nown
    return sim.F[:n][o], sim.T[:n][o], sim.x[:n][o], sim.v[:n][o]


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid"])
def test_forces_equal_the_centre_copy_of_the_bed_replicated_3x3x3(shape):
    L, x, r, v, w, rng = jittered_bed()
    n = len(x)
    extra, extra27 = {}, {}
    if shape == "ellipsoid":
        semi = np.c_[r, 0.8 * r, 0.6 * r] * 1.1
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1)[:, None]
        extra, extra27 = dict(semi=semi, q=q), dict(semi=np.tile(semi, (27, 1)),
                                                   q=np.tile(q, (27, 1)))
    run = dict(dt=1e-6, steps=10, gravity=[0.0, 0.0, 0.0])
    per = refdem.Simulation.from_state(
        x, r, v, w, material=MATERIAL, run=run, progress=False,
        container={"lo": [0, 0, 0], "hi": L.tolist(), "periodic": "xyz", "walls": []}, **extra)
    rep = refdem.Simulation.from_state(
        np.concatenate([x + c * L for c in CODES]), np.tile(r, 27), np.tile(v, (27, 1)),
        np.tile(w, (27, 1)), material=MATERIAL, run=run, progress=False,
        container={"lo": (-L - 0.01).tolist(), "hi": (2 * L + 0.01).tolist(), "walls": []},
        **extra27)
    centre = slice(13 * n, 14 * n)             # code (0, 0, 0): the bed itself
    across = per.state.nlocal - n
    assert across > 50                          # images of particles near the faces
    assert per.counts[0] > 40
    for step in range(2):
        Fp, Tp, xp, vp = by_id(per)
        Fr, Tr, xr, vr = by_id(rep)
        scale = np.abs(Fp).max()
        np.testing.assert_allclose(Fp, Fr[centre], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(Tp, Tr[centre], rtol=0, atol=1e-12 * np.abs(Tp).max())
        np.testing.assert_allclose(vp, vr[centre], rtol=0, atol=1e-14)
        per.advance(5)
        rep.advance(5)                          # springs, damping and turning ellipsoids too


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid"])
def test_both_computations_of_a_contact_across_a_face_keep_the_same_spring(shape):
    """A contact across a face is computed by each of its particles with the other's image;
    the two must be the same numbers, or the pair's two springs drift apart and, once it no
    longer crosses the face (a particle wrapped), two ranks would go on from different springs.
    After 200 steps every spring of the slots equals its partner's, bitwise."""
    L, x, r, v, w, rng = jittered_bed(seed=3)
    n = len(x)
    extra = {}
    if shape == "ellipsoid":
        q = rng.normal(size=(n, 4))
        extra = dict(semi=np.c_[r, 0.8 * r, 0.6 * r] * 1.1,
                     q=q / np.linalg.norm(q, axis=1)[:, None])
    sim = refdem.Simulation.from_state(
        x, r, v, w, material=dict(MATERIAL, rolling_resistance=0.1) if shape == "sphere" else
        MATERIAL, run=dict(dt=1e-6, steps=10, gravity=[0.0, 0.0, 0.0]), progress=False,
        container={"lo": [0, 0, 0], "hi": L.tolist(), "periodic": "xyz", "walls": []}, **extra)
    sim.advance(200)
    st = sim.state
    sim.pairs.springs_to_slots(st)
    row = {int(g): k for k, g in enumerate(st.gid[:st.nown])}
    springs = {}
    for k in range(st.nown):
        for h in range(st.hist_n[k]):
            springs[(int(st.gid[k]), int(st.hist_gid[k, h]))] = st.hist_s[k, h].copy()
    across = 0
    for (a, b), s in springs.items():
        np.testing.assert_array_equal(springs[(b, a)], s)
        d = np.abs(sim.x[row[a]] - sim.x[row[b]])
        across += bool((d > 0.5 * L).any())
    assert across >= 10                          # pairs across a face, kept by both sides


@pytest.mark.parametrize("code", [(1, 0, 0), (0, 0, -1), (1, -1, 0), (1, 1, 1)],
                         ids=["face x", "face z", "edge xy", "corner xyz"])
def test_a_contact_across_a_face_an_edge_and_a_corner(code):
    """Two spheres overlapping only through the periodic faces: the force and torques of the same
    pair side by side in a plain box, one contact in the snapshot, and the cell's Bagi stress
    f ⊗ l / V with the branch vector across the faces."""
    L = np.array([0.01, 0.011, 0.012])
    code = np.asarray(code, float)
    a = np.where(code > 0, L - 0.0004, np.where(code < 0, 0.0004, 0.5 * L))
    branch = 0.00195 * code / np.linalg.norm(code)          # from a to b's image: overlap 0.05 mm
    b = np.mod(a + branch, L)
    r = np.array([0.001, 0.001])
    v = np.array([[0.01, -0.02, 0.0], [0.0, 0.01, 0.03]])
    w = np.array([[0.0, 5.0, 0.0], [1.0, 0.0, -2.0]])
    run = dict(dt=1e-6, steps=1, gravity=[0.0, 0.0, 0.0])
    per = refdem.Simulation.from_state(
        np.array([a, b]), r, v, w, material=MATERIAL, run=run, progress=False,
        container={"lo": [0, 0, 0], "hi": L.tolist(), "periodic": "xyz", "walls": []})
    pair = refdem.Simulation.from_state(np.array([a, a + branch]), r, v, w, material=MATERIAL,
                                        run=run, progress=False,
                                        container={"lo": [-1, -1, -1], "hi": [1, 1, 1],
                                                   "walls": []})
    for _ in range(3):
        # computed for each particle with the other's image (as a pair across two ranks is)
        assert per.counts[0] == 2 and pair.counts[0] == 1
        np.testing.assert_allclose(per.F[:2], pair.F[:2], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(per.T[:2], pair.T[:2], rtol=1e-12, atol=1e-18)
        per.advance(20)
        pair.advance(20)
    snap = per.snapshot()
    assert snap.n_contacts == 1 and snap.meta["periodic"] == (True, True, True)
    box = sg.Box(*snap.meta["domain"])
    stress = sg.stress(snap, "bagi", box)
    f = snap.contact_force[0]
    l_ = per.x[1] - per.x[0] if snap.contact_i[0] == 0 else per.x[0] - per.x[1]
    l_ = sg.min_image(l_[None], L)[0]
    np.testing.assert_allclose(stress, np.outer(f, l_) / L.prod(), rtol=1e-10,
                               atol=1e-12 * np.abs(f).max() * 0.002 / L.prod())
    rows = {r_["axis"]: r_ for r_ in per.cell_rows()}
    for k, axis in enumerate("xyz"):
        assert rows[axis]["stress"] == pytest.approx(-stress[k, k], rel=1e-10, abs=1e-9)


SERVO = """
[material]
youngs_modulus = 1.0e8
poisson_ratio = 0.25
density = 2650.0
friction = 0.3
damping_ratio = 0.3
local_damping = 0.3

[particles]
count = 400
radius = [0.0008, 0.0012]
seed = 5
placement = "random"
region = {{ lo = [0.0, 0.0, 0.0], hi = [0.02, 0.02, 0.02] }}

[container]
lo = [0.0, 0.0, 0.0]
hi = [0.02, 0.02, 0.02]
periodic = "xyz"
walls = []

[run]
dt = 1e-5
gravity = [0.0, 0.0, 0.0]
steps = {steps}
check_every = 1000

[output]
checkpoint_every = {checkpoint}

[grid]
bounds = "container"

{cell}
"""
ISOTROPIC = "\n".join(f"[cell.{a}]\nstress = 10000.0\nmax_rate = 2.0" for a in "xyz")


def test_a_stress_controlled_cell_holds_its_target_within_one_percent(tmp_path):
    case = refdem.from_dict(__import__("tomllib").loads(
        SERVO.format(steps=30000, checkpoint=0, cell=ISOTROPIC)))
    res = refdem.Simulation(case, out_dir=tmp_path / "o", progress=False).run()
    log = pd.read_csv(res.out_dir / "cell.csv")
    assert set(log["axis"]) == {"x", "y", "z"}
    first = log[log["step"] == 1000]
    assert (first["rate"] == -2.0).all() and (first["stress"] < 100.0).all()   # a gas at first
    last = log[log["step"] >= 28000]
    assert len(last) == 9
    np.testing.assert_allclose(last["stress"], 10000.0, rtol=0.01)
    assert (log.groupby("axis")["length"].last() < 0.0145).all()     # compressed by > 27 %
    # the cell's stress is the gathered snapshot's Bagi stress of the whole cell
    snap = sg.read(res.out_dir / "final.h5")
    assert snap.meta["periodic"] == (True, True, True)
    bagi = sg.stress(snap, "bagi", sg.Box(*snap.meta["domain"]))
    final = log[log["step"] == 30000].set_index("axis")
    for k, axis in enumerate("xyz"):
        assert final.loc[axis, "stress"] == pytest.approx(-bagi[k, k], rel=1e-9)


def test_a_prescribed_rate_deforms_exactly_and_a_restart_continues_exactly(tmp_path):
    """Compression along z at a true strain rate of -1/s after the isotropic servo stage: the
    length is L (1 + r dt) each step; a run resumed from its checkpoint ends bitwise where the
    uninterrupted run does."""
    cell = ISOTROPIC.replace("[cell.z]\nstress = 10000.0\nmax_rate = 2.0",
                             "[cell.z]\nrate = -1.0")
    tomllib = __import__("tomllib")
    whole = refdem.from_dict(tomllib.loads(SERVO.format(steps=3000, checkpoint=0, cell=cell)))
    res = refdem.Simulation(whole, out_dir=tmp_path / "whole", progress=False).run()
    log = pd.read_csv(res.out_dir / "cell.csv")
    z = log[log["axis"] == "z"].set_index("step")["length"]
    length = 0.02
    for step in range(1, 3001):
        length = length + -1.0 * length * 1e-5
        if step in z.index:
            assert z[step] == length
    # the mean field started with the rate: every particle's vz had -1/s (z - centre) added
    sim = refdem.Simulation(whole, out_dir=tmp_path / "v", progress=False)
    plain = refdem.Simulation(refdem.from_dict(tomllib.loads(
        SERVO.format(steps=3000, checkpoint=0, cell=""))), out_dir=tmp_path / "p",
        progress=False)
    np.testing.assert_allclose(sim.v[:, 2] - plain.v[:, 2], -1.0 * (sim.x[:, 2] - 0.01),
                               rtol=0, atol=1e-15)
    half = refdem.from_dict(tomllib.loads(SERVO.format(steps=3000, checkpoint=1500, cell=cell)))
    first = refdem.Simulation(half, out_dir=tmp_path / "first", progress=False)
    first.advance(1500)
    first.save_checkpoint(tmp_path / "ck.h5")
    again = refdem.Simulation.from_checkpoint(tmp_path / "ck.h5", whole,
                                              out_dir=tmp_path / "again", progress=False)
    again.advance(1500)
    ref = sg.read(res.out_dir / "final.h5")
    got = again.snapshot()
    np.testing.assert_array_equal(np.c_[got.x], np.c_[ref.x])
    np.testing.assert_array_equal(got.v, ref.v)
    np.testing.assert_array_equal(got.meta["domain"][1], ref.meta["domain"][1])


def test_wrapped_particles_and_images_under_a_deforming_cell():
    """A lone particle crossing the face of a stretching cell re-enters with the image's
    velocity (v - rate L), so its velocity relative to the mean field is unchanged."""
    arrays = KC.new_cell([0, 0, 0], [1.0, 1.0, 1.0], [True, False, False])
    arrays.rate[0] = 0.5
    x = np.array([[1.0 + 1e-9, 0.5, 0.5]])
    v = np.array([[0.7, 0.0, 0.0]])
    assert KC.wrap(x, v, 1, arrays)
    assert x[0, 0] == pytest.approx(1e-9) and v[0, 0] == 0.7 - 0.5
    # relative to the field r (x - c): 0.7 - 0.25 before, 0.2 - (-0.25) after
    assert v[0, 0] - 0.5 * (x[0, 0] - 0.5) == pytest.approx(0.7 - 0.5 * (1.0 - 0.5))
    assert not KC.wrap(x, v, 1, arrays)


@pytest.mark.parametrize("change, message", [
    ({"container": {"walls": ["x-", "z-"]}}, "periodic along 'xy'; leave out x-"),
    ({"cell": {"z": {"rate": 1.0}}}, "[cell.z] deforms an axis the cell is not periodic along"),
    ({"cell": {"x": {"rate": 1.0, "stress": 5.0}}}, "needs one of rate"),
    ({"cell": {"x": {"rate": 1.0, "gain": 0.5}}}, "gain and max_rate belong"),
    ({"cell": {"x": {"stress": 1e4}}}, "a stress-controlled cell needs its volume"),
    ({"container": {"periodic": "xq"}}, "expected the periodic axes"),
])
def test_case_errors(change, message):
    data = {"material": MATERIAL, "run": {"dt": 1e-5, "steps": 10},
            "particles": {"count": 10, "radius": 0.001,
                          "region": {"lo": [0, 0, 0], "hi": [0.01, 0.01, 0.01]}},
            "container": {"lo": [0, 0, 0], "hi": [0.02, 0.02, 0.02], "periodic": "xy"}}
    for k, v in change.items():
        data[k] = {**data.get(k, {}), **v}
    with pytest.raises(refdem.ConfigError) as err:
        refdem.from_dict(data)
    assert message in str(err.value)


def test_a_cell_shorter_than_two_pair_reaches_is_refused():
    data = {"material": MATERIAL, "run": {"dt": 1e-5, "steps": 10},
            "particles": {"count": 4, "radius": 0.001,
                          "region": {"lo": [0, 0, 0], "hi": [0.004, 0.02, 0.02]}},
            "container": {"lo": [0, 0, 0], "hi": [0.004, 0.02, 0.02], "periodic": "x",
                          "walls": ["z-"]}}
    with pytest.raises(refdem.ConfigError, match="cell is 0.004 m along x, expected more than "
                                                 "two pair reaches"):
        refdem.Simulation.from_config(data, progress=False)
