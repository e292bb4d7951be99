"""Rolling resistance ([material] rolling_resistance; Ai et al. 2011, model C): a sphere on an
incline stays put below tan(theta) = mu_r and rolls down at g (sin - mu_r cos) / 1.4 above it; a
sphere rolling on a floor decelerates at mu_r g / 1.4 and stops, a spheroid on its side at
mu_r g (a / b) / 1.4; a moving bed keeps its energy balance; springs survive migration (MPI, in
test_refdem_mpi.py) and restarts. The sphere limit of ellipsoids with rolling resistance is in
test_refdem_ellipsoids.py."""

import math

import numpy as np
import pytest

import refdem

R = 0.002
G = 9.81


def sphere(theta, mur, v0=0.0, **material):
    """A sphere resting on a floor under gravity tilted by ``theta`` (an incline), rolling at
    ``v0`` without slip."""
    mat = dict(youngs_modulus=1e7, poisson_ratio=0.25, density=2650.0, friction=0.5,
               damping_ratio=0.5, rolling_resistance=mur, **material)
    return refdem.Simulation.from_state(
        np.array([[0.05, 0.05, R]]), np.array([R]), v=np.array([[v0, 0.0, 0.0]]),
        w=np.array([[0.0, v0 / R, 0.0]]), material=mat,
        container={"lo": [0, 0, 0], "hi": [0.5, 0.1, 0.1], "walls": ["z-"]},
        run={"dt": 1e-6, "steps": 1, "gravity": [G * math.sin(theta), 0.0,
                                                 -G * math.cos(theta)]}, progress=False)


def history(sim, chunks, every=5000):
    rows = []
    for _ in range(chunks):
        sim.advance(every)
        rows.append((sim.time, sim.v[0, 0]))
    return np.array(rows)


def test_a_sphere_stays_on_an_incline_below_tan_theta_mu_r():
    mur = 0.1
    theta = math.atan(0.5 * mur)
    held = history(sphere(theta, mur), 20)
    assert np.abs(held[-3:, 1]).max() < 1e-6
    # without rolling resistance the same sphere rolls: a = 5/7 g sin(theta)
    free = history(sphere(theta, 0.0), 20)
    a = np.diff(free[-5:, 1]) / np.diff(free[-5:, 0])
    np.testing.assert_allclose(a, 5 / 7 * G * math.sin(theta), rtol=2e-3)


def test_a_sphere_rolls_down_a_steeper_incline_against_the_couple_mu_r_r_n():
    """(m + I / r^2) a = m g sin(theta) - mu_r m g cos(theta): a = g (sin - mu_r cos) / 1.4."""
    mur = 0.1
    theta = math.atan(3 * mur)
    h = history(sphere(theta, mur), 20)
    a = np.diff(h[-5:, 1]) / np.diff(h[-5:, 0])
    np.testing.assert_allclose(a, G * (math.sin(theta) - mur * math.cos(theta)) / 1.4,
                               rtol=2e-3)


def test_a_sphere_rolling_on_a_floor_decelerates_at_mu_r_g_over_1_4_and_stops():
    mur, v0 = 0.1, 0.05
    sim = sphere(0.0, mur, v0=v0)
    h = history(sim, 40)
    stop = v0 * 1.4 / (mur * G)                       # 0.071 s
    rolling = h[(h[:, 0] > 0.01) & (h[:, 0] < stop - 0.01)]
    a = np.diff(rolling[:, 1]) / np.diff(rolling[:, 0])
    np.testing.assert_allclose(a, -mur * G / 1.4, rtol=2e-3)
    assert abs(h[-1, 1]) < 1e-6 and abs(sim.w[0, 1]) < 1e-3          # at rest, and stays
    # the kinetic energy (1/2) 1.4 m v0^2 went into rolling slip: friction booked
    e = sim.energies()
    assert e["friction"] == pytest.approx(0.5 * 1.4 * sim.mass[0] * v0 ** 2, rel=5e-3)


