"""Moving and servo-controlled walls ([walls."name"]): exact prescribed motion, a servo that
holds its stress, the walls' log, restarts, and the whole sample's Bagi stress against the
stress its boundary applies."""

import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import refdem
import stressgrid as sg

PEER = Path(__file__).resolve().parent / "data" / "liggghts_peer"
R = 0.0015


def _bed_case(walls, steps=1, **run):
    """The settled 300-sphere LIGGGHTS bed in its box, closed by a lid 0.5 mm above it."""
    bed = sg.read(PEER / "peer.atoms.dump", format="liggghts")
    case = tomllib.loads((PEER / "case.toml").read_text())
    case["particles"] = {"from": str(PEER / "peer.atoms.dump"), "format": "liggghts"}
    case["container"]["hi"][2] = float((bed.x[:, 2] + R).max()) + 0.0005
    case["container"]["walls"] = ["x-", "x+", "y-", "y+", "z-", "z+"]
    case["material"]["local_damping"] = 0.3
    case["walls"] = walls
    case["run"].update(until_rest=False, steps=steps, check_every=2000, **run)
    case["run"].pop("max_time")
    case["output"] = {"every": 0}
    return case


def test_a_wall_at_constant_or_tabled_velocity_moves_exactly_so():
    table = [[0.0, 0.0], [0.01, 0.02], [0.02, 0.02]]      # a ramp to 2 cm/s, then held
    sim = refdem.Simulation.from_config(
        _bed_case({"z+": {"velocity": -0.01}, "x+": {"velocity": table}}), progress=False)
    z0, x0 = sim.walls.p[5, 2], sim.walls.p[1, 0]
    dt = sim.prm[0]
    n = 15000
    sim.advance(n)
    # z+ moves out (negative: away from the sample) at 1 cm/s: up, since its normal is -z
    assert sim.walls.p[5, 2] == pytest.approx(z0 + 0.01 * n * dt, rel=1e-12)
    # x+ moves in along -x by the integral of the ramp, step by step (speed at each step's start)
    t = np.arange(n) * dt
    speed = np.interp(t, [0.0, 0.01, 0.02], [0.0, 0.02, 0.02])
    assert sim.walls.p[1, 0] == pytest.approx(x0 - speed.sum() * dt, rel=1e-10)
    rows = {r["wall"]: r for r in sim.wall_rows()}
    assert rows["z+"]["speed"] == -0.01 and rows["x+"]["speed"] == pytest.approx(0.02)
    assert rows["z+"]["position"] == sim.walls.p[5, 2]


@pytest.mark.slow
def test_a_servo_wall_holds_its_stress_and_the_bagi_stress_is_the_boundary_stress(tmp_path):
    target = 2000.0
    case = _bed_case({"z+": {"stress": target, "max_speed": 0.05}}, steps=200_000)
    result = refdem.Simulation.from_config(case, out_dir=tmp_path, progress=False).run()
    log = pd.read_csv(tmp_path / "walls.csv")
    lid = log[log.wall == "z+"]
    settled = lid[lid.time >= 0.36]
    assert len(settled) >= 10
    assert np.abs(settled.stress / target - 1).max() < 0.01, settled.stress.describe()
    assert (settled.target == target).all() and (log[log.wall == "z-"].target.isna()).all()
    snap = sg.read(tmp_path / "final.h5")
    assert result.rms_speed < 1e-4
    lo, hi = snap.extent()
    vol = float(np.prod(hi - lo))
    bagi = sg.stress(snap, "bagi", region=(lo, hi), volume=vol)
    # the identity (force index first): V sigma_Bagi = sum_walls f (x) c + sum_p m (g - a) (x) x
    wall = np.einsum("ni,nj->ij", snap.wall_force, snap.wall_point)
    body = np.einsum("n,ni,nj->ij", snap.mass, snap.gravity - snap.data_acceleration, snap.x)
    np.testing.assert_allclose(bagi, (wall + body) / vol, rtol=0, atol=1e-10 * np.abs(bagi).max())
    # at rest the accelerations' share is negligible: the boundary alone gives the stress
    rest = (wall + np.einsum("n,i,nj->ij", snap.mass, snap.gravity, snap.x)) / vol
    np.testing.assert_allclose(bagi, rest, atol=2e-3 * np.abs(bagi).max())
    # the log's last lid stress is the final frame's lid contacts' force over the lid's area
    lid_force = -snap.wall_force[snap.wall_label == "z+", 2].sum()
    assert lid_force / lid.area.iloc[-1] == pytest.approx(lid.stress.iloc[-1], rel=1e-9)


