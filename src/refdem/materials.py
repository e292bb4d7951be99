"""Materials and effective pair properties of the reference contact law
(docs/refdem.md#the-contact-law)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kernels import spheres as K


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


def pack_params(case, radius) -> np.ndarray:
    """The contact law's parameters of a case whose smallest particle has radius
    ``radius.min()``: the float64 array the kernels read, in ``kernels.spheres``'s ``P_*``
    layout (time step, effective moduli, friction, damping, skin, ...), SI units."""

    m = case.material
    c = case.container
    E, nu = m.youngs_modulus, m.poisson_ratio
    Ew = c.youngs_modulus if c.youngs_modulus is not None else E
    nuw = c.poisson_ratio if c.poisson_ratio is not None else nu
    prm = np.zeros(K.NPARAM)
    prm[K.P_DT] = case.run.dt
    prm[K.P_ESTAR] = effective_modulus(E, nu, E, nu)
    prm[K.P_GSTAR] = effective_shear_modulus(E, nu, E, nu)
    prm[K.P_ESTAR_W] = effective_modulus(E, nu, Ew, nuw)
    prm[K.P_GSTAR_W] = effective_shear_modulus(E, nu, Ew, nuw)
    prm[K.P_MU] = m.friction
    prm[K.P_MU_W] = m.wall_friction if m.wall_friction is not None else m.friction
    prm[K.P_XI] = m.damping_ratio
    prm[K.P_XIT] = (m.tangential_damping_ratio if m.tangential_damping_ratio is not None
                    else m.damping_ratio)
    prm[K.P_LIMIT] = 1.0 if m.limit_force else 0.0
    prm[K.P_SKIN] = 0.2 * float(radius.min())
    prm[K.P_RT] = math.sqrt(4.0 * prm[K.P_GSTAR] / prm[K.P_ESTAR])
    prm[K.P_RT_W] = math.sqrt(4.0 * prm[K.P_GSTAR_W] / prm[K.P_ESTAR_W])
    prm[K.P_RSTAR] = m.fixed_hertz_radius or 0.0
    prm[K.P_XIR] = m.rolling_damping
    prm[K.P_LOCAL] = m.local_damping
    prm[K.P_MUR] = m.rolling_resistance
    prm[K.P_ETAR] = m.rolling_resistance_damping
    return prm
