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
    ``radius``, and ``v`` (an initial speed), ``semi`` and ``q`` (ellipsoids) where they apply;
    or, with ``from``, those of the bed file (:func:`bed_state`)."""
    if case.particles.source is not None:
        return bed_state(case)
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


def bed_state(case) -> dict:
    """The state of a case's ``[particles] from`` file: positions, velocities, angular
    velocities and ids (refdem's particles keep the file's ids), radii or semi-axes (sorted
    a >= b >= c, the orientation's axes permuted with them) and orientations. Masses must be
    the [material] density's; the container is the case's."""
    from .config import read_bed

    p = case.particles
    snap = read_bed(case.source, p.source, p.frame, p.format, p.options)
    rho = case.material.density
    vol = 4.0 / 3.0 * np.pi * np.prod(snap.semi, axis=1)
    off = np.abs(snap.mass / vol - rho) > 1e-6 * rho
    if off.any():
        k = int(np.argmax(off))
        raise ConfigError(
            f"{case.source}: [particles] from {p.source}: particle {int(snap.ids[k])} has "
            f"density {snap.mass[k] / vol[k]:.6g} kg/m^3, but [material] density = {rho:g} "
            f"(refdem's masses come from the material; set density to the bed's)")
    state = {"x": np.ascontiguousarray(snap.x, dtype=float), "v": snap.v.copy(),
             "w": snap.w.copy(), "gid": snap.ids.astype(np.int64), "tolerance": 0.01}
    if snap.is_sphere:
        state["radius"] = snap.semi[:, 0].copy()
        return state
    rot = snap.rot if snap.rot is not None else np.tile(np.eye(3), (snap.n_particles, 1, 1))
    order = np.argsort(-snap.semi, axis=1, kind="stable")
    semi = np.take_along_axis(snap.semi, order, axis=1)
    rot = np.take_along_axis(rot, order[:, None, :], axis=2).copy()
    flip = np.linalg.det(rot) < 0           # an odd permutation: mirror the third axis back
    rot[flip, :, 2] *= -1.0
    state["semi"] = semi
    state["q"] = matrix_to_quaternion(rot)
    return state


def matrix_to_quaternion(rot) -> np.ndarray:
    """Unit quaternions (n, 4), scalar first and non-negative, of rotation matrices (n, 3, 3)
    (the inverse of ``stressgrid.quaternion_to_matrix``), by the largest of the four
    candidate pivots for each matrix (numerically stable for every rotation)."""
    m = np.asarray(rot, float)
    tr = np.trace(m, axis1=1, axis2=2)
    d = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    pivot = np.argmax(d, axis=1)
    q = np.empty((len(m), 4))
    for k in range(4):                       # four cases, each vectorised over its matrices
        s = pivot == k
        a = m[s]
        if k == 0:
            r = np.sqrt(1.0 + tr[s]) * 2.0
            q[s] = np.stack([0.25 * r, (a[:, 2, 1] - a[:, 1, 2]) / r,
                             (a[:, 0, 2] - a[:, 2, 0]) / r, (a[:, 1, 0] - a[:, 0, 1]) / r], 1)
        else:
            i, j, l = (k - 1), k % 3, (k + 1) % 3
            r = np.sqrt(1.0 + a[:, i, i] - a[:, j, j] - a[:, l, l]) * 2.0
            out = np.empty((len(a), 4))
            out[:, 0] = (a[:, l, j] - a[:, j, l]) / r
            out[:, 1 + i] = 0.25 * r
            out[:, 1 + j] = (a[:, j, i] + a[:, i, j]) / r
            out[:, 1 + l] = (a[:, l, i] + a[:, i, l]) / r
            q[s] = out
    q[q[:, 0] < 0] *= -1.0
    return q / np.linalg.norm(q, axis=1)[:, None]
