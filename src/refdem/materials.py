"""Materials and effective pair properties of the reference contact law
(docs/refdem.md#the-contact-law)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Material:
    """Elastic and frictional constants of a particle material (SI units)."""

    youngs_modulus: float
    poisson_ratio: float
    density: float
    friction: float = 0.5

    def __post_init__(self):
        if not self.youngs_modulus > 0:
            raise ValueError(f"youngs_modulus: got {self.youngs_modulus}, expected > 0")
        if not -1.0 < self.poisson_ratio < 0.5:
            raise ValueError(f"poisson_ratio: got {self.poisson_ratio}, expected in (-1, 0.5)")
        if not self.density > 0:
            raise ValueError(f"density: got {self.density}, expected > 0")
        if not self.friction >= 0:
            raise ValueError(f"friction: got {self.friction}, expected >= 0")

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


def effective_modulus(e1, n1, e2, n2) -> float:
    """``1/E* = (1 - n1^2)/E1 + (1 - n2^2)/E2``; ``E = inf`` is a rigid body."""
    return 1.0 / sum((1.0 - n * n) / e for e, n in ((e1, n1), (e2, n2)) if math.isfinite(e))


def effective_shear_modulus(e1, n1, e2, n2) -> float:
    """``1/G* = 2(2 - n1)(1 + n1)/E1 + 2(2 - n2)(1 + n2)/E2``; ``E = inf`` is rigid."""
    return 1.0 / sum(2.0 * (2.0 - n) * (1.0 + n) / e for e, n in ((e1, n1), (e2, n2))
                     if math.isfinite(e))


def rayleigh_time(radius, material: Material) -> float:
    """``T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766)`` for the smallest radius R."""
    nu = material.poisson_ratio
    return math.pi * radius * math.sqrt(material.density / material.shear_modulus) / (
        0.1631 * nu + 0.8766)
