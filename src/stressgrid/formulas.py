"""The seven average-stress formulas of docs/formulas.md as combinations of per-cell sums.

With per-cell sums (all over the particles p of the cell and their contact sides):

- ``S_in = sum_internal f ⊗ (x^c - x_p)`` (both sides of an internal contact: ``f ⊗ l``),
- ``S_ex = sum_external f^e ⊗ (x^e - x_p)`` (walls included),
- ``D_ex = sum_external f^e ⊗ (x^e - o)``,
- ``MGA = sum_p m (x_p - o) ⊗ (g - a_p)``, ``MA = sum_p m (x_p - o) ⊗ a_p``,
- ``T = sum_p T_p`` (Nicot's rotational-inertia term),

the formulas are (times the volume V; computed by ``stressgrid._kernels.combine``):

=========  ===================================
weber      ``S_in``
drescher   ``D_ex``
bagi       ``S_in + S_ex``
desaxce    ``D_ex^T + MGA - T^T``
nicot      ``S_in - T``
nicot2     ``S_in + S_ex - T``
desaxce2   ``S_in + S_ex - MA - T^T``
=========  ===================================
"""

from __future__ import annotations

from .errors import ArgumentTypeError, InputError

__all__ = ["FORMULAS", "ADDITIVE", "NEEDS", "ORIGIN_DEPENDENT", "code", "resolve_formulas"]

FORMULAS = ("weber", "drescher", "bagi", "desaxce", "nicot", "nicot2", "desaxce2")

#: formulas whose volume-weighted sum over cells equals the stress of the union
# (docs/formulas.md, Ownership)
ADDITIVE = ("drescher", "bagi", "desaxce", "nicot2", "desaxce2")

#: formulas whose value depends on the origin o
ORIGIN_DEPENDENT = ("drescher", "desaxce", "desaxce2")

#: which particle terms each formula needs: "acc" (accelerations), "rot" (Nicot's T)
NEEDS = {
    "weber": (), "drescher": (), "bagi": (),
    "desaxce": ("acc", "rot"), "nicot": ("rot",), "nicot2": ("rot",), "desaxce2": ("acc", "rot"),
}


def resolve_formulas(formulas) -> tuple:
    """Normalise ``"all"``, one name, or a sequence of names into a tuple of known names."""
    if formulas is None or (isinstance(formulas, str) and formulas == "all"):
        return FORMULAS
    if isinstance(formulas, str):
        names = (formulas,)
    else:
        try:
            names = tuple(formulas)
        except TypeError:
            raise ArgumentTypeError(f"formula: got a {type(formulas).__name__}, expected a "
                                    f"name, a list of names or 'all'") from None
    out = []
    for name in names:
        if not isinstance(name, str):
            raise ArgumentTypeError(f"formula: got a {type(name).__name__} ({name!r}), "
                                    f"expected a name of {', '.join(FORMULAS)}")
        key = name.strip().lower().replace("-", "").replace("_", "").replace("é", "e")
        if key not in FORMULAS:
            raise InputError(f"formula: unknown name {name!r}, expected one of "
                             f"{', '.join(FORMULAS)} (or 'all')")
        if key not in out:
            out.append(key)
    if not out:
        raise InputError(f"formula: none given, expected one or more of {', '.join(FORMULAS)}")
    return tuple(out)


def one_formula(formula) -> str:
    """The one formula name a single-formula function takes (``"bagi"``; not a list)."""
    if not isinstance(formula, str) or formula == "all":
        from .geometry import show

        raise ArgumentTypeError(f"formula: got {show(formula)}, expected one name of "
                                f"{', '.join(FORMULAS)}")
    (name,) = resolve_formulas(formula)
    return name


def code(name: str) -> int:
    """Index of a formula in :data:`FORMULAS` (the compiled kernels' formula code)."""
    return FORMULAS.index(name)
