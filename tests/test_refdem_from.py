"""[particles] from = "bed file": a refdem run starts from a frame of any file stressgrid reads
(a LIGGGHTS bed here, a refdem ellipsoid bed through stressgrid's HDF5), in the case's container."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

import refdem
import stressgrid as sg

PEER = Path(__file__).resolve().parent / "data" / "liggghts_peer"


def _peer_case(**particles):
    case = tomllib.loads((PEER / "case.toml").read_text())
    case["particles"] = {"from": str(PEER / "peer.atoms.dump"), "format": "liggghts",
                         **particles}
    case["run"].update(until_rest=False, steps=1)
    case["run"].pop("max_time")
    return case


def test_a_liggghts_bed_starts_exactly_and_stays_at_rest():
    sim = refdem.Simulation.from_config(_peer_case(), progress=False)
    bed = sg.read(PEER / "peer.atoms.dump", format="liggghts")
    mine, theirs = np.argsort(sim.ids), np.argsort(bed.ids)
    assert np.array_equal(sim.ids[mine], bed.ids[theirs])             # the file's ids kept
    assert sim.x[mine].tobytes() == bed.x[theirs].tobytes()           # positions exactly
    assert sim.v[mine].tobytes() == bed.v[theirs].tobytes()
    x0 = sim.x[mine].copy()
    # LIGGGHTS's tangential springs are not in the file: refdem's start at zero, the bed takes
    # up its friction again within a few hundred steps and stays where it was
    sim.advance(20000)
    rms, worst = sim.rest_measures()
    assert rms < 1e-4 and worst < 2e-3, (rms, worst)
    moved = np.abs(sim.x[np.argsort(sim.ids)] - x0).max()
    assert moved < 0.05 * 0.0015, moved


def test_an_ellipsoid_bed_round_trips_through_a_file(tmp_path):
    rng = np.random.default_rng(4)
    semi = np.array([[2.0, 1.6, 1.2], [1.2, 2.0, 1.6], [1.6, 1.2, 2.0]]) * 1e-3   # unsorted
    q = rng.normal(size=(3, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    x = np.array([[0.005, 0.005, 0.004], [0.012, 0.006, 0.004], [0.008, 0.012, 0.005]])
    parts = {"id": [7, 3, 11], "x": x[:, 0], "y": x[:, 1], "z": x[:, 2], "a": semi[:, 0],
             "b": semi[:, 1], "c": semi[:, 2], "q0": q[:, 0], "q1": q[:, 1], "q2": q[:, 2],
             "q3": q[:, 3], "density": [2650.0] * 3, "vx": [0.1, 0.0, -0.2], "vy": [0.0] * 3,
             "vz": [0.0] * 3}
    bed = sg.Snapshot(parts)
    sg.write(tmp_path / "bed.h5", bed)
    case = {"material": {"youngs_modulus": 1e7, "poisson_ratio": 0.25, "density": 2650.0},
            "particles": {"from": "bed.h5"},
            "container": {"lo": [0, 0, 0], "hi": [0.02, 0.02, 0.02]},
            "run": {"dt": 1e-6, "steps": 1}}
    (tmp_path / "case.toml").write_text(_toml(case))
    sim = refdem.Simulation.from_config(tmp_path / "case.toml", progress=False)
    snap = sim.snapshot()
    back = sg.read(tmp_path / "bed.h5")
    o, b = np.argsort(snap.ids), np.argsort(back.ids)
    np.testing.assert_array_equal(snap.ids[o], back.ids[b])
    np.testing.assert_array_equal(snap.x[o], back.x[b])
    # the same bodies: sorted semi-axes a >= b >= c, the body axes permuted with them
    assert (np.diff(snap.semi, axis=1) <= 0).all()
    np.testing.assert_array_equal(np.sort(snap.semi[o], axis=1), np.sort(back.semi[b], axis=1))
    for k in range(3):
        shape_a = snap.rot[o][k] @ np.diag(snap.semi[o][k] ** -2) @ snap.rot[o][k].T
        shape_b = back.rot[b][k] @ np.diag(back.semi[b][k] ** -2) @ back.rot[b][k].T
        np.testing.assert_allclose(shape_a, shape_b, rtol=1e-12)
    np.testing.assert_array_equal(snap.v[o], back.v[b])


def _toml(d):
    out = []
    for table, keys in d.items():
        out.append(f"[{table}]")
        for k, v in keys.items():
            out.append(f"{k} = {v!r}".replace("'", '"'))
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("change, words", [
    (dict(count=299), "holds 300 particles"),
    (dict(radius=0.0015), "particles.radius"),
    (dict(shape="ellipsoid"), "spheres"),
    (dict(frame=3), "cannot be read"),
])
def test_from_errors_name_the_key_and_the_file(change, words):
    with pytest.raises(refdem.ConfigError, match=words) as info:
        refdem.config.from_dict(_peer_case(**change))
    assert "\n" not in str(info.value)


def test_from_refuses_masses_of_another_density():
    case = _peer_case()
    case["material"]["density"] = 2500.0
    with pytest.raises(refdem.ConfigError, match=r"particle \d+ has density 2650 kg/m\^3, but "
                                                 r"\[material\] density = 2500"):
        refdem.Simulation.from_config(case, progress=False)
    case = _peer_case()
    case["particles"]["from"] = str(PEER / "missing.dump")
    with pytest.raises(refdem.ConfigError, match="missing.dump"):
        refdem.config.from_dict(case)
