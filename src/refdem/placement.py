"""Initial particles: radii from the case's size distribution, positions on a lattice or at
random without overlap, inside the placement region (raised by ``lift``)."""

from __future__ import annotations

import numpy as np

from .config import ConfigError


def radii(case, rng) -> np.ndarray:
    spec = case.particles.radius
    n = case.particles.count
    if isinstance(spec, float):
        return np.full(n, spec)
    if isinstance(spec, tuple) and len(spec) == 2 and not isinstance(spec[0], tuple):
        return rng.uniform(spec[0], spec[1], n)
    sizes = np.array([s for s, _ in spec])
    fractions = np.array([f for _, f in spec])
    # fractions are by mass (volume): the number fraction goes as fraction / size^3
    weights = fractions / sizes ** 3
    return rng.choice(sizes, size=n, p=weights / weights.sum())


def positions(case, r, rng) -> np.ndarray:
    p = case.particles
    lo = np.asarray(p.region_lo, float) + np.array([0.0, 0.0, p.lift])
    hi = np.asarray(p.region_hi, float) + np.array([0.0, 0.0, p.lift])
    rmax = r.max()
    if p.placement == "lattice":
        spacing = 2.0 * rmax * 1.02
        counts = np.floor((hi - lo - 2.04 * rmax) / spacing).astype(int) + 1
        if np.any(counts < 1) or np.prod(counts) < len(r):
            raise ConfigError(
                f"{case.source}: [particles] a lattice of spacing {spacing:.4g} m holds "
                f"{max(int(np.prod(np.maximum(counts, 0))), 0)} particles in the region, fewer "
                f"than count = {len(r)} (enlarge particles.region)")
        idx = np.argwhere(np.ones(tuple(counts[::-1]), bool))[:, ::-1]   # x fastest, z slowest
        idx = idx[np.lexsort((idx[:, 0], idx[:, 1], idx[:, 2]))][: len(r)]
        jitter = rng.uniform(-0.005, 0.005, (len(r), 3)) * rmax
        return lo + 1.02 * rmax + idx * spacing + jitter
    return _random(case, lo, hi, r, rng)


def _random(case, lo, hi, r, rng):
    from scipy.spatial import cKDTree

    n = len(r)
    out = np.empty((n, 3))
    placed = 0
    tries = 0
    rmax = r.max()
    order = np.argsort(-r)                      # big ones first
    while placed < n:
        tries += 1
        if tries > 2000:
            raise ConfigError(f"{case.source}: [particles] could not place {n} particles at "
                              f"random without overlap in the region (placed {placed}); use "
                              f"placement = 'lattice' or a larger region")
        batch = min(4 * (n - placed) + 16, 200_000)
        cand = rng.uniform(lo + rmax, hi - rmax, (batch, 3))
        tree = cKDTree(out[:placed]) if placed else None
        for c in cand:
            k = order[placed]
            if tree is not None:
                near = tree.query_ball_point(c, r[k] + rmax)
                if any(np.linalg.norm(out[m] - c) < r[k] + r[order_inv(m, order)] for m in near):
                    continue
            # overlap with the ones accepted in this batch after the tree was built
            fresh = out[(tree.n if tree is not None else 0):placed]
            if len(fresh) and np.any(np.linalg.norm(fresh - c, axis=1) < r[k] + rmax):
                continue
            out[placed] = c
            placed += 1
            if placed == n or placed - (tree.n if tree is not None else 0) > 2000:
                break
    result = np.empty((n, 3))
    result[order] = out
    return result


def order_inv(m, order):
    """Radius index of the m-th placed particle (placed in the order of ``order``)."""
    return order[m]


def velocities(case, rng) -> np.ndarray:
    """Initial velocities: ``initial_speed`` in directions uniform on the sphere."""
    n = case.particles.count
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    return case.particles.initial_speed * u


def orientations(n, rng) -> np.ndarray:
    """Unit quaternions (scalar first) uniform on the rotation group (normalised 4-D Gaussians)."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    return q


def initial_state(case) -> dict:
    """The particles of a case as its [particles] table places them (every rank alike): ``x``,
    ``radius``, and ``v`` (an initial speed), ``semi`` and ``q`` (ellipsoids) where they apply."""
    rng = np.random.default_rng(case.particles.seed)
    radius = radii(case, rng)
    x = np.ascontiguousarray(positions(case, radius, rng))
    state = {"x": x, "radius": radius}
    if case.particles.initial_speed > 0:
        state["v"] = velocities(case, rng)
    if case.particles.shape == "ellipsoid":
        ba, ca = case.particles.aspect
        state["semi"] = radius[:, None] * np.array([1.0, ba, ca])
        state["q"] = orientations(len(radius), rng)
    return state
