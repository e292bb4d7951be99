"""The one place numba options are set for refdem's compiled code.

``fastmath`` is a restricted set: contraction into fused multiply-adds, reciprocal and
approximate-function arithmetic and signed-zero freedom, but NOT the "no NaN" / "no inf"
assumptions, so the kernels' checks for non-finite forces keep working, and NOT reassociation:
with it LLVM re-optimised a kernel differently when inlined into the one-rank step loop than when
called step by step, and trajectories then differed between one and several ranks in the last
bits (measured; without it they are bitwise identical).
"""

import numba

FASTMATH = {"contract", "arcp", "nsz", "afn"}
OPTIONS = {"cache": True, "nogil": True, "fastmath": FASTMATH, "error_model": "numpy"}

njit = numba.njit(**OPTIONS)
# for scalar laws called inside loops that must vectorise: inlined by numba itself (LLVM does not
# inline through numba's call wrapper early enough for its loop vectoriser)
inline_njit = numba.njit(inline="always", **OPTIONS)
# the integrator's updates (v += F h/m, x += v dt): no fast-math flags at all, so every update is
# rounded exactly (no fused multiply-add), with the same result whether it runs inside the
# one-rank step loop or is called step by step by the several-rank path
exact_njit = numba.njit(cache=True)
