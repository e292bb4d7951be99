"""Brute-force twins of refdem's kernels, written from the formulas (SPEC §5) without the
engine's data structures: an O(N^2) pair search, the Hertz normal force and its energy, and the
force of a plane wall on a resting sphere."""

from __future__ import annotations

import math

import numpy as np


def brute_pairs(x, radius, gid, skin):
    """Every pair (lower gid, higher gid) closer than r_i + r_j + skin."""
    out = set()
    n = len(x)
    for i in range(n):
        for j in range(i + 1, n):
            if np.sum((x[j] - x[i]) ** 2) < (radius[i] + radius[j] + skin) ** 2:
                out.add((min(gid[i], gid[j]), max(gid[i], gid[j])))
    return out


def hertz_force(d, rstar, estar):
    """The elastic Hertz force 4/3 E* sqrt(R*) d^(3/2)."""
    return 4.0 / 3.0 * estar * math.sqrt(rstar) * d ** 1.5


def hertz_energy(d, rstar, estar):
    """The energy stored at overlap d: the integral of the force, 8/15 E* sqrt(R*) d^(5/2)."""
    return 8.0 / 15.0 * estar * math.sqrt(rstar) * d ** 2.5


def effective_modulus(E1, nu1, E2, nu2):
    return 1.0 / ((1 - nu1 ** 2) / E1 + (1 - nu2 ** 2) / E2)
