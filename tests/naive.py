"""Slow, loop-per-contact reference implementations written straight from SPEC §2–§4.

Nothing here calls stressgrid's computation code: only plain Python loops over the snapshot's
raw arrays, so the fast code can be checked against it.
"""

from __future__ import annotations

import math

import numpy as np


def eps(i, k, l):
    return (i - k) * (k - l) * (l - i) / 2.0


def min_image(d, period):
    d = list(d)
    for a in range(3):
        if period[a] > 0:
            d[a] -= period[a] * round(d[a] / period[a])
    return np.array(d)


def in_box(x, lo, hi):
    return all(lo[a] <= x[a] <= hi[a] for a in range(3))


def cell_of(x, lo, hi, shape):
    """Half-open cells, last one closed (SPEC §2); None when outside."""
    idx = []
    for a in range(3):
        if not (lo[a] <= x[a] <= hi[a]):
            return None
        h = (hi[a] - lo[a]) / shape[a]
        k = int(math.floor((x[a] - lo[a]) / h))
        if k >= shape[a]:
            k = shape[a] - 1
        idx.append(k)
    return tuple(idx)


def wrap(x, lo, period):
    x = np.array(x, dtype=float)
    for a in range(3):
        if period[a] > 0:
            x[a] = lo[a] + (x[a] - lo[a]) % period[a]
    return x


def chi_of(mass, semi, rot):
    d = np.diag([mass * s * s / 5.0 for s in semi])
    return rot @ d @ rot.T


def nicot_T(w, dw, chi):
    T = np.zeros((3, 3))
    w2 = sum(wk * wk for wk in w)
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for l in range(3):
                    s += eps(i, k, l) * dw[k] * chi[j, l]
            for k in range(3):
                s += w[i] * w[k] * chi[j, k]
            s -= w2 * chi[i, j]
            T[i, j] = s
    return T


def particle_data(snap, a, dw):
    """Plain per-particle records from the snapshot's arrays."""
    out = []
    for p in range(snap.n_particles):
        rot = snap.rot[p] if snap.rot is not None else np.eye(3)
        out.append({
            "x": np.array(snap.x[p]), "m": float(snap.mass[p]), "w": np.array(snap.w[p]),
            "a": np.array(a[p]), "dw": np.array(dw[p]),
            "chi": chi_of(float(snap.mass[p]), snap.semi[p], rot),
        })
    return out


def naive_stress(snap, formula, inside, volume, a, dw, origin=(0, 0, 0), positions=None):
    """Stress of one formula for the particles with ``inside[p]`` True, per SPEC §3."""
    o = np.asarray(origin, float)
    g = snap.gravity
    period = snap.period
    parts = particle_data(snap, a, dw)
    if positions is not None:
        for p, rec in enumerate(parts):
            rec["x"] = np.array(positions[p])
    internal, external = [], []
    for k in range(snap.n_contacts):
        i, j = int(snap.contact_i[k]), int(snap.contact_j[k])
        f = np.array(snap.contact_force[k])
        c = np.array(snap.contact_point[k])
        if inside[i] and inside[j]:
            l = min_image(parts[j]["x"] - parts[i]["x"], period)
            internal.append((f, l))
        elif inside[i]:
            xe = parts[i]["x"] + min_image(c - parts[i]["x"], period)
            external.append((f, xe, parts[i]["x"]))
        elif inside[j]:
            xe = parts[j]["x"] + min_image(c - parts[j]["x"], period)
            external.append((-f, xe, parts[j]["x"]))
    for k in range(snap.n_wall_contacts):
        i = int(snap.wall_i[k])
        if inside[i]:
            c = np.array(snap.wall_point[k])
            xe = parts[i]["x"] + min_image(c - parts[i]["x"], period)
            external.append((np.array(snap.wall_force[k]), xe, parts[i]["x"]))
    members = [p for p in range(len(parts)) if inside[p]]

    def outer(u, v):
        return np.array([[u[r] * v[s] for s in range(3)] for r in range(3)])

    weber = sum((outer(f, l) for f, l in internal), np.zeros((3, 3)))
    bagi_ext = sum((outer(f, xe - xp) for f, xe, xp in external), np.zeros((3, 3)))
    drescher = sum((outer(f, xe - o) for f, xe, xp in external), np.zeros((3, 3)))
    Tsum = sum((nicot_T(parts[p]["w"], parts[p]["dw"], parts[p]["chi"]) for p in members),
               np.zeros((3, 3)))
    if formula == "weber":
        s = weber
    elif formula == "drescher":
        s = drescher
    elif formula == "bagi":
        s = weber + bagi_ext
    elif formula == "desaxce":
        s = np.zeros((3, 3))
        for f, xe, xp in external:
            s += outer(xe - o, f)
        for p in members:
            rec = parts[p]
            s += rec["m"] * outer(rec["x"] - o, g - rec["a"])
        s -= Tsum.T
    elif formula == "nicot":
        s = weber - Tsum
    elif formula == "nicot2":
        s = weber + bagi_ext - Tsum
    elif formula == "desaxce2":
        s = weber + bagi_ext
        for p in members:
            rec = parts[p]
            s = s - rec["m"] * outer(rec["x"] - o, rec["a"])
        s = s - Tsum.T
    else:
        raise ValueError(formula)
    return s / volume


def naive_rai(s):
    """RAI with the 2-norm computed from the eigenvalues of M^T M."""
    s = np.asarray(s, float)
    skew = (s - s.T) / 2
    sym = (s + s.T) / 2
    off = sym.copy()
    for k in range(3):
        off[k, k] = 0.0
    num = math.sqrt(max(np.linalg.eigvalsh(skew.T @ skew)))
    den = math.sqrt(max(np.linalg.eigvalsh(off.T @ off)))
    if den == 0:
        return math.inf if num > 0 else 0.0
    return num / den


def naive_kinematics(snap):
    """a = g + sum f / m and dw = I^-1 (tau - w x I w), summed contact by contact."""
    n = snap.n_particles
    F = [np.zeros(3) for _ in range(n)]
    tau = [np.zeros(3) for _ in range(n)]
    for k in range(snap.n_contacts):
        for p, sign in ((int(snap.contact_i[k]), 1.0), (int(snap.contact_j[k]), -1.0)):
            f = sign * np.array(snap.contact_force[k])
            r = min_image(np.array(snap.contact_point[k]) - snap.x[p], snap.period)
            F[p] = F[p] + f
            tau[p] = tau[p] + np.cross(r, f)
    for k in range(snap.n_wall_contacts):
        p = int(snap.wall_i[k])
        f = np.array(snap.wall_force[k])
        r = min_image(np.array(snap.wall_point[k]) - snap.x[p], snap.period)
        F[p] = F[p] + f
        tau[p] = tau[p] + np.cross(r, f)
    a = np.zeros((n, 3))
    dw = np.zeros((n, 3))
    for p in range(n):
        rot = snap.rot[p] if snap.rot is not None else np.eye(3)
        chi = chi_of(float(snap.mass[p]), snap.semi[p], rot)
        inertia = np.trace(chi) * np.eye(3) - chi
        a[p] = snap.gravity + F[p] / snap.mass[p]
        w = snap.w[p]
        dw[p] = np.linalg.solve(inertia, tau[p] - np.cross(w, inertia @ w))
    return a, dw
