"""refdem against a peer engine: the same case (tests/data/liggghts_peer/case.toml, 300 spheres
settled in a box) run by refdem here and by LIGGGHTS 3.8.0 once (the committed dumps, from
refdem's own initial state; tests/data/liggghts_peer/README.md).

Both beds are compared over one fixed region: the container's footprint (0..15 mm in x and y)
from the floor up to the lower of the two bed tops (top = highest z + r), so every particle of
either bed has its centroid inside and both stresses use the same volume.

What agrees and what does not (README.md has the investigation): the contact laws are the same
Hertz-Mindlin law with the same stiffnesses and the same normal and tangential damping; they
differ in the Coulomb cap during the attractive end of a damped contact. The deposition is
chaotic (a 1e-15 m nudge of the start decorrelates a refdem run within 0.08 s of its ~0.4 s), so
the two engines give two realizations of one packing process: their mean coordination numbers
and the part of sigma_zz set by the packing's height agree within 5 %, but the whole-bed sigma_zz
also carries the side walls' friction (Janssen), which differs from realization to realization
by far more than 5 % in either engine alone.
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest

import refdem
import stressgrid as sg

pytestmark = pytest.mark.slow  # more than about 5 s (make test-fast leaves it out)

DATA = Path(__file__).resolve().parent / "data" / "liggghts_peer"
CASE = DATA / "case.toml"
DECK = DATA / "in.peer"
TOL = 0.05


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """refdem's run of the case (about 12-16 s, about 200 000 steps)."""
    out = tmp_path_factory.mktemp("peer_refdem")
    sim = refdem.Simulation.from_config(CASE, out_dir=out, progress=False)
    result = sim.run()
    return {"result": result, "snap": sg.read(out / "final.h5"), "sim": sim}


@pytest.fixture(scope="module")
def lig():
    return sg.read(DATA / "peer.atoms.dump", format="liggghts", contacts=DATA / "peer.pairs.dump",
                   walls=DATA / "peer.walls.dump", input=DECK)


def _top(snap):
    return float(np.max(snap.x[:, 2] + snap.semi[:, 0]))


def _region(a, b, case):
    lo, hi = case.container.lo, case.container.hi
    return (lo[0], lo[1], lo[2]), (hi[0], hi[1], min(_top(a), _top(b)))


def _volume(region):
    lo, hi = np.asarray(region[0]), np.asarray(region[1])
    return float(np.prod(hi - lo))


def _coordination(snap):
    return 2.0 * snap.n_contacts / snap.n_particles


def _is_floor(snap):
    return np.array([label in ("z-", 0) for label in snap.wall_label.tolist()])


# ---------------------------------------------------------------- the fixture is this case's
def test_the_fixture_starts_from_this_case():
    """initial.data is refdem's initial state of case.toml (so LIGGGHTS started where refdem
    starts), and in.peer has the case's material, restitution, time step and gravity."""
    sim = refdem.Simulation.from_config(CASE, progress=False)
    text = DATA.joinpath("initial.data").read_text().splitlines()
    a = text.index("Atoms") + 2
    v = text.index("Velocities") + 2
    atoms = np.array([line.split() for line in text[a:a + sim.n]], float)
    vel = np.array([line.split() for line in text[v:v + sim.n]], float)
    np.testing.assert_array_equal(atoms[:, 0], sim.ids)
    np.testing.assert_array_equal(atoms[:, 4:7], sim.x)        # %.17g round-trips exactly
    np.testing.assert_array_equal(atoms[:, 2], 2 * sim.radius)
    assert np.all(atoms[:, 3] == sim.case.material.density)
    assert np.all(vel[:, 1:] == 0.0)
    m = sim.case.material
    b = m.damping_ratio * math.sqrt(6.0 / 5.0)
    e = math.exp(-math.pi * b / math.sqrt(1.0 - b * b))
    deck = "\n".join(line.split("#")[0] for line in DECK.read_text().splitlines()) + "\n"

    def value(pattern):
        return float(re.search(pattern, deck, re.M).group(1))

    assert value(r"youngsModulus peratomtype (\S+)$") == m.youngs_modulus
    assert value(r"poissonsRatio peratomtype (\S+)$") == m.poisson_ratio
    assert value(r"coefficientRestitution peratomtypepair 1 (\S+)$") == pytest.approx(e, rel=1e-15)
    assert value(r"coefficientFriction peratomtypepair 1 (\S+)$") == m.friction == m.wall_friction
    assert value(r"^timestep\s+(\S+)$") == sim.case.run.dt
    assert value(r"gravity (\S+) vector") == pytest.approx(-sim.case.run.gravity[2])
    assert "pair_style      gran model hertz tangential history\n" in deck
    assert "rolling" not in deck and "limitForce" not in deck