def test_a_deposited_bed_keeps_its_energy_balance_with_rolling_resistance():
    """64 spheres dropped into a box: the potential energy released goes into the contacts'
    springs (elastic), sliding and rolling slip (friction) and the dashpots (damping). As in the
    deposition test of test_refdem_bed.py, the balance holds to 6 % of the energy released (the
    incremental springs' stiffness changes with the overlap)."""
    rng = np.random.default_rng(4)
    g = np.stack(np.meshgrid(*[np.arange(4)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = 0.0035 + g * 0.0041 + rng.normal(0, 1e-4, g.shape)
    n = len(x)
    mat = dict(youngs_modulus=1e7, poisson_ratio=0.25, density=2650.0, friction=0.3,
               damping_ratio=0.2, rolling_resistance=0.2)
    sim = refdem.Simulation.from_state(
        x, np.full(n, R), w=rng.normal(0, 100, (n, 3)), material=mat,
        container={"lo": [0, 0, 0], "hi": [0.02, 0.02, 0.03]},
        run={"dt": 1e-6, "steps": 1, "gravity": [0, 0, -G]}, progress=False)
    e0 = sim.energies()
    sim.advance(100000)
    e = sim.energies()
    released = e0["gravitational"] - e["gravitational"] + e0["rotational"]
    assert released > 0 and e["kinetic"] + e["rotational"] < 0.1 * released
    assert e["damping"] > 0 and e["friction"] > 0
    assert abs(e["total"] - e0["total"]) < 0.06 * released


def test_rolling_springs_survive_a_restart_exactly(tmp_path):
    case = {"material": dict(youngs_modulus=1e7, poisson_ratio=0.25, density=2650.0,
                             friction=0.5, damping_ratio=0.3, rolling_resistance=0.3),
            "particles": {"count": 150, "radius": [0.0008, 0.0012], "seed": 2,
                          "placement": "lattice",
                          "region": {"lo": [0, 0, 0], "hi": [0.012, 0.012, 0.03]}},
            "container": {"lo": [0, 0, 0], "hi": [0.012, 0.012, 0.03]},
            "run": {"dt": 2e-5, "steps": 6000}}
    whole = refdem.Simulation.from_config(case, out_dir=tmp_path / "a", progress=False)
    whole.advance(6000)
    first = refdem.Simulation.from_config(case, out_dir=tmp_path / "b", progress=False)
    first.advance(3000)
    assert np.abs(first.state.hist_s[:, :, 3:]).max() > 0       # rolling springs in the slots
    first.save_checkpoint(tmp_path / "ck.h5")
    again = refdem.Simulation.from_checkpoint(tmp_path / "ck.h5", case,
                                              out_dir=tmp_path / "c", progress=False)
    again.advance(3000)
    ref, got = whole.snapshot(), again.snapshot()
    np.testing.assert_array_equal(np.c_[got.x], np.c_[ref.x])
    np.testing.assert_array_equal(got.w, ref.w)


def test_a_spheroid_rolling_on_its_side_decelerates_at_mu_r_g_a_over_b_1_4():
    """A prolate spheroid (a = 3 mm, b = c = 2 mm) lying on a floor rolls about its long axis
    like a sphere of radius b (I = 2/5 m b²). Its contact's rolling radius is the Hertz radius
    1 / sqrt(Gaussian curvature) = a, so the couple mu_r a N decelerates it at
    mu_r g (a / b) / 1.4 until it stops."""
    from scipy.spatial.transform import Rotation

    a, b, mur, v0 = 3e-3, 2e-3, 0.05, 0.03
    q = Rotation.from_euler("z", 90, degrees=True).as_quat(scalar_first=True)[None]  # a along y
    mat = dict(youngs_modulus=1e7, poisson_ratio=0.25, density=2650.0, friction=0.5,
               damping_ratio=0.5, rolling_resistance=mur)
    sim = refdem.Simulation.from_state(
        np.array([[0.05, 0.05, b]]), np.array([a]), v=np.array([[v0, 0.0, 0.0]]),
        w=np.array([[0.0, v0 / b, 0.0]]), semi=np.array([[a, b, b]]), q=q, material=mat,
        container={"lo": [0, 0, 0], "hi": [0.5, 0.1, 0.1], "walls": ["z-"]},
        run={"dt": 1e-6, "steps": 1, "gravity": [0.0, 0.0, -G]}, progress=False)
    h = history(sim, 40)
    decel = mur * G * (a / b) / 1.4
    stop = v0 / decel                                  # 0.057 s
    rolling = h[(h[:, 0] > 0.01) & (h[:, 0] < stop - 0.01)]
    acc = np.diff(rolling[:, 1]) / np.diff(rolling[:, 0])
    np.testing.assert_allclose(acc, -decel, rtol=3e-3)
    assert abs(h[-1, 1]) < 1e-6 and np.abs(sim.w[0]).max() < 1e-3     # at rest, and stays
    # without rolling resistance it keeps rolling
    mat["rolling_resistance"] = 0.0
    free = refdem.Simulation.from_state(
        np.array([[0.05, 0.05, b]]), np.array([a]), v=np.array([[v0, 0.0, 0.0]]),
        w=np.array([[0.0, v0 / b, 0.0]]), semi=np.array([[a, b, b]]), q=q, material=mat,
        container={"lo": [0, 0, 0], "hi": [0.5, 0.1, 0.1], "walls": ["z-"]},
        run={"dt": 1e-6, "steps": 1, "gravity": [0.0, 0.0, -G]}, progress=False)
    assert history(free, 10)[-1, 1] > 0.99 * v0
