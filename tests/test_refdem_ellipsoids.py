"""refdem's ellipsoids: the sphere limit, energy and angular momentum, settling on the largest
face, deposited beds of the paper's three aspect ratios at rest, and rank independence."""

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import refdem
import stressgrid as sg
from mpirun import MPIEXEC, needs_mpi

ELASTIC = dict(youngs_modulus=1e7, poisson_ratio=0.25, density=2650.0, friction=0.0,
               damping_ratio=0.0)


def tilt_of_c_axis(q):
    r = Rotation.from_quat(q, scalar_first=True).as_matrix()
    return float(np.degrees(np.arccos(np.clip(abs(r[2, 2]), 0.0, 1.0))))


@pytest.mark.parametrize("rolling", [{}, dict(rolling_resistance=0.2,
                                               rolling_resistance_damping=0.0)])
def test_sphere_limit_gives_the_sphere_engines_forces(rolling):
    """Ellipsoids with a = b = c are spheres: the same forces, torques and trajectories, with
    and without rolling resistance (its springs; the dashpot's moment of inertia is each
    body's about the contact point, the sphere's about a point one radius away)."""
    rng = np.random.default_rng(8)
    r0 = 1e-3
    idx = np.argwhere(np.ones((4, 4, 4), bool)).astype(float)
    x = r0 * 1.0105 + idx * 1.98 * r0 + rng.uniform(0.0, 0.01, idx.shape) * r0
    radius = r0 * rng.uniform(0.99, 1.01, len(x))
    v = rng.normal(0, 0.2, x.shape)
    w = rng.normal(0, 20.0, x.shape)
    mat = dict(ELASTIC, friction=0.5, damping_ratio=0.3, **rolling)
    box = dict(lo=[0, 0, 0], hi=[0.0085, 0.0085, 0.02], walls=["x-", "y-", "z-"])
    run = dict(dt=1e-6, steps=1)
    spheres = refdem.Simulation.from_state(x, radius, v=v, w=w, material=mat, container=box,
                                           run=run, progress=False)
    q = Rotation.random(len(x), random_state=rng).as_quat(scalar_first=True)
    ells = refdem.Simulation.from_state(x, radius, v=v, w=w, semi=np.repeat(radius[:, None], 3, 1),
                                        q=q, material=mat, container=box, run=run,
                                        progress=False)
    assert spheres.counts[0] > 50                                 # pairs touching
    walls = 0
    for _ in range(3):
        scale = np.abs(spheres.F).max()
        np.testing.assert_allclose(ells.F[:ells.nown], spheres.F[:spheres.nown], rtol=1e-9,
                                   atol=1e-10 * scale)
        np.testing.assert_allclose(ells.T[:ells.nown], spheres.T[:spheres.nown], rtol=1e-8,
                                   atol=1e-9 * np.abs(spheres.T).max())
        spheres.advance(200)
        ells.advance(200)
        walls += spheres.counts[1]
        assert ells.counts[1] == spheres.counts[1] and ells.counts[0] == spheres.counts[0]
    assert walls > 0                                              # and walls
    np.testing.assert_allclose(ells.x, spheres.x, rtol=0, atol=1e-12)
    if rolling:                                                   # the rolling springs act
        assert np.abs(ells.pairs.nb_r).max() > 0 and np.abs(ells.state.whist[..., 3:]).max() > 0


def test_lone_spinning_ellipsoid_keeps_its_angular_momentum_and_energy():
    semi = np.array([[3e-3, 2.4e-3, 1.2e-3]])
    q = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_quat(scalar_first=True)[None]
    sim = refdem.Simulation.from_state(
        np.array([[0.05, 0.05, 0.05]]), semi[:, 0], w=np.array([[30.0, 50.0, -20.0]]),
        semi=semi, q=q, material=ELASTIC, container=dict(lo=[0, 0, 0], hi=[0.1, 0.1, 0.1],
                                                          walls=[]),
        run=dict(dt=1e-5, steps=1, gravity=[0, 0, 0]), progress=False)
    L0, e0, w0 = sim.L.copy(), sim.energies()["rotational"], sim.w.copy()
    sim.advance(20000)
    np.testing.assert_allclose(sim.L, L0, rtol=1e-13)
    assert abs(sim.energies()["rotational"] / e0 - 1) < 1e-8
    assert np.linalg.norm(sim.w - w0) > 1.0          # the axis wanders (torque-free precession)


def test_elastic_impact_of_spinning_ellipsoids_conserves_energy():
    semi = np.array([[3e-3, 2.4e-3, 1.6e-3], [2.5e-3, 2.0e-3, 1.0e-3]])
    q = Rotation.from_euler("xyz", [[0.3, 0.2, 0.1], [1.0, -0.5, 0.4]]).as_quat(
        scalar_first=True)
    x = np.array([[0.02, 0.02, 0.02], [0.0262, 0.0205, 0.0198]])
    v = np.array([[0.4, 0.0, 0.0], [-0.3, 0.02, 0.0]])
    w = np.array([[10.0, -30.0, 20.0], [-40.0, 15.0, 5.0]])
    # the paper's stiffness keeps the overlap small (Perram–Wertheim's normal is the exact
    # common normal only in the limit of touching, so a deep overlap would not be conservative)
    mat = dict(ELASTIC, youngs_modulus=4.5e10, fixed_hertz_radius=1.2e-3)
    sim = refdem.Simulation.from_state(x, semi[:, 0], v=v, w=w, semi=semi, q=q, material=mat,
                                       container=dict(lo=[0, 0, 0], hi=[0.05, 0.05, 0.05],
                                                      walls=[]),
                                       run=dict(dt=5e-8, steps=1, gravity=[0, 0, 0]),
                                       progress=False)
    e0 = sim.energies()["total"]
    touched = False
    for _ in range(60):
        sim.advance(2000)
        touched |= sim.counts[0] > 0
    assert touched and sim.counts[0] == 0          # they met and parted
    assert abs(sim.energies()["total"] / e0 - 1) < 1e-4
    # linear momentum is exchanged, not lost
    p = (sim.mass[:2, None] * sim.v[:2]).sum(axis=0)
    np.testing.assert_allclose(p, (sim.mass[:2, None] * v).sum(axis=0), atol=1e-12)