# ---------------------------------------------------------------- both beds settled
def test_both_beds_are_at_rest(ref, lig):
    """Settled. refdem's run asks for rms speed < 1e-4 m/s and unbalanced forces < 1e-3 of a
    weight, and may stop at max_time short of it because of a rattler: a sphere rolling freely
    at a few mm/s (neither law has rolling resistance; issue 5 reports the same of LIGGGHTS's and
    LAMMPS's beds), which alone gives a 300-sphere bed an rms speed near 1e-4. Which realization
    has one depends on round-off. So: all but at most three spheres slower than 1e-4 m/s, and
    every unbalanced force below 1e-2 of a weight."""
    r = ref["result"]
    speeds = np.linalg.norm(ref["snap"].v, axis=1)
    assert np.sum(speeds > 1e-4) <= 3 and r.rms_speed < 5e-4 and r.max_unbalanced < 1e-2
    weight = lig.mass * 9.81
    assert np.sqrt(np.mean(np.sum(lig.v ** 2, axis=1))) < 1e-4
    # fx fy fz of the dump is the total force, gravity included: a = f / m
    assert np.max(np.linalg.norm(lig.data_acceleration, axis=1) * lig.mass / weight) < 1e-3
    for snap in (ref["snap"], lig):
        assert snap.n_particles == 300
        assert snap.wall_force[:, 2].sum() == pytest.approx(snap.mass.sum() * 9.81, rel=1e-4)


# ---------------------------------------------------------------- the comparison
def test_mean_coordination_agrees(ref, lig):
    z_ref, z_lig = _coordination(ref["snap"]), _coordination(lig)
    assert abs(z_ref / z_lig - 1.0) < TOL, (z_ref, z_lig)
    # the grid field's coordination over the same region is the same number
    region = _region(ref["snap"], lig, ref["sim"].case)
    for snap, z in ((ref["snap"], z_ref), (lig, z_lig)):
        field = sg.grid_stress(snap, "bagi", (1, 1, 1), bounds=region)
        assert field.count.sum() == 300
        assert field.coordination.ravel()[0] == pytest.approx(z, rel=1e-12)


def test_sigma_zz_is_weight_moment_plus_wall_moment(ref, lig):
    """Why sigma_zz differs: over a region holding the whole bed, V sigma_zz is the moment of the
    external forces, -sum m g z (set by the packing's height) + sum z_c f_z over the wall contacts
    (the floor's z_c is ~0, so it is the side walls' friction). The first part agrees within 5 %
    between the engines; the second is the realization's Janssen friction."""
    region = _region(ref["snap"], lig, ref["sim"].case)
    vol = _volume(region)
    parts = {}
    for name, snap in (("refdem", ref["snap"]), ("liggghts", lig)):
        szz = sg.stress(snap, "bagi", region=region)[2, 2]
        gravity = -float(np.sum(snap.mass * 9.81 * snap.x[:, 2])) / vol
        walls = float(np.sum(snap.wall_point[:, 2] * snap.wall_force[:, 2])) / vol
        floor = _is_floor(snap)
        side = float(np.sum(snap.wall_point[~floor, 2] * snap.wall_force[~floor, 2])) / vol
        # the identity holds up to the residual accelerations of a bed at rest
        assert szz == pytest.approx(gravity + walls, rel=1e-3)
        assert walls == pytest.approx(side, abs=1e-3 * abs(szz))
        parts[name] = gravity, side
    g_ref, g_lig = parts["refdem"][0], parts["liggghts"][0]
    assert abs(g_ref / g_lig - 1.0) < TOL, (g_ref, g_lig)
