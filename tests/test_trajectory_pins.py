"""Pinned trajectories: a few short refdem runs must end in exactly the state they ended in when
the pins were recorded (tests/data/trajectory_pins.json, sha256 of ids, positions, velocities,
angular velocities and orientations, in id order). Any change of the engine's arithmetic, or of
the order of its operations, changes a pin; a refactoring must not.

numba compiles for the host CPU, and a CPU with other instructions (FMA contraction) may round
differently, so the pins hold on the CPU model that recorded them. On another model the test
checks what does not depend on the CPU: a second run ends in the same state, bit for bit (and
the rank-count and restart tests check bitwise agreement on every machine).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import refdem

PINS = Path(__file__).resolve().parent / "data" / "trajectory_pins.json"


def host_cpu() -> str:
    import llvmlite.binding as llvm

    return llvm.get_host_cpu_name()


def checksum(snap) -> str:
    """sha256 of a snapshot's state in id order."""
    order = np.argsort(snap.ids, kind="stable")
    h = hashlib.sha256()
    for arr in (snap.ids, snap.x, snap.v, snap.w, snap.rot):
        if arr is not None:
            h.update(np.ascontiguousarray(np.asarray(arr)[order]).tobytes())
    return h.hexdigest()


def _rng_state(seed, n, box, r0, jiggle=0.1):
    rng = np.random.default_rng(seed)
    side = int(np.ceil(n ** (1 / 3)))
    g = (np.arange(side) + 0.5) * (box / side)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)[:n]
    x = x + rng.uniform(-jiggle, jiggle, x.shape) * r0
    v = rng.normal(0, 0.3, x.shape)
    w = rng.normal(0, 30.0, x.shape)
    return rng, x, v, w


def _advance(sim, steps, chunk=100):
    """Advance; return the final snapshot and the contact-steps seen (pairs, walls), sampled
    every ``chunk`` steps."""
    seen = np.zeros(2, np.int64)
    for _ in range(steps // chunk):
        sim.advance(chunk)
        seen += np.asarray(sim.counts[:2])
    return sim.snapshot(), seen


MATERIAL = dict(youngs_modulus=1e7, poisson_ratio=0.25, density=2650.0, friction=0.5,
                damping_ratio=0.3)


def spheres():
    rng, x, v, w = _rng_state(11, 125, 0.0106, 1e-3, jiggle=0.02)
    radius = 1e-3 * rng.uniform(0.97, 1.0, len(x))
    box = dict(lo=[0, 0, 0], hi=[0.0106, 0.0106, 0.0106], walls=["x-", "x+", "y-", "y+", "z-"])
    sim = refdem.Simulation.from_state(x, radius, v=v, w=w, material=MATERIAL, container=box,
                                       run=dict(dt=2e-6, steps=1), progress=False)
    return _advance(sim, 1500)


def ellipsoids():
    from scipy.spatial.transform import Rotation

    rng, x, v, w = _rng_state(12, 64, 0.0098, 1.2e-3, jiggle=0.01)
    radius = 1.2e-3 * rng.uniform(0.97, 1.0, len(x))
    semi = radius[:, None] * np.array([1.0, 0.8, 0.6])
    q = Rotation.random(len(x), random_state=7).as_quat(scalar_first=True)
    box = dict(lo=[0, 0, 0], hi=[0.0098, 0.0098, 0.0098], walls=["x-", "x+", "y-", "y+", "z-"])
    sim = refdem.Simulation.from_state(x, radius, v=v, w=w, semi=semi, q=q, material=MATERIAL,
                                       container=box, run=dict(dt=2e-6, steps=1), progress=False)
    return _advance(sim, 4000)


CASES = {"spheres": spheres, "ellipsoids": ellipsoids}


def record():
    """Write the pins (run by hand: ``python tests/test_trajectory_pins.py``)."""
    pins = {"cpu": host_cpu(),
            "cases": {name: checksum(make()[0]) for name, make in CASES.items()}}
    old = json.loads(PINS.read_text()) if PINS.exists() else {}
    pins["cases"].update({k: v for k, v in old.get("cases", {}).items() if k not in CASES})
    PINS.write_text(json.dumps(pins, indent=2) + "\n")
    return pins


def pinned(name):
    """The pin of a case, or None on a CPU model other than the one that recorded the pins."""
    pins = json.loads(PINS.read_text())
    return pins["cases"][name] if pins["cpu"] == host_cpu() else None


@pytest.mark.parametrize("name", sorted(CASES))
def test_trajectory_equals_its_pin(name):
    snap, seen = CASES[name]()
    assert seen[0] > 150 and seen[1] > 50          # pair and wall contacts to get wrong
    pin = pinned(name)
    if pin is None:                                # another CPU: the run repeats itself
        pin = checksum(CASES[name]()[0])
    assert checksum(snap) == pin


if __name__ == "__main__":
    print(json.dumps(record(), indent=2))