@pytest.mark.slow
def test_a_restart_with_moving_walls_continues_exactly(tmp_path):
    walls = {"z+": {"stress": 3000.0, "max_speed": 0.05}, "x-": {"velocity": 0.002}}
    whole = refdem.Simulation.from_config(_bed_case(walls), progress=False)
    whole.advance(6000)
    first = refdem.Simulation.from_config(_bed_case(walls), progress=False)
    first.advance(2500)
    first.save_checkpoint(tmp_path / "ck.h5")
    again = refdem.Simulation.from_checkpoint(tmp_path / "ck.h5", _bed_case(walls),
                                              progress=False)
    again.advance(3500)
    assert again.walls.p.tobytes() == whole.walls.p.tobytes()
    for name in ("x", "v", "w"):
        a, b = getattr(again, name), getattr(whole, name)
        assert a[np.argsort(again.ids)].tobytes() == b[np.argsort(whole.ids)].tobytes(), name


@pytest.mark.parametrize("walls, words", [
    ({"z+": {"velocity": 0.1}}, "does not have"),
    ({"q+": {"velocity": 0.1}}, "is not a wall"),
    ({"z-": {}}, "needs one of velocity"),
    ({"z-": {"velocity": 1, "stress": 2}}, "needs one of velocity"),
    ({"z-": {"stress": [[0.1, 1], [0.0, 2]]}}, "ascend"),
    ({"z-": {"velocity": 0.1, "gain": 0.5}}, "servo"),
    ({"z-": {"stress": 100.0, "gain": 2.0}}, "gain"),
    ({"z-": {"stress": "high"}}, "expected a number"),
])
def test_wall_motion_errors_name_the_key(walls, words):
    case = tomllib.loads((PEER / "case.toml").read_text())
    case["walls"] = walls
    with pytest.raises(refdem.ConfigError, match=words) as info:
        refdem.config.from_dict(case)
    assert "[walls." in str(info.value)


def test_a_wall_changes_its_motion_between_stages():
    sim = refdem.Simulation.from_config(_bed_case({}), progress=False)
    assert not sim.walls.moving
    z0 = sim.walls.p[5, 2]
    sim.advance(100)
    assert sim.walls.p[5, 2] == z0                      # a fixed lid
    sim.set_wall_motion("z+", velocity=0.01)            # stage 2: the lid moves in at 1 cm/s
    sim.advance(1000)
    assert sim.walls.p[5, 2] == pytest.approx(z0 - 0.01 * 1000 * sim.prm[0], rel=1e-12)
    sim.set_wall_motion("z+")                           # stage 3: held where it is
    z1 = sim.walls.p[5, 2]
    sim.advance(100)
    assert sim.walls.p[5, 2] == z1 and not sim.walls.moving
    with pytest.raises(ValueError, match="'q-' is not a wall"):
        sim.set_wall_motion("q-", velocity=0.01)
    with pytest.raises(ValueError, match="not both"):
        sim.set_wall_motion("z+", velocity=0.01, stress=1.0)


def _cylinder_sim(x, radius=R, rc=0.01, walls=("z-",), dt=1e-7):
    from test_refdem_physics import material

    return refdem.Simulation.from_config({
        "material": material(youngs_modulus=1e8),
        "particles": {"count": len(x), "radius": radius,
                      "region": {"lo": [-rc, -rc, 0.0], "hi": [rc, rc, 0.02]}},
        "container": {"lo": [-rc, -rc, 0.0], "hi": [rc, rc, 0.02], "walls": list(walls),
                      "cylinder": {"radius": rc}},
        "run": {"dt": dt, "steps": 1, "gravity": [0.0, 0.0, 0.0]}}, progress=False,
        state={"x": np.asarray(x, float), "radius": np.full(len(x), radius),
               "tolerance": 0.01})


