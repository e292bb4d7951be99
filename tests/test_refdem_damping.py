"""Cundall's local non-viscous damping ([material] local_damping): the restitution it gives in
closed form, its energy booked, no effect on a particle without forces, settled beds."""

import math

import numpy as np
import pytest

import refdem
from test_refdem_physics import BOX, R, material, run_until_separated


@pytest.mark.parametrize("alpha", [0.1, 0.3, 0.7])
def test_restitution_of_local_damping_is_sqrt_of_1_minus_over_1_plus_alpha(alpha):
    """The contact force is scaled by (1 + alpha) while the sphere runs into the wall and by
    (1 - alpha) while it leaves: the kinetic energy comes back in the ratio (1 - alpha) /
    (1 + alpha), whatever the force law (here Hertz, no viscous damping)."""
    v0 = 0.5
    sim = refdem.Simulation.from_state(
        [[0, 0, R + 1e-9]], [R], v=[[0, 0, -v0]], material=material(local_damping=alpha),
        container=BOX, run=dict(dt=2e-9, steps=1, gravity=[0, 0, 0]), progress=False)
    e0 = sim.energies()["total"]
    run_until_separated(sim, lambda s: R - s.x[0, 2], chunk=5)
    assert sim.v[0, 2] / v0 == pytest.approx(math.sqrt((1 - alpha) / (1 + alpha)), rel=2e-3)
    # the energy it took is booked as damping: the total is kept
    en = sim.energies()
    assert en["damping"] > 0.5 * e0 * (1 - (1 - alpha) / (1 + alpha))
    assert abs(en["total"] - e0) / e0 < 2e-3


def _flight(alpha, shape):
    kw = {} if shape == "sphere" else dict(semi=[[R, 0.8 * R, 0.6 * R]],
                                            q=[[0.9, 0.3, 0.2, 0.1]])
    sim = refdem.Simulation.from_state(
        [[0, 0, 0.01]], [R], v=[[0.3, -0.2, 0.1]], w=[[5.0, -3.0, 40.0]],
        material=material(local_damping=alpha), container=dict(BOX, walls=[]),
        run=dict(dt=1e-6, steps=1, gravity=[0, 0, 0]), progress=False, **kw)
    sim.advance(2000)
    st = sim.state
    extra = (st.L, st.q) if shape == "ellipsoid" else ()
    return [a[:st.nown].copy() for a in (st.x, st.v, st.w, *extra)]


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid"])
def test_local_damping_leaves_a_particle_without_forces_bitwise_alone(shape):
    free = _flight(0.0, shape)
    damped = _flight(0.7, shape)
    for a, b in zip(free, damped):
        assert a.tobytes() == b.tobytes()
    np.testing.assert_allclose(free[0][0], [0.3 * 2e-3, -0.2 * 2e-3, 0.01 + 0.1 * 2e-3],
                               rtol=1e-12)


def test_local_damping_is_a_material_key_in_0_1():
    base = dict(material=material(), container=BOX, run=dict(dt=1e-6, steps=1),
                particles=dict(count=1, radius=R, region=dict(lo=[-0.005] * 2 + [0.002],
                                                             hi=[0.005] * 2 + [0.01])))
    for bad in (1.0, -0.1, "a"):
        case = dict(base, material=material(local_damping=bad))
        with pytest.raises(refdem.ConfigError, match="material.local_damping"):
            refdem.config.from_dict(case)
    assert refdem.config.from_dict(base).material.local_damping == 0.0
