"""refdem's kernels against their brute-force twins (tests/naive_dem.py): the pair list against
an O(N^2) search, the springs' round trip through the slots, the Hertz law against F = -dU/dd,
and a plane wall's force on a resting sphere in closed form."""

from __future__ import annotations

import numpy as np
import pytest

import refdem
from naive_dem import brute_pairs, effective_modulus, hertz_energy, hertz_force
from refdem.neighbours import PairList
from refdem.physics.hertz_mindlin import contact
from refdem.state import ParticleState, Walls


def _state(seed=3, n=400, box=0.02):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, box, (n, 3))
    radius = rng.uniform(0.0006, 0.0012, n)
    gid = rng.permutation(np.arange(1, n + 1))          # ids in no particular order
    st = ParticleState(False, 2650.0)
    st.set_owned(gid, radius, x, np.zeros((n, 3)), np.zeros((n, 3)))
    walls = Walls((0, 0, 0), (box, box, box), ("x-", "x+", "y-", "y+", "z-", "z+"), ("z-",))
    return st, walls, rng


def _listed(st, pl):
    out = set()
    for a in range(st.nown):
        for k in range(pl.row_start[a], pl.row_start[a + 1]):
            out.add((int(st.gid[a]), int(st.gid[pl.nb_j[k]])))
    return out


def test_pair_list_equals_the_brute_force_search():
    st, walls, _ = _state()
    skin = 0.2 * st.radius.min()
    pl = PairList(2.0 * st.radius.max() + skin, skin)
    assert pl.build(st, walls)
    listed = _listed(st, pl)
    assert all(a < b for a, b in listed)                 # lower gid first
    assert len(listed) == pl.npairs                      # each pair once
    expected = brute_pairs(st.x, st.radius, st.gid, skin)
    assert len(expected) > 200 and listed == expected
    # rows sorted by the partner's gid
    for a in range(st.nown):
        g = st.gid[pl.nb_j[pl.row_start[a]:pl.row_start[a + 1]]]
        assert np.all(np.diff(g) > 0)


def test_springs_survive_the_round_trip_through_the_slots():
    st, walls, rng = _state(seed=5)
    skin = 0.2 * st.radius.min()
    pl = PairList(2.0 * st.radius.max() + skin, skin)
    pl.build(st, walls)
    springs = {}
    for a in range(st.nown):
        for k in range(pl.row_start[a], pl.row_start[a + 1]):
            if rng.random() < 0.7:
                s = rng.normal(0, 1e-6, 3)
                pl.nb_s[k] = s
                springs[(int(st.gid[a]), int(st.gid[pl.nb_j[k]]))] = s
    st.nslot = 2                                        # the slots must grow on the way
    st.set_owned(st.gid, st.radius, st.x, st.v, st.w)
    pl.springs_to_slots(st)
    assert st.nslot > 2
    # the particles move a little and the list is rebuilt from the slots
    st.x += rng.normal(0, 1e-5, st.x.shape)
    pl.build(st, walls)
    for a in range(st.nown):
        for k in range(pl.row_start[a], pl.row_start[a + 1]):
            key = (int(st.gid[a]), int(st.gid[pl.nb_j[k]]))
            np.testing.assert_array_equal(pl.nb_s[k], springs.get(key, np.zeros(3)))


@pytest.mark.parametrize("d", [1e-7, 3e-6, 2e-5])
def test_hertz_force_is_minus_the_derivative_of_its_energy(d):
    rstar, estar, gstar = 7.5e-4, 5.3e7, 2.1e7
    args = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, rstar, estar, gstar, np.sqrt(4 * gstar / estar),
            1e-5, 0.5, 0.0, 0.0, 1e-6, 1.0, True)
    f0, f1, f2, *_, fn, e_damp, e_fric, e_el = contact(d, 0.0, 0.0, 1.0, *args)
    h = 1e-4 * d
    du = (hertz_energy(d + h, rstar, estar) - hertz_energy(d - h, rstar, estar)) / (2 * h)
    assert fn == pytest.approx(du, rel=1e-7)             # F = dU/dd (repulsive)
    assert fn == pytest.approx(hertz_force(d, rstar, estar), rel=1e-13)
    assert (f0, f1) == (0.0, 0.0) and f2 == pytest.approx(-fn, rel=1e-15)   # on i, along -n
    assert e_el == pytest.approx(hertz_energy(d, rstar, estar), rel=1e-13)
    assert e_damp == 0.0 and e_fric == 0.0


def test_a_plane_wall_holds_a_resting_sphere_with_the_hertz_force():
    r, E, nu, rho = 1e-3, 1e7, 0.25, 2650.0
    delta = 2e-6
    x = np.array([[0.005, 0.005, r + 1e-4]])
    sim = refdem.Simulation.from_state(
        x, np.array([r]), material=dict(youngs_modulus=E, poisson_ratio=nu, density=rho,
                                        friction=0.5, damping_ratio=0.3),
        container=dict(lo=[0, 0, 0], hi=[0.01, 0.01, 0.01], walls=["z-"]),
        run=dict(dt=1e-7, steps=1, gravity=[0.0, 0.0, 0.0]), progress=False)
    sim.state.x[0, 2] = r - delta                      # placed (the start check needs a gap)
    sim._rebuild(migrate=False)
    sim._force(True)
    expected = hertz_force(delta, r, effective_modulus(E, nu, E, nu))
    np.testing.assert_allclose(sim.state.F[0], [0.0, 0.0, expected], rtol=1e-12, atol=1e-18)