def test_a_cylinder_wall_pushes_towards_its_axis_with_the_hertz_force():
    from refdem.materials import effective_modulus

    rc, delta, phi = 0.01, 2e-6, 0.7
    rho = rc - R + delta                                   # overlapping the cylinder by delta
    x = [[rho * np.cos(phi), rho * np.sin(phi), 0.01]]
    sim = _cylinder_sim(x, rc=rc)
    estar = effective_modulus(1e8, 0.25, 1e8, 0.25)
    hertz = 4.0 / 3.0 * estar * np.sqrt(R) * delta ** 1.5
    force = sim.state.F[0]
    np.testing.assert_allclose(force, -hertz * np.array([np.cos(phi), np.sin(phi), 0.0]),
                               rtol=1e-9, atol=1e-12 * hertz)
    snap = sim.snapshot()
    assert list(snap.wall_label) == ["cylinder"]
    # the contact point: the middle of the overlap, as at a plane wall
    np.testing.assert_allclose(np.hypot(*snap.wall_point[0, :2]), rc + delta / 2, rtol=1e-12)
    row = {r["wall"]: r for r in sim.wall_rows()}["cylinder"]
    assert row["position"] == rc and row["contacts"] == 1
    assert row["stress"] == pytest.approx(hertz / (2 * np.pi * rc * 0.02), rel=1e-9)


def test_spheres_in_a_cylinder_stay_inside_it():
    """25 spheres shaken in a closed cylinder (zero gravity) for 40 ms: none gets through."""
    rng = np.random.default_rng(2)
    ring = [(0.0, 0.0)] + [(0.0045 * np.cos(a), 0.0045 * np.sin(a))
                           for a in np.arange(4) * np.pi / 2 + 0.3]
    x = [(cx, cy, z) for z in (0.002, 0.0055, 0.009, 0.0125, 0.016) for cx, cy in ring]
    sim = _cylinder_sim(x, rc=0.0095, walls=("z-", "z+"), dt=1e-6)
    sim.state.v[: sim.state.nown] = rng.normal(0, 0.5, (sim.state.nown, 3))
    touched, deepest = 0, -1.0
    for _ in range(800):
        sim.advance(50)
        touched += {r["wall"]: r for r in sim.wall_rows()}["cylinder"]["contacts"]
        st = sim.state
        out = np.hypot(st.x[: st.nown, 0], st.x[: st.nown, 1]) + R - 0.0095
        deepest = max(deepest, out.max())
    assert deepest < 0.05 * R, deepest                  # pressed into it by less than 5 % of r
    assert touched > 0                                   # and they did hit it


@pytest.mark.parametrize("container, words", [
    ({"walls": ["x-", "z-"], "cylinder": {"radius": 0.005}}, "leave out x-"),
    ({"walls": ["z-"], "cylinder": {"radius": 0.02}}, "does not fit"),
    ({"walls": ["z-"], "cylinder": 0.005}, "expected { radius = R }"),
])
def test_cylinder_errors_name_the_key(container, words):
    case = tomllib.loads((PEER / "case.toml").read_text())
    case["container"].update(container)
    with pytest.raises(refdem.ConfigError, match=words):
        refdem.config.from_dict(case)


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid"])
def test_at_azimuth_zero_the_cylinder_is_the_plane_x_equals_its_radius(shape):
    """The cylinder's contact is that of its tangent plane at the particle's azimuth: at
    azimuth 0, the box wall x+ at x = rc, for spheres and (tilted) ellipsoids alike."""
    from test_refdem_physics import material

    rc = 0.01
    semi = [[0.002, 0.0016, 0.0012]] if shape == "ellipsoid" else None
    q = [[0.98, 0.1, 0.15, 0.05]] if shape == "ellipsoid" else None
    reach = 0.0015 if semi is None else float(np.sqrt(np.sum(
        (np.array(semi[0]) * sg.quaternion_to_matrix(np.array(q))[0].T[:, 0]) ** 2)))
    x = np.array([[rc - reach + 3e-6, 0.0, 0.01]])
    forces = []
    for container in ({"walls": ["z-"], "cylinder": {"radius": rc}},
                      {"walls": ["x+", "z-"]}):
        sim = refdem.Simulation.from_config({
            "material": material(youngs_modulus=1e8),
            "particles": {"count": 1, "radius": 0.002 if semi else R,
                          "shape": shape, "region": {"lo": [-rc, -rc, 0.0], "hi": [rc, rc, 0.02]}},
            "container": {"lo": [-rc, -rc, 0.0], "hi": [rc, rc, 0.02], **container},
            "run": {"dt": 1e-7, "steps": 1, "gravity": [0.0, 0.0, 0.0]}}, progress=False,
            state={"x": x, "radius": [R], "semi": semi, "q": q, "tolerance": 0.01})
        assert sim.counts[1] == 1                        # one wall contact
        forces.append((sim.state.F[0].copy(), sim.state.T[0].copy()))
    (fa, ta), (fb, tb) = forces
    assert fa[0] < 0
    np.testing.assert_allclose(fa, fb, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ta, tb, rtol=1e-12, atol=1e-18)
