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
