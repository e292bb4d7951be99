"""The ellipsoid narrow phase against an independent reference: the minimum over unit normals of
the support-distance overlap, found by scipy separately from the Perram–Wertheim solve."""

import numpy as np
import pytest
from scipy.optimize import brentq, minimize
from scipy.spatial.transform import Rotation

from refdem.physics import ellipsoid as E

pytestmark = pytest.mark.slow  # more than about 5 s (make test-fast leaves it out)

ASPECTS = [(1.0, 0.8, 0.6), (1.0, 0.8, 0.4), (1.0, 0.6, 0.4)]


def shape(q, semi):
    return np.array(E.shape_matrix(q[0], q[1], q[2], q[3], *semi))


def full(m):
    return np.array([[m[0], m[1], m[2]], [m[1], m[3], m[4]], [m[2], m[4], m[5]]])


def reference(xa, ma, xb, mb):
    """Penetration depth and normal: the minimum over unit n of
    sqrt(nᵀMa n) + sqrt(nᵀMb n) - r·n (the depth along the common normal of the overlapping
    surfaces), by BFGS with its analytic gradient from four starts (the line of centres and the
    three axes), tightly converged."""
    A, B, r = full(ma), full(mb), xb - xa

    def f(v):
        length = np.linalg.norm(v)
        ga, gb = np.sqrt(v @ A @ v), np.sqrt(v @ B @ v)
        val = ga + gb - r @ v
        grad = (A @ v / ga + B @ v / gb - r) / length - val * v / length ** 3
        return val / length, grad

    best = None
    for s in [r] + list(np.eye(3)):
        res = minimize(f, s, jac=True, method="BFGS", options={"gtol": 1e-13, "maxiter": 400})
        if best is None or res.fun < best.fun:
            best = res
    return best.fun, best.x / np.linalg.norm(best.x)


def touching_pair(rng, aspect):
    a = rng.uniform(1.0, 2.5, 2)
    semi_a = a[0] * np.array(aspect)
    semi_b = a[1] * np.array(ASPECTS[rng.integers(3)])
    qa = Rotation.random(random_state=rng).as_quat(scalar_first=True)
    qb = Rotation.random(random_state=rng).as_quat(scalar_first=True)
    ma, mb = shape(qa, semi_a), shape(qb, semi_b)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    xa = np.zeros(3)

    def f(t):
        return E.perram_wertheim(*ma, *mb, *(t * u))[0] - 1.0

    t0 = brentq(f, 1e-6, 10.0, xtol=1e-15)
    return xa, ma, semi_a, mb, semi_b, u, t0


@pytest.mark.parametrize("aspect", ASPECTS)
def test_normal_and_overlap_match_the_reference_for_small_overlaps(aspect):
    rng = np.random.default_rng(sum(int(10 * v) for v in aspect))
    worst_angle = worst_rel = 0.0
    iterations = []
    for _ in range(340):                     # 1,020 pairs over the three aspect ratios
        xa, ma, sa, mb, sb, u, t0 = touching_pair(rng, aspect)
        eps = rng.uniform(1e-4, 3e-3) * min(sa[2], sb[2])
        xb = (t0 - eps) * u
        d, n0, n1, n2, c0, c1, c2, rstar, it = E.pair_geometry(
            *xa, *ma, np.prod(sa), *xb, *mb, np.prod(sb))
        iterations.append(it)
        ref_d, ref_n = reference(xa, ma, xb, mb)
        # overlapping: g > 0 for every n, its minimum the penetration depth
        assert ref_d > 0 and d > 0
        angle = np.degrees(np.arccos(np.clip(np.dot([n0, n1, n2], ref_n), -1, 1)))
        worst_angle = max(worst_angle, angle)
        worst_rel = max(worst_rel, abs(d - ref_d) / ref_d)
    assert worst_angle < 0.1, worst_angle          # the bounds; measured far below
    assert worst_rel < 0.01, worst_rel
    print(f"worst normal error {worst_angle:.2e} deg, worst overlap error {worst_rel:.2e}")
    assert np.mean(iterations) < 8


def test_apart_pairs_are_apart():
    rng = np.random.default_rng(4)
    for _ in range(200):
        xa, ma, sa, mb, sb, u, t0 = touching_pair(rng, ASPECTS[0])
        d = E.pair_geometry(*xa, *ma, np.prod(sa), *((t0 * 1.001) * u), *mb, np.prod(sb))[0]
        assert d <= 0


def test_sphere_limit_is_the_sphere_contact():
    rng = np.random.default_rng(2)
    for _ in range(100):
        ra, rb = rng.uniform(0.5, 2.0, 2)
        q = Rotation.random(2, random_state=rng).as_quat(scalar_first=True)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        dist = (ra + rb) * (1 - rng.uniform(1e-4, 1e-2))
        xb = dist * u
        d, n0, n1, n2, c0, c1, c2, rstar, _ = E.pair_geometry(
            0, 0, 0, *shape(q[0], (ra,) * 3), ra ** 3, *xb, *shape(q[1], (rb,) * 3), rb ** 3)
        assert d == pytest.approx(ra + rb - dist, rel=1e-9)
        np.testing.assert_allclose([n0, n1, n2], u, atol=1e-12)
        np.testing.assert_allclose([c0, c1, c2], (ra - d / 2) * u, atol=1e-12)
        assert rstar == pytest.approx(ra * rb / (ra + rb), rel=1e-12)


def test_wall_contact_in_closed_form():
    # an ellipsoid with its c axis vertical, resting on the floor z = 0, sunk by 1e-3
    semi = (3.0, 2.0, 1.0)
    q = np.array([1.0, 0, 0, 0])
    m = shape(q, semi)
    d, c0, c1, c2, R = E.wall_geometry(0.5, 0.2, 1.0 - 1e-3, *m, 6.0, 0, 0, 0, 0, 0, 1.0)
    assert d == pytest.approx(1e-3)
    np.testing.assert_allclose([c0, c1, c2], [0.5, 0.2, -0.5e-3], atol=1e-12)
    # Gaussian curvature radius at the pole of the c axis: sqrt(R1 R2) = sqrt(a²/c · b²/c)
    assert R == pytest.approx(np.sqrt(9.0 * 4.0), rel=1e-12)
    # tilted: the support distance along the wall normal is sqrt(wᵀ M w)
    qt = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_quat(scalar_first=True)
    mt = shape(qt, semi)
    h = np.sqrt(full(mt)[2, 2])
    d, *_ = E.wall_geometry(0.0, 0.0, h - 2e-3, *mt, 6.0, 0, 0, 0, 0, 0, 1.0)
    assert d == pytest.approx(2e-3, rel=1e-9)