@pytest.mark.parametrize("angles", [[0.5, 0.3, 0.2], [0.6, 0.9, 0.2], [1.2, 0.4, 0.0]])
def test_an_ellipsoid_dropped_on_a_wall_settles_on_its_largest_face(angles):
    semi = np.array([[3e-3, 2.4e-3, 1.2e-3]])
    q = Rotation.from_euler("xyz", angles).as_quat(scalar_first=True)[None]
    r = Rotation.from_quat(q[0], scalar_first=True).as_matrix()
    h = np.sqrt((r @ np.diag(semi[0] ** 2) @ r.T)[2, 2])
    mat = dict(youngs_modulus=1e7, poisson_ratio=0.25, density=2650.0, friction=0.5,
               damping_ratio=0.55, rolling_damping=0.02)
    sim = refdem.Simulation.from_state(
        np.array([[0.02, 0.02, h + 1e-3]]), semi[:, 0], semi=semi, q=q, material=mat,
        container=dict(lo=[0, 0, 0], hi=[0.04, 0.04, 0.04], walls=["z-"]),
        run=dict(dt=1e-5, steps=1), progress=False)
    assert tilt_of_c_axis(sim.q[0]) > 15
    sim.advance(50000)                                   # 0.5 s
    assert tilt_of_c_axis(sim.q[0]) < 2.0
    assert sim.x[0, 2] == pytest.approx(1.2e-3, rel=1e-2)   # resting on c


BED = """
[material]
youngs_modulus = 1.0e7
poisson_ratio = 0.25
density = 2650.0
friction = 0.5
wall_friction = 0.5
damping_ratio = 0.55
rolling_damping = 0.02

[particles]
count = {count}
radius = [0.001, 0.0025]
shape = "ellipsoid"
aspect = [{ba}, {ca}]
seed = 3
placement = "lattice"
region = {{ lo = [0.0, 0.0, 0.0], hi = [0.024, 0.024, 0.1] }}

[container]
lo = [0.0, 0.0, 0.0]
hi = [0.024, 0.024, 0.1]

[run]
dt = 1e-5
until_rest = true
max_time = 4.0
check_every = 2000

[parallel]
blocks = [2, 1, 1]
"""


@pytest.fixture(scope="module", params=[(0.8, 0.6), (0.8, 0.4), (0.6, 0.4)],
                ids=["1:0.8:0.6", "1:0.8:0.4", "1:0.6:0.4"])
def bed(request, tmp_path_factory):
    d = tmp_path_factory.mktemp("ellipsoid_bed")
    ba, ca = request.param
    (d / "bed.toml").write_text(BED.format(count=200, ba=ba, ca=ca))
    sim = refdem.Simulation.from_config(d / "bed.toml", out_dir=d / "out", progress=False)
    result = sim.run()
    return result, sg.read(d / "out" / "final.h5")


@pytest.mark.slow
def test_deposited_ellipsoid_beds_are_at_rest_with_symmetric_bagi_stress(bed):
    result, snap = bed
    assert result.at_rest
    assert snap.semi[:, 2].min() < snap.semi[:, 0].max() * 0.7      # really elongated
    weight = snap.mass.sum() * 9.81
    assert snap.wall_force[:, 2].sum() == pytest.approx(weight, rel=1e-3)
    table = sg.compare(snap)
    bagi, weber = table.loc["bagi", "rai"], table.loc["weber", "rai"]
    assert bagi < 3e-3
    assert weber > 5 * bagi


@needs_mpi
def test_ellipsoid_trajectories_do_not_depend_on_the_rank_count(tmp_path):
    """An agitated bed with rolling resistance (its springs migrate with the particles and
    ride with the ghosts) gives bitwise the same trajectory on 1, 2 and 3 ranks."""
    case = tmp_path / "agitated.toml"
    case.write_text(BED.format(count=150, ba=0.8, ca=0.6).replace(
        "rolling_damping = 0.02", "rolling_damping = 0.02\nrolling_resistance = 0.1").replace(
        "until_rest = true\nmax_time = 4.0", "steps = 1500").replace(
        "placement = \"lattice\"", "placement = \"lattice\"\ninitial_speed = 0.5").replace(
        "blocks = [2, 1, 1]", "rebalance_every = 300"))
    outs = {}
    for p in (1, 2, 3):
        outs[p] = tmp_path / f"p{p}"
        cmd = [sys.executable, "-m", "refdem", "run", str(case), "--out", str(outs[p]),
               "--quiet"]
        if p > 1:
            cmd = [str(MPIEXEC), "-n", str(p), sys.executable, "-m", "mpi4py"] + cmd[1:]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
    ref = sg.read(outs[1] / "final.h5")
    for p in (2, 3):
        got = sg.read(outs[p] / "final.h5")
        assert "migrated" in (outs[p] / "run.txt").read_text()
        np.testing.assert_array_equal(np.c_[got.x], np.c_[ref.x])
        np.testing.assert_array_equal(got.quat, ref.quat)
