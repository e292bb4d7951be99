"""Slow coarse-graining written straight from the definitions (docs/coarse-graining.md): plain
loops over particles, contacts and wall contacts, the kernel from its formula, and each line
integral by adaptive Gauss–Legendre quadrature. Nothing here calls stressgrid's CG code.
"""

from __future__ import annotations

import math

import numpy as np


def lucy(q, c, d):
    if q >= c:
        return 0.0
    A = {1: 5 / (4 * c), 2: 5 / (math.pi * c * c), 3: 105 / (16 * math.pi * c ** 3)}[d]
    x = q / c
    return A * (1 - 6 * x ** 2 + 8 * x ** 3 - 3 * x ** 4)


def gaussian_norm(w, c, d):
    """The integral of the cut, shifted Gaussian, by quadrature of its radial integral."""
    nodes, weights = np.polynomial.legendre.leggauss(200)
    r = 0.5 * c * (nodes + 1)
    shape = np.exp(-r ** 2 / (2 * w * w)) - math.exp(-c * c / (2 * w * w))
    surface = {1: 2.0, 2: 2 * math.pi * r, 3: 4 * math.pi * r ** 2}[d]
    return 0.5 * c * np.sum(weights * shape * surface)


def kernel(name, width, d):
    if name == "lucy":
        return lambda q: lucy(q, width, d)
    c = 3 * width
    norm = gaussian_norm(width, c, d)
    cut = math.exp(-c * c / (2 * width * width))
    return lambda q: 0.0 if q >= c else (math.exp(-q * q / (2 * width * width)) - cut) / norm


def _dist(u, kept):
    return math.sqrt(sum(u[a] ** 2 for a in range(3) if kept[a]))


def _line(phi, r, a, l, kept, c, pieces=8, order=16):
    """∫_0^1 phi(|r - a - s l|) ds by Gauss–Legendre on equal pieces, after splitting at the
    closest point and where the path enters and leaves the support."""
    nodes, weights = np.polynomial.legendre.leggauss(order)
    lk = np.array([l[k] if kept[k] else 0.0 for k in range(3)])
    u0 = np.array([(r[k] - a[k]) if kept[k] else 0.0 for k in range(3)])
    cuts = {0.0, 1.0}
    lk2 = float(lk @ lk)
    if lk2 > 0:
        s0 = float(u0 @ lk) / lk2
        d2 = max(float(u0 @ u0) - s0 * s0 * lk2, 0.0)
        cuts.add(s0)
        if d2 < c * c:
            hh = math.sqrt((c * c - d2) / lk2)
            cuts.update((s0 - hh, s0 + hh))
    cuts = sorted(s for s in cuts if 0.0 <= s <= 1.0)
    total = 0.0
    for s1, s2 in zip(cuts[:-1], cuts[1:]):
        edges = np.linspace(s1, s2, pieces + 1)
        for e1, e2 in zip(edges[:-1], edges[1:]):
            for t, wt in zip(nodes, weights):
                s = 0.5 * (e1 + e2) + 0.5 * (e2 - e1) * t
                total += 0.5 * (e2 - e1) * wt * phi(_dist(u0 - s * lk, kept))
    return total


def naive_cg(snap, points, name, width, kept=(True, True, True), slab_volume=1.0):
    """(rho, p, contact stress) at ``points`` (no periodic axes, everything inside the
    averaged extent ``slab_volume``)."""
    d = sum(kept)
    phi = kernel(name, width, d)
    c = width if name == "lucy" else 3 * width
    out_rho, out_p, out_s = [], [], []
    for r in points:
        rho = 0.0
        p = np.zeros(3)
        s = np.zeros((3, 3))
        for i in range(snap.n_particles):
            ph = phi(_dist(r - snap.x[i], kept))
            rho += snap.mass[i] * ph
            p += snap.mass[i] * snap.v[i] * ph
        for k in range(snap.n_contacts):
            i, j = snap.contact_i[k], snap.contact_j[k]
            xi, xj, cp, f = snap.x[i], snap.x[j], snap.contact_point[k], snap.contact_force[k]
            for a, l in ((xj, cp - xj), (cp, xi - cp)):
                s -= np.outer(f, l) * _line(phi, r, a, l, kept, c)
        for k in range(snap.n_wall_contacts):
            i = snap.wall_i[k]
            cp, f = snap.wall_point[k], snap.wall_force[k]
            s -= np.outer(f, snap.x[i] - cp) * _line(phi, r, cp, snap.x[i] - cp, kept, c)
        out_rho.append(rho / slab_volume)
        out_p.append(p / slab_volume)
        out_s.append(s / slab_volume)
    return np.array(out_rho), np.array(out_p), np.array(out_s)
